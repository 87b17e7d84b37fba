"""The batched backend against the serial engine as ensembles (not in CI: minutes to hours).

    python benchmarks/batched_ensembles.py [--runs 200] [--max-steps 1000000] [--fast] [--point DIM,L,SIGMA]
        [--json benchmarks/batched_ensembles.json]

Points (issue 18): 2D simple shear L = 14 at Sigma = 0.12 and 0.14, 3D L = 5 at Sigma = 0.1, the spec's settings
(damped finish), or with ``--fast`` the fast settings (``fast_settings``: dt_factor 0.4, the FIRE finish, whose
hand-over to the host the batched side then includes, and the fast preparation). Each seed's Sigma = 0 packing is prepared once (serial engine) and driven by both backends
(the serial engine run by run, the batched backend all runs of a point together), so the two ensembles differ
only by the backend. Near Sigma_c the runs are chaotic: round-off differences (the order of the force sums) grow
until the two backends' runs of one seed end at different MS packings, so equality is asked of distributions:
the two-sample Kolmogorov-Smirnov and Anderson-Darling p-values of gamma_ms (a run censored at the step cap
enters with the value reached, which both backends cap alike), the means with their standard errors and the
difference in units of its error, and how many seeds agree run by run (steps equal and gamma_ms to 1e-9).
One process: the preparations, the serial runs and the batched runs one after another; the JSON is rewritten
after each point, so a stopped run leaves the points done.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy import stats

from grainshear import __version__
from grainshear.params import ShearParams, fast_settings
from grainshear.protocols import prepare_packing, shear_to_ms
from grainshear.protocols.batched import shear_batch

POINTS = [(2, 14, 0.12), (2, 14, 0.14), (3, 5, 0.1)]


def _summary(values: np.ndarray) -> dict:
    return {
        "n": int(values.size),
        "mean": float(values.mean()),
        "sem": float(values.std(ddof=1) / np.sqrt(values.size)),
        "median": float(np.median(values)),
    }


def run_point(
    dim: int, L: int, sigma: float, runs: int, max_steps: int, preps: dict, fast: bool = False
) -> dict:
    extra = fast_settings("shear", dim) if fast else {}
    params = ShearParams(dim=dim, L=L, sigma=sigma, max_steps_shear=max_steps, **extra)
    t = time.thread_time()
    for seed in range(1, runs + 1):
        if (dim, L, seed) not in preps:
            preps[(dim, L, seed)] = prepare_packing(ShearParams(dim=dim, L=L, **extra), seed)
    prep_s = time.thread_time() - t
    packings = [preps[(dim, L, s)] for s in range(1, runs + 1)]
    unprepared = sum(not p.converged for p in packings)
    packings = [p.packing for p in packings if p.converged]
    t = time.thread_time()
    serial = [shear_to_ms(p, params) for p in packings]
    serial_s = time.thread_time() - t
    t = time.thread_time()
    batched = shear_batch(packings, params, device="cpu")
    batched_s = time.thread_time() - t
    failed = [k for k, b in enumerate(batched) if isinstance(b, Exception)]
    pairs = [(s, b) for k, (s, b) in enumerate(zip(serial, batched, strict=True)) if k not in failed]
    a = np.array([s.gamma_ms for s, _ in pairs])
    b = np.array([r.gamma_ms for _, r in pairs])
    same = sum(
        s.steps == r.steps and abs(r.gamma_ms - s.gamma_ms) <= 1e-9 * abs(s.gamma_ms) for s, r in pairs
    )
    sa, sb = _summary(a), _summary(b)
    ks = stats.ks_2samp(a, b)
    perm = stats.PermutationMethod(n_resamples=2000, random_state=1)
    ad = stats.anderson_ksamp([a, b], variant="midrank", method=perm)
    grain_steps_serial = sum(s.steps for s, _ in pairs) * packings[0].N
    grain_steps_batched = sum(r.steps for _, r in pairs) * packings[0].N
    return {
        "dim": dim,
        "L": L,
        "sigma": sigma,
        "runs": runs,
        "unprepared": unprepared,
        "batched_failed": len(failed),
        "max_steps_shear": max_steps,
        "settings": "fast" if fast else "spec",
        "batched_host_steps": int(sum(r.extras.get("host_steps", 0) for _, r in pairs)),
        "batched_steps": int(sum(r.steps for _, r in pairs)),
        "serial": {**sa, "censored": int(sum(s.censored for s, _ in pairs))},
        "batched": {**sb, "censored": int(sum(r.censored for _, r in pairs))},
        "mean_difference_over_error": (sb["mean"] - sa["mean"]) / float(np.hypot(sa["sem"], sb["sem"])),
        "ks_p": float(ks.pvalue),
        "ad_p": float(ad.pvalue),
        "same_run_by_run": int(same),
        "median_steps_serial": float(np.median([s.steps for s, _ in pairs])),
        # the seeds that differ run by run: (seed, serial steps, batched steps, serial gamma_ms, batched gamma_ms)
        "differing": [
            [s.seed, s.steps, r.steps, s.gamma_ms, r.gamma_ms]
            for s, r in pairs
            if not (s.steps == r.steps and abs(r.gamma_ms - s.gamma_ms) <= 1e-9 * abs(s.gamma_ms))
        ],
        "cpu_seconds": {"prepare": prep_s, "serial": serial_s, "batched": batched_s},
        "ns_per_grain_step": {
            "serial": serial_s / grain_steps_serial * 1e9,
            "batched": batched_s / grain_steps_batched * 1e9,
        },
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=200, help="seeds per point (default 200)")
    ap.add_argument("--max-steps", type=int, default=1_000_000, help="the step cap of both backends")
    ap.add_argument("--json", metavar="OUT", help="write the figures here (after each point)")
    ap.add_argument("--fast", action="store_true", help="the fast settings (fast_settings) on both sides")
    ap.add_argument(
        "--point", action="append", default=None, metavar="DIM,L,SIGMA", help="only this point (repeatable)"
    )
    args = ap.parse_args(argv)
    points = POINTS
    if args.point:
        points = [(int(d), int(L), float(s)) for d, L, s in (p.split(",") for p in args.point)]
    out: dict = {
        "version": __version__,
        "device": "cpu",
        "gpu": None,
        "gpu_reason": "no NVIDIA GPU on this machine, none lent to this task",
        "points": [],
    }
    preps: dict = {}
    for dim, L, sigma in points:
        res = run_point(dim, L, sigma, args.runs, args.max_steps, preps, fast=args.fast)
        out["points"].append(res)
        print(json.dumps(res), flush=True)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(out, fh, indent=2)
                fh.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
