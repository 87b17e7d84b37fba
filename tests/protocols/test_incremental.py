"""The incremental protocol (issue 16): one step is the single-step run bit for bit; every step ends at an MS
packing at its own Sigma; a flowing step ends the path, censored; bad input is refused naming the parameter.
Both geometries: simple shear (2D, 3D) and the riverbed."""

import functools
import json

import numpy as np
import pytest

from grainshear.cli import main
from grainshear.engine.integrate import Simulation
from grainshear.errors import ParameterError
from grainshear.model.geometry import get_geometry
from grainshear.params import params_from_dict
from grainshear.protocols import prepare_packing, shear_to_ms
from grainshear.protocols.incremental import incremental_to_ms, sigma_steps, step_params
from grainshear.status import RunStatus

#: (geometry, dim, L, largest Sigma, sigma_step, seed): small systems that stay MS up to S
PATHS = [
    ("shear", 2, 6, 0.08, 0.02, 1),
    ("shear", 3, 3, 0.06, 0.02, 2),
    ("riverbed", 2, 6, 0.3, 0.1, 1),
]


def _params(geometry, dim, L, sigma, **kw):
    d = {"geometry": geometry, "L": L, "sigma": sigma, **kw}
    if geometry == "shear":
        d["dim"] = dim
    return params_from_dict(d)


@functools.cache
def prepared(geometry, dim, L, seed):
    prep = prepare_packing(_params(geometry, dim, L, 0.0), seed)
    assert prep.converged
    return prep.packing


@functools.cache
def path(geometry, dim, L, S, step, seed):
    p = _params(geometry, dim, L, S, protocol="incremental", sigma_step=step)
    return p, incremental_to_ms(prepared(geometry, dim, L, seed), p, seed=seed)


def test_sigma_grid():
    assert sigma_steps(0.05, 0.01) == [0.01, 0.02, 0.03, 0.04, 0.05]  # 0.03, not 0.030000000000000002
    assert sigma_steps(0.025, 0.01) == [0.01, 0.02, 0.025]  # S itself is the last step
    assert sigma_steps(0.2, 0.2) == [0.2]
    assert len(sigma_steps(0.21, 0.01)) == 21 and sigma_steps(0.21, 0.01)[-1] == 0.21


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"sigma_step": 0.0}, "sigma_step"),
        ({"sigma_step": -0.01}, "sigma_step"),
        ({"sigma_step": float("nan")}, "sigma_step"),
        ({"sigma_step": float("inf")}, "sigma_step"),
        ({"sigma_step": None}, "sigma_step"),
        ({"sigma_step": 0.05, "sigma": 0.02}, "sigma"),
        ({"sigma_step": 0.05, "sigma": float("nan")}, "sigma"),
        ({"sigma_step": 0.05, "protocol": "stepwise"}, "protocol"),
        ({"sigma_step": 0.05, "protocol": "single"}, "sigma_step"),
    ],
)
@pytest.mark.parametrize("geometry", ["shear", "riverbed"])
def test_bad_protocol_params_name_the_parameter(geometry, kw, name):
    d = {"geometry": geometry, "sigma": 0.1, "protocol": "incremental", **kw}
    with pytest.raises(ParameterError) as err:
        params_from_dict(d)
    assert str(err.value).startswith(f"{name} ")


@pytest.mark.parametrize(("geometry", "dim", "L", "sigma", "seed"), [("shear", 2, 6, 0.1, 3), ("shear", 3, 3, 0.08, 1),
                                                                      ("riverbed", 2, 6, 0.3, 2)])  # fmt: skip
def test_one_step_is_the_single_step_run_bit_for_bit(geometry, dim, L, sigma, seed):
    packing = prepared(geometry, dim, L, seed)
    single = shear_to_ms(packing, _params(geometry, dim, L, sigma), seed=seed)
    inc = incremental_to_ms(
        packing, _params(geometry, dim, L, sigma, protocol="incremental", sigma_step=sigma), seed=seed
    )
    assert len(inc.increments) == 1
    (step,) = inc.increments
    assert step.sigma == sigma and step.status == single.status == inc.status
    assert step.delta_value == single.value == step.value == inc.value  # exact, not approx
    assert step.steps == single.steps == inc.steps
    for name in ("pos", "vel", "image", "plate_pos", "plate_vel"):
        assert np.array_equal(getattr(inc.final, name), getattr(single.final, name)), name


