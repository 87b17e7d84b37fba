"""``grainshear plan STUDY --from DIR`` and the report read the same runs: the study's own (issue 29, point 5).

A directory may hold other studies' runs (another size, other seeds); :func:`grainshear.study.own_runs` keeps
the study's, so the next batch planned from the whole directory is the one planned from the study's runs."""

import numpy as np
import pandas as pd

from grainshear.analysis import realistic_runs
from grainshear.study import own_runs
from grainshear.study.planner import engine_run_cost
from grainshear.study.planner.design import design_from_dict
from grainshear.study.planner.lookahead import plan_batch
from grainshear.sweep import SweepSpec

SIGMA = tuple(round(0.088 + 0.0055 * k, 4) for k in range(9))
STUDY = {
    "geometry": "shear",
    "dim": 2,
    "L": [7, 10, 14],
    "sigma": list(SIGMA),
    "runs": 60,
    "params": {"strain_cap": 2.0, "finish": "fire", "dt_factor": 0.4, "placement": "pushed"},
}


def _table(spec, values_seed, L_extra=None):
    """The study's runs with ids from its statepoints (values from the synthetic form), and, with
    ``L_extra``, 60 runs a point of another size that no statepoint of the study names."""
    pts = list(spec.statepoints())
    frame = pd.DataFrame(
        {"task_id": [p.task_id for p in pts], "L": [p.L for p in pts], "sigma": [p.sigma for p in pts]}
    )
    draws = realistic_runs(L=STUDY["L"], sigma=SIGMA, n_runs=60, strain_cap=2.0, seed=values_seed)
    draws = draws.sort_values(["L", "sigma"], kind="stable").reset_index(drop=True)
    frame = frame.sort_values(["L", "sigma"], kind="stable").reset_index(drop=True)
    frame[["gamma_ms", "censored"]] = draws[["gamma_ms", "censored"]].to_numpy()
    frame["censored"] = frame["censored"].astype(bool)
    frame["status"] = np.where(frame["censored"], "strain_cap", "ms")
    frame["geometry"], frame["dim"] = "shear", 2
    if L_extra is None:
        return frame
    extra = realistic_runs(L=(L_extra,), sigma=SIGMA, n_runs=60, strain_cap=2.0, seed=values_seed + 1)
    extra["task_id"] = [f"other-{i}" for i in range(len(extra))]
    extra["status"] = np.where(extra["censored"], "strain_cap", "ms")
    extra["geometry"], extra["dim"] = "shear", 2
    return pd.concat([frame, extra[frame.columns]], ignore_index=True)


def test_own_runs_keeps_the_studys_rows_and_counts_the_others():
    spec = SweepSpec.from_dict(STUDY)
    clean = _table(spec, 3)
    mixed = _table(spec, 3, L_extra=20)
    mine, others = own_runs(spec, mixed)
    assert others == 9 * 60 and len(mine) == len(clean)
    assert set(mine["task_id"]) == set(clean["task_id"])
    # a table none of whose runs is the study's (a pilot of another study) is read whole
    foreign = mixed[mixed["task_id"].str.startswith("other-")]
    whole, n = own_runs(spec, foreign)
    assert n == 0 and len(whole) == len(foreign)


def test_the_next_batch_ignores_the_runs_of_other_studies():
    spec = SweepSpec.from_dict(STUDY)
    design = design_from_dict(dict(STUDY, L=[7, 10, 14, 20]))
    cost = engine_run_cost(design)
    clean = _table(spec, 5)
    mixed = _table(spec, 5, L_extra=20)
    want = plan_batch(design, clean, 0.5, cost=cost)
    got = plan_batch(design, own_runs(spec, mixed)[0], 0.5, cost=cost)
    assert got.runs_per_L == want.runs_per_L and got.sd_after == want.sd_after
    # read whole, the other study's size would change the batch (so the test can fail)
    whole = plan_batch(design, mixed, 0.5, cost=cost)
    assert whole.runs_per_L != want.runs_per_L or whole.sd_after != want.sd_after
