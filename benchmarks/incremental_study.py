"""The incremental protocol against the single-step one: per-step tables and core-seconds per (L, packing).

python benchmarks/incremental_study.py OUT [--L 14 10 7] [--seeds 30] [--cost-seeds 4] [--deadline UNIX]

For each (L, seed): prepare the Sigma = 0 packing (fast settings of 2D simple shear: FIRE finish, phi0 0.45;
strain cap 3), run the incremental path Sigma = 0.01, 0.02, ..., 0.40 until a step flows, and write one row
per step to OUT/increments.csv (the columns of grainshear.sweep.load_increments) with its process time. For
the first ``--cost-seeds`` seeds it also runs the single-step protocol at every Sigma of the same grid from
the same packing (OUT/single.csv): the cost of both protocols per (L, packing) on one Sigma grid. Rows are
appended as each task ends, so a partial run keeps what it did. Units: D = m = p = 1.
"""

import argparse
import csv
import os
import time
from multiprocessing import Pool

SIGMA_STEP, STRAIN_CAP = 0.01, 3.0
#: the incremental paths go on to 0.40 (small systems flow well above the single-step Sigma_c); the cost is
#: compared on the single-step grid, 0.01-0.21 (the per-step CPU seconds are in the table)
SIGMA_MAX, SIGMA_MAX_SINGLE = 0.40, 0.21


def _params(L, **extra):
    from grainshear.params import fast_settings, params_from_dict

    d = {"geometry": "shear", "dim": 2, "L": L, "strain_cap": STRAIN_CAP, **fast_settings("shear", 2)}
    return params_from_dict({**d, **extra})


def task(job):
    kind, L, seed = job
    from grainshear.protocols import prepare_packing, shear_to_ms
    from grainshear.protocols.incremental import shear_step, sigma_steps

    p = _params(L, sigma=SIGMA_MAX, protocol="incremental", sigma_step=SIGMA_STEP)
    t = time.process_time()
    prep = prepare_packing(p, seed)
    t_prep = time.process_time() - t
    rows = []
    if kind == "incremental":
        current = prep.packing
        for k, sig in enumerate(sigma_steps(SIGMA_MAX, SIGMA_STEP), start=1):
            t = time.process_time()
            s, _ = shear_step(current, prep.packing, p, k, sig, seed=seed)
            rows.append(
                dict(L=L, seed=seed, k=s.k, sigma=s.sigma, sigma_step=SIGMA_STEP, delta_gamma_ms=s.delta_value,
                     gamma_ms=s.value, status=str(s.status), steps=s.steps, cpu_seconds=time.process_time() - t,
                     phi_ms=s.phi_ms, prepare_cpu_seconds=t_prep)
            )  # fmt: skip
            current = s.final
            if s.status != "ms":
                break
    else:
        for s in sigma_steps(SIGMA_MAX_SINGLE, SIGMA_STEP):
            t = time.process_time()
            r = shear_to_ms(prep.packing, _params(L, sigma=s), seed=seed)
            rows.append(
                dict(
                    L=L,
                    seed=seed,
                    sigma=s,
                    gamma_ms=r.value,
                    status=str(r.status),
                    steps=r.steps,
                    cpu_seconds=time.process_time() - t,
                    prepare_cpu_seconds=t_prep,
                )
            )
    return kind, rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--L", type=int, nargs="+", default=[14, 10, 7])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--cost-seeds", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--deadline", type=float, default=None, help="Unix time after which no task starts")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    done = set()
    inc_csv, single_csv = os.path.join(a.out, "increments.csv"), os.path.join(a.out, "single.csv")
    for kind, path in (("incremental", inc_csv), ("single", single_csv)):
        if os.path.exists(path):  # a re-run goes on where an earlier one stopped
            with open(path) as fh:
                done |= {(kind, int(r["L"]), int(r["seed"])) for r in csv.DictReader(fh)}
    jobs = [("incremental", L, s) for s in range(a.seeds) for L in a.L]
    cost = [("single", L, s) for s in range(a.cost_seeds) for L in sorted(a.L)]
    jobs = [j for j in jobs if j not in done]
    cost = [j for j in cost if j not in done]
    for i, j in enumerate(cost):  # one single-step packing after every few paths
        jobs.insert(min(3 * i, len(jobs)), j)
    with Pool(a.workers) as pool:
        for kind, rows in pool.imap_unordered(task, jobs):
            path = os.path.join(a.out, f"{'increments' if kind == 'incremental' else 'single'}.csv")
            new = not os.path.exists(path)
            with open(path, "a", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(rows[0]))
                if new:
                    w.writeheader()
                w.writerows(rows)
            print(kind, rows[0]["L"], rows[0]["seed"], flush=True)
            if a.deadline and time.time() > a.deadline:
                pool.terminate()
                break


if __name__ == "__main__":
    main()
