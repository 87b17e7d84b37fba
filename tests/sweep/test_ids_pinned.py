"""Run ids pinned: task_id and prep_id of a few parameter sets, as computed on main before the parameter
classes were restructured (a shared base for both geometries). A change here would orphan every stored run."""

import pytest

from grainshear.params import params_from_dict
from grainshear.sweep.spec import prep_id, task_id

PINNED = [
    ({"geometry": "shear", "dim": 2, "L": 10, "sigma": 0.12}, "bf956f79ff86e855", "fb385a9ede0d7979"),
    (
        {"geometry": "shear", "dim": 3, "L": 6, "sigma": 0.08, "finish": "fire"},
        "6b632f9215821d33",
        "b6fa6c4f495bf947",
    ),
    (
        {"geometry": "shear", "dim": 2, "L": 14, "sigma": 0.14, "finish": "fire", "phi0": 0.45},
        "342024ac8d0447e7",
        "47de672d49f6bc1f",
    ),
    (
        {
            "geometry": "shear",
            "dim": 2,
            "L": 8,
            "sigma": 0.1,
            "dt_factor": 0.4,
            "force_law": "linear",
            "floor": "flat_noslip",
        },
        "0a7cc25bca492b08",
        "60382c2aad15938b",
    ),
    ({"geometry": "riverbed", "L": 20, "sigma": 0.45}, "4023814dd955ad03", "56606b190fbeedca"),
    (
        {"geometry": "riverbed", "L": 40, "sigma": 0.5, "finish": "fire", "fire_switch": 0.001},
        "fb7118bb732d5c2b",
        "c20e8b25c0f64e50",
    ),
    (
        {
            "geometry": "shear",
            "dim": 2,
            "L": 6,
            "sigma": 0.0,
            "diameter_ratio": 1.4,
            "v_tol": 1e-09,
            "damping": "mass",
            "plate_check": "per_particle",
        },
        "c3c992140afaefab",
        "69aac0ed812e699b",
    ),
]


@pytest.mark.parametrize(("params", "tid", "pid"), PINNED)
def test_ids_unchanged(params, tid, pid):
    p = params_from_dict(params)
    assert task_id(p.to_dict(), 1001) == tid
    assert prep_id(p, 1001) == pid
    # the protocol fields (issue 16) at their defaults leave the ids as they were
    assert task_id(params_from_dict({**params, "protocol": "single"}).to_dict(), 1001) == tid


@pytest.mark.parametrize(("params", "tid", "pid"), PINNED)
def test_an_incremental_path_has_its_own_id_and_shares_the_preparation(params, tid, pid):
    p = params_from_dict({**params, "sigma": 0.2, "protocol": "incremental", "sigma_step": 0.05})
    assert task_id(p.to_dict(), 1001) != tid
    assert prep_id(p, 1001) == pid


def test_placement_at_its_default_leaves_ids_alone():
    """placement (a later field) is left out of ids at its default, so existing sweeps resume unchanged."""
    p = params_from_dict(PINNED[0][0])
    assert p.placement == "rsa" and task_id(p.to_dict(), 1001) == PINNED[0][1]
    q = p.replace(placement="pushed")
    assert task_id(q.to_dict(), 1001) != PINNED[0][1] and prep_id(q, 1001) != PINNED[0][2]


def test_to_dict_keys_and_order_unchanged():
    """The keys of the first release in their order; the later ones (placement ... friction, kt_ratio,
    rot_drag, prepare_dt_factor, prepare_finish) before geometry."""
    shear = params_from_dict({"geometry": "shear"}).to_dict()
    assert list(shear) == [
        "dim", "L", "sigma", "kappa", "Gamma", "dt_factor", "F_tol", "v_tol", "n_check", "strain_cap",
        "max_steps_prepare", "max_steps_shear", "floor", "damping", "force_law", "phi0", "diameter_ratio",
        "skin", "plate_check", "finish", "fire_switch", "fire_verify", "fire_switch_prepare", "placement", "protocol",
        "sigma_step", "friction", "kt_ratio", "rot_drag", "prepare_dt_factor", "prepare_finish", "geometry",
    ]  # fmt: skip
    river = params_from_dict({"geometry": "riverbed"}).to_dict()
    assert list(river) == [
        "L", "sigma", "H", "kappa", "Gamma", "dt_factor", "F_tol", "v_tol", "n_check", "delta_cap",
        "max_steps_prepare", "max_steps_shear", "floor", "damping", "force_law", "phi0", "diameter_ratio",
        "skin", "finish", "fire_switch", "fire_verify", "fire_switch_prepare", "placement", "protocol", "sigma_step",
        "friction", "kt_ratio", "rot_drag", "prepare_dt_factor", "prepare_finish", "geometry",
    ]  # fmt: skip
    assert (river["L"], river["floor"], river["force_law"], river["diameter_ratio"]) == (
        40,
        "flat_noslip",
        "linear",
        1.4,
    )


@pytest.mark.parametrize(("params", "tid", "pid"), PINNED)
def test_a_drive_with_its_own_preparation_settings_names_the_preparation_they_give(params, tid, pid):
    """prepare_dt_factor and prepare_finish (a later field pair) at their default None leave ids alone; set,
    they give the run the preparation of the run whose dt_factor and finish they name."""
    p = params_from_dict(params)
    assert task_id(p.replace(prepare_dt_factor=None, prepare_finish=None).to_dict(), 1001) == tid
    q = p.replace(dt_factor=0.37, finish="fire", prepare_dt_factor=p.dt_factor, prepare_finish=p.finish)
    assert prep_id(q, 1001) == pid
    assert task_id(q.to_dict(), 1001) not in (tid, task_id(p.replace(dt_factor=0.37).to_dict(), 1001))
