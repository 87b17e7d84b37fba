"""Factories of the report tests: a study's run table as load_results gives it, drawn from the synthetic
scaling form (so the critical fit has a known answer), with microstructure columns for Figs. 5 and 6."""

import fcntl
import os
import pickle
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from grainshear.analysis import synthetic_runs
from grainshear.sweep import SweepSpec

SIZES = (5, 7, 10, 14)
SIGMAS = (0.06, 0.08, 0.09, 0.1, 0.105, 0.11, 0.115, 0.12, 0.13, 0.14, 0.16)


def make_spec(geometry="shear", dim=2, L=SIZES, sigma=SIGMAS, runs=24, name="synthetic"):
    d = {"name": name, "geometry": geometry, "L": list(L), "sigma": list(sigma), "runs": runs}
    if geometry == "shear":
        d["dim"] = dim
    return SweepSpec.from_dict(d)


def make_table(spec, *, seed=0, sigma_c=0.11, pending=0, failed=0, negative=0, strain_cap=30.0):
    """A run table of ``spec``: every run finished (MS or censored at the cap), then the last ``pending``
    rows pending, ``failed`` rows failed and ``negative`` rows with a value below zero."""
    value = "delta_ms" if spec.geometry == "riverbed" else "gamma_ms"
    r = synthetic_runs(
        L=spec.L, sigma=spec.sigma, n_runs=spec.runs, strain_cap=strain_cap, seed=seed, sigma_c=sigma_c
    )
    rng = np.random.default_rng(seed)
    n = len(r)
    t = pd.DataFrame(
        {
            "task_id": [f"t{i:05d}" for i in range(n)],
            "geometry": spec.geometry,
            "dim": spec.dim,
            "L": r["L"].to_numpy(),
            "sigma": r["sigma"].to_numpy(),
            "seed": np.tile(np.arange(spec.runs), n // spec.runs),
            value: r["gamma_ms"].to_numpy(),
            "censored": r["censored"].to_numpy(),
            "status": np.where(r["censored"], "strain_cap", "ms"),
            "task_seconds": 0.5,
            "error": None,
        }
    )
    s, L = t["sigma"].to_numpy(), t["L"].to_numpy(float)
    t["phi_ms"] = 0.643 - 0.1 * L**-1.25 + 1e-3 * rng.standard_normal(n)
    t["stress_ratio_xy"] = -s + 1e-3 * rng.standard_normal(n)
    t["fabric_ratio_xy"] = -0.4 * s + 1e-2 * rng.standard_normal(n)
    t["lambda_x"] = 0.1 / L + 0.01 * rng.standard_normal(n)
    t["rho_x"] = 0.2 / L + 0.01 * rng.standard_normal(n)
    t["lambda_z"] = 0.05 / L + 0.01 * rng.standard_normal(n) if spec.dim == 3 else np.nan
    t["rho_z"] = 0.1 / L + 0.01 * rng.standard_normal(n) if spec.dim == 3 else np.nan
    t["censored"] = t["censored"].astype("boolean")
    k = n
    if negative:
        idx = t.index[t["status"] == "ms"][:negative]
        t.loc[idx, value] = -0.01
    if failed:
        idx = t.index[k - failed : k]
        t.loc[idx, ["status", value, "censored"]] = ["failed", np.nan, pd.NA]
        t.loc[idx, "error"] = "SimulationError: overlap (at step 7)"
        k -= failed
    if pending:
        idx = t.index[k - pending : k]
        t.loc[idx, ["status", value, "censored"]] = ["pending", np.nan, pd.NA]
        t.loc[idx, "task_seconds"] = np.nan
    return t


def _analyse() -> dict:
    """Three analysed synthetic studies (3D shear, 2D shear, riverbed), as reproduce() makes them."""
    from grainshear.study import analyse_table

    out = {}
    for g, spec, sc in (
        ("shear3d", make_spec(dim=3, L=(4, 6, 8, 10)), 0.11),
        ("shear2d", make_spec(dim=2), 0.11),
        (
            "riverbed",
            make_spec("riverbed", L=(5, 10, 20, 40), sigma=tuple(round(3.7 * x, 4) for x in SIGMAS)),
            0.41,
        ),
    ):
        out[g] = analyse_table(
            spec,
            make_table(spec, sigma_c=sc),
            g,
            n_bootstrap=0,
            prep_core_seconds=12.0,
            sweep_wall_seconds=30.0,
        )
    return out


#: the planner's line given for 2D shear in the shared report (the other geometries have none)
PLAN = {"shear2d": "twice the runs at L = 14 halve sd(ν)"}


def _build(root: Path) -> tuple:
    """The analyses, the study directory (deep inside the machine's temporary folder) and its report."""
    from grainshear.report import build_report
    from grainshear.study import paper_values

    analyses = _analyse()
    study_dir = root / "deep" / "study"
    report = build_report(
        analyses,
        study_dir / "report",
        scale="smoke",
        command=f"grainshear reproduce --scale smoke --out {study_dir}",
        version="9.9.9",
        paper=paper_values(),
        plan=PLAN,
    )
    return analyses, study_dir, report


@pytest.fixture(scope="session")
def shared_report(tmp_path_factory):
    """(analyses, study_dir, report), made once for the whole test run: under pytest-xdist the first worker
    process that asks builds it (about a minute: every figure drawn) in the run's common temporary folder,
    under a file lock, and the others read it back (pickled); the report tests only read it."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    folder = root / "shared-report"
    with open(root / "shared-report.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        done = folder / "value.pickle"
        if done.is_file():
            return pickle.loads(done.read_bytes())
        folder.mkdir(exist_ok=True)
        value = _build(folder)
        part = folder / "value.pickle.part"
        part.write_bytes(pickle.dumps(value))
        os.replace(part, done)
        return value


@pytest.fixture(scope="session")
def analyses(shared_report):
    """Three analysed synthetic studies (3D shear, 2D shear, riverbed), as reproduce() makes them."""
    return shared_report[0]


@pytest.fixture(scope="session")
def study_dir(shared_report):
    """The study directory of the shared report: deep inside the machine's temporary folder."""
    return shared_report[1]


@pytest.fixture(scope="session")
def report(shared_report):
    """The report of the three synthetic studies (smoke scale), written once for the report tests."""
    return shared_report[2]
