"""Bad input raises ParameterError naming the parameter (one test per rule)."""

import math

import pytest

from grainshear.errors import ParameterError, PhysicsWarning
from grainshear.model.geometry import get_geometry
from grainshear.params import ShearParams, params_from_dict


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"L": 1}, "L"),
        ({"L": -4}, "L"),
        ({"L": 7.5}, "L"),
        ({"L": 7.0}, "L"),
        ({"L": "7"}, "L"),
        ({"sigma": -0.1}, "sigma"),
        ({"sigma": math.nan}, "sigma"),
        ({"sigma": math.inf}, "sigma"),
        ({"kappa": 0.0}, "kappa"),
        ({"kappa": -5.0}, "kappa"),
        ({"dim": 4}, "dim"),
        ({"dim": 1}, "dim"),
        ({"floor": "sandpaper"}, "floor"),
        ({"damping": "x"}, "damping"),
        ({"force_law": "hertz"}, "force_law"),
        ({"Gamma": -1.0}, "Gamma"),
        ({"dt_factor": 0.0}, "dt_factor"),
        ({"F_tol": 0.0}, "F_tol"),
        ({"n_check": 0}, "n_check"),
        ({"strain_cap": 0.0}, "strain_cap"),
        ({"phi0": 0.9}, "phi0"),
        ({"skin": 0.0}, "skin"),
        ({"plate_check": "mean"}, "plate_check"),
        ({"max_steps_shear": 0}, "max_steps_shear"),
        ({"finish": "minimise"}, "finish"),
        ({"fire_switch": 0.0}, "fire_switch"),
        ({"fire_switch": math.nan}, "fire_switch"),
        ({"fire_verify": 2.0}, "fire_verify"),
        ({"fire_switch_prepare": -1.0}, "fire_switch_prepare"),
    ],
)
def test_bad_shear_params(kw, name):
    with pytest.raises(ParameterError, match=name):
        ShearParams(**kw)


def test_soft_or_underdamped_warns():
    with pytest.warns(PhysicsWarning):
        ShearParams(kappa=100.0)
    with pytest.warns(PhysicsWarning):
        ShearParams(Gamma=1.0)


def test_unknown_geometry_and_keys():
    with pytest.raises(ParameterError, match="geometry"):
        get_geometry("couette")
    with pytest.raises(ParameterError, match="geometry"):
        params_from_dict({"geometry": "couette"})
    with pytest.raises(ParameterError, match="bogus"):
        params_from_dict({"geometry": "shear", "bogus": 1})


def test_to_dict_round_trip():
    p = ShearParams(dim=3, L=4, sigma=0.1, kappa=2000.0)
    q = params_from_dict(p.to_dict())
    assert q == p.replace(diameter_ratio=1.2, v_tol=1e-8)


def test_fast_settings():
    from grainshear.params import fast_settings

    prep = {"placement": "pushed", "fire_switch_prepare": 1.0}
    dt = {"dt_factor": 0.4}  # validated as ensembles (benchmarks/ensembles.py)
    spec_prep = {"prepare_finish": "damped", "prepare_dt_factor": 0.1}  # the spec's preparation, fast drive
    for geometry, dim in (("shear", 2), ("shear", 3), ("riverbed", 2)):
        assert fast_settings(geometry, dim) == {"finish": "fire", **spec_prep, **dt}
        assert fast_settings(geometry, dim, larger_dt=False) == {"finish": "fire", "prepare_finish": "damped"}
    # the fast preparation is opt-in: biased at 2D L = 20 (benchmarks/fast_validation.json)
    assert fast_settings("shear", 2, preparation="fast") == {"finish": "fire", "phi0": 0.6, **prep, **dt}
    assert fast_settings("shear", 3, preparation="fast") == {"finish": "fire", "phi0": 0.45, **prep, **dt}
    assert fast_settings("shear", 2, larger_dt=False, preparation="fast") == {"finish": "fire", "phi0": 0.6,
                                                                                 **prep}  # fmt: skip
    assert "phi0" not in fast_settings("riverbed", 2, preparation="fast")
    for geometry, dim in (
        ("shear", 2),
        ("shear", 3),
    ):  # the spec's preparation: its dynamics, not the drive's
        q = params_from_dict({"geometry": geometry, "dim": dim, "L": 4, **fast_settings(geometry, dim)})
        assert (q.preparation().dt_factor, q.preparation().finish) == (0.1, "damped")
    ShearParams(dim=3, L=4, **fast_settings("shear", 3))  # valid parameters
    with pytest.raises(ParameterError, match="geometry"):
        fast_settings("couette", 2)