@pytest.mark.parametrize("case", PATHS, ids=[f"{c[0]}{c[1]}d-L{c[2]}" for c in PATHS])
def test_every_step_ends_ms_at_its_own_sigma(case):
    geometry, dim, L, S, step, _seed = case
    params, res = path(*case)
    geom = get_geometry(geometry)
    grid = sigma_steps(S, step)
    assert [s.sigma for s in res.increments] == grid and res.status == RunStatus.MS
    previous = None
    for s in res.increments:
        assert s.status == RunStatus.MS and not s.censored
        sim = Simulation(s.final, geom.engine_config(step_params(params, s.sigma), s.final, driven=True))
        # every grain balanced to F_tol under the drive of this step's Sigma (riverbed: its flow drag)
        assert np.sqrt((sim.grain_forces**2).sum(axis=1)).max() < params.F_tol
        if geometry == "shear":
            F_ext = sim.plate_ext
            assert F_ext[0] == pytest.approx(s.sigma * L ** (dim - 1))
            assert np.abs(sim.plate_contact_force + F_ext).max() < params.F_tol  # plate balance at Sigma_k
            if previous is not None:  # not balanced against the previous step's Sigma: each step moved on
                F_prev = F_ext.copy()
                F_prev[0] = previous * L ** (dim - 1)
                assert np.abs(sim.plate_contact_force + F_prev).max() > 0.5 * step * L ** (dim - 1)
        previous = s.sigma
    # increments add up to the cumulative value (exactly for the riverbed's mean displacement; to the
    # change of the plate height, a relative 1e-2 of strain, for simple shear)
    total = sum(s.delta_value for s in res.increments)
    rel = 1e-9 if geometry == "riverbed" else 1e-2
    assert res.value == pytest.approx(total, rel=rel)
    assert res.increments[-1].value == res.value and res.steps == sum(s.steps for s in res.increments)


@pytest.mark.parametrize(
    ("geometry", "dim", "L", "cap"),
    [
        ("shear", 2, 5, {"strain_cap": 0.05}),
        ("shear", 3, 3, {"strain_cap": 0.05}),
        ("riverbed", 2, 5, {"delta_cap": 1.0}),
    ],
)
def test_a_flowing_step_ends_the_path_censored(geometry, dim, L, cap):
    # S far above Sigma_c: some step must flow to the cap before S
    S, step = (1.0, 0.1) if geometry == "shear" else (3.0, 0.3)
    p = _params(geometry, dim, L, S, protocol="incremental", sigma_step=step, **cap)
    res = incremental_to_ms(prepared(geometry, dim, L, 1), p, seed=1)
    grid = sigma_steps(S, step)
    last = res.increments[-1]
    assert last.status == RunStatus.STRAIN_CAP and last.censored and res.censored
    assert len(res.increments) < len(grid), "the path went on past the flowing step"
    assert all(s.status == RunStatus.MS for s in res.increments[:-1])
    assert [s.sigma for s in res.increments] == grid[: len(res.increments)]
    assert abs(last.delta_value) >= next(iter(cap.values()))  # the censored increment reached the cap
    assert res.sigma_flow == last.sigma and res.value == last.value


def test_a_step_at_its_step_cap_ends_the_path_censored():
    p = _params("shear", 2, 5, 1.0, protocol="incremental", sigma_step=0.1, max_steps_shear=20_000)
    res = incremental_to_ms(prepared("shear", 2, 5, 1), p, seed=1)
    assert res.increments[-1].status == RunStatus.STEP_CAP and res.increments[-1].steps == 20_000
    assert len(res.increments) < 10 and all(s.status == RunStatus.MS for s in res.increments[:-1])


def test_cli_json_lists_the_increments_and_writes_every_step(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "--L", "5", "--sigma", "0.06", "--protocol", "incremental", "--sigma-step", "0.02"]
    assert main([*argv, "--seed", "1", "--out", str(out), "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [round(s["sigma"], 12) for s in d["increments"]] == [0.02, 0.04, 0.06]
    for s in d["increments"]:
        assert set(s) >= {"sigma", "delta_gamma_ms", "gamma_ms", "status", "steps"}
    assert d["gamma_ms"] == d["increments"][-1]["gamma_ms"] and d["params"]["protocol"] == "incremental"
    assert sorted(p.name for p in (out / "steps").iterdir()) == [f"step_{k:04d}.npz" for k in (1, 2, 3)]
    assert (out / "final.npz").exists() and (out / "initial.npz").exists()


@pytest.mark.parametrize(
    ("extra", "word"),
    [
        (["--sigma", "0.1", "--sigma-step", "0"], "sigma_step"),
        (["--sigma", "0.1", "--sigma-step", "-0.02"], "sigma_step"),
        (["--sigma", "0.1", "--sigma-step", "nan"], "sigma_step"),
        (["--sigma", "0.1", "--sigma-step", "inf"], "sigma_step"),
        (["--sigma", "0.1"], "sigma_step"),
        (["--sigma", "0.01", "--sigma-step", "0.02"], "sigma"),
        (["--sigma", "inf", "--sigma-step", "0.02"], "sigma"),
        (["--sigma", "0.1", "--sigma-step", "0.02", "--log", "x.csv"], "log"),
    ],
)
@pytest.mark.parametrize("geometry", ["shear", "riverbed"])
def test_cli_bad_input_exit_2_nothing_written(tmp_path, capsys, geometry, extra, word):
    out = tmp_path / "never"
    argv = ["run", "--geometry", geometry, "--L", "5", "--protocol", "incremental", *extra, "--out", str(out)]
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    assert word in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "x.csv").exists()
