"""The fast settings against the spec's at the large study's sizes, as ensembles (issue 28, "faithful at these
sizes"): 2D simple shear, L = 20 (and 28 with --L 20 28), Sigma = 0.10 and 0.12, each setting with its own
preparations, 200 seeds per point and setting.

    python benchmarks/fast_validation.py --out ~/runs/fastval [--runs 200] [--L 20] [--workers 2] \\
        [--json benchmarks/fast_validation.json]
    python benchmarks/fast_validation.py --out ~/runs/fastval --settings fast dt fireprep --sigma 0.10 \
        --analyse-only --json benchmarks/fast_validation.json

``--settings`` names the settings compared with the spec's (:data:`SETTINGS`: "fast", the first fast settings;
"dt", dt_factor 0.4 alone; "fireprep", dt_factor 0.4 and the FIRE finish in the preparation too), each a sweep
of its own under ``--out``; ``--sigma`` the Sigma values run.

The fast settings are the large study's (the medium study's: the FIRE finish, dt_factor 0.4, the pushed
placement at phi0 0.6, fire_switch_prepare 1); the spec's are the defaults (the damped finish, dt_factor 0.1,
random sequential addition). Both censor at strain 2. Per point the JSON gives each ensemble's n, censored
fraction, mean (the exponential MLE and the Kaplan-Meier restricted mean) with its error, the KS and
Anderson-Darling two-sample p-values, the mean pull and the CPU cost per run (:func:`ensembles.compare_point`).
Cost: the spec's settings about 10x the fast ones; at L = 20 about 25 CPU s a run, so 200 seeds x 2 Sigma x
the spec's settings is about 3 CPU hours, the fast ones 0.3 (L = 28: about 4x both).
"""

from __future__ import annotations

import argparse
import os
import sys

from ensembles import compare_point, write_json

from grainshear import __version__
from grainshear.sweep import SweepSpec, load_results, run_sweep

FAST = {"finish": "fire", "placement": "pushed", "phi0": 0.6, "fire_switch_prepare": 1.0, "dt_factor": 0.4}
#: the settings compared with the spec's: "fast" (the large study's first batches), "dt" (the larger time step
#: alone, the spec's placement and damped dynamics otherwise), "fireprep" (the larger time step and the FIRE
#: finish, the spec's placement: the FIRE finish's preparation from a residual of 0.1)
SETTINGS = {
    "spec": {},
    "fast": FAST,
    "dt": {"dt_factor": 0.4},
    "fireprep": {"dt_factor": 0.4, "finish": "fire"},
}
SIGMA = (0.10, 0.12)
CAP = {"strain_cap": 2.0}


def study(setting: str, Ls, runs: int, sigmas=SIGMA) -> SweepSpec:
    params = {**CAP, **SETTINGS[setting]}
    return SweepSpec.from_dict(
        {
            "name": f"fastval-{setting}",
            "geometry": "shear",
            "dim": 2,
            "L": list(Ls),
            "sigma": list(sigmas),
            "runs": int(runs),
            "base_seed": 20_000,
            "params": params,
        }
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="directory of the two sweeps (outside the checkout)")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--L", type=int, nargs="+", default=[20])
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--settings", nargs="+", default=["fast"], choices=[s for s in SETTINGS if s != "spec"],
                    help="the settings compared with the spec's (default: fast)")  # fmt: skip
    ap.add_argument("--sigma", type=float, nargs="+", default=list(SIGMA))
    ap.add_argument("--analyse-only", action="store_true")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    dirs = {s: os.path.join(args.out, s) for s in ("spec", *args.settings)}
    if not args.analyse_only:
        for rounds in sorted({min(50, args.runs), args.runs}):  # a stopped validation has balanced ensembles
            for s in (*args.settings, "spec"):
                run_sweep(study(s, args.L, rounds, args.sigma), dirs[s], workers=args.workers)
    ref = load_results(dirs["spec"])
    res = {"version": __version__, "fast": FAST, "settings": {s: SETTINGS[s] for s in args.settings}, "cap": CAP,
           "points": []}  # fmt: skip
    for setting in args.settings:
        alt = load_results(dirs[setting])
        for (L, sigma), a in ref.groupby(["L", "sigma"]):
            b = alt[(alt.L == L) & (alt.sigma == sigma)]
            a, b = a[a.status != "failed"], b[b.status != "failed"]
            if len(a) and len(b):
                res["points"].append({"setting": setting, "L": int(L), "sigma": float(sigma),
                                      **compare_point(a, b, "gamma_ms")})  # fmt: skip
    for p in res["points"]:
        r, f = p["ref"], p["alt"]
        print(f"{p['setting']}, L = {p['L']}, Sigma = {p['sigma']:g}: spec {r['n']} runs <gamma_ms> {r['mean']:.4g} "
              f"+- {r['err']:.2g}, {p['setting']} {f['n']} runs {f['mean']:.4g} +- {f['err']:.2g}; pull "
              f"{p['mean_pull']:+.2f}, KS p {p['ks_p']:.2g}, AD p {p['ad_p']}")  # fmt: skip
    write_json(args.json, res, allow_nan=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
