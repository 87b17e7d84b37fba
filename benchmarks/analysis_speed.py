"""CPU time of the analysis a study ends with: the critical fit of App. B and the report's figures.

    python benchmarks/analysis_speed.py [--studies 4] [--no-report] [--json benchmarks/analysis_speed.json]

- ``fit``: :func:`grainshear.analysis.fit_critical` on ``--studies`` realistic synthetic 2D studies (censoring
  at a cap of 10, over-dispersed points, a weak 1/L correction, 80/60/50/40 runs per point at L = 7-20: the
  draws of the 95 % coverage test), 50 bootstrap refits each, no grid search and no collapse check (as that
  test fits them); CPU seconds per fit, and a digest of every fitted value and interval, so that two versions
  can be compared for bit-identical results (``--json`` of each, then compare ``fit.digest``).
- ``report``: :func:`grainshear.report.build_report` on three analysed synthetic studies (the report tests'
  shared report: 3D and 2D shear, the riverbed), CPU seconds in all and by figure file format.

CPU seconds (``time.process_time``) of this one process: honest on a loaded machine. Not in CI.
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import os
import platform
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from grainshear import __version__  # noqa: E402
from grainshear.analysis import fit_critical, realistic_runs  # noqa: E402


def bench_fit(n: int) -> dict:
    seconds, digest = [], hashlib.sha256()
    for seed in range(n):
        runs = realistic_runs(seed=1000 + seed, n_runs=(80, 60, 50, 40))
        t = time.process_time()
        r = fit_critical(runs, n_bootstrap=50, seed=seed, grid=False, collapse_check=False)
        seconds.append(time.process_time() - t)
        digest.update(repr((r.sigma_c, r.nu, r.beta_over_nu, r.ci95, r.lm_err)).encode())
        print(f"fit {seed}: {seconds[-1]:.2f} CPU s", flush=True)
    return {
        "studies": n,
        "cpu_seconds": seconds,
        "mean_cpu_seconds": sum(seconds) / n,
        "digest": digest.hexdigest(),
    }


def bench_report() -> dict:
    sys.path.insert(0, os.path.join(ROOT, "tests", "report"))
    import conftest as shared  # the report tests' synthetic studies

    import grainshear.viz.style as vs
    from grainshear.report import build_report
    from grainshear.study import paper_values

    analyses = shared._analyse()
    by_format: collections.Counter = collections.Counter()
    save = vs.save_figure

    def timed(fig, path, **kw):
        t = time.process_time()
        out = save(fig, path, **kw)
        by_format[os.path.splitext(path)[1][1:]] += time.process_time() - t
        return out

    vs.save_figure = timed
    try:
        with tempfile.TemporaryDirectory() as d:
            t = time.process_time()
            rep = build_report(
                analyses, os.path.join(d, "report"), scale="smoke", command="x", version=__version__,
                paper=paper_values(), plan=shared.PLAN,
            )  # fmt: skip
            total = time.process_time() - t
    finally:
        vs.save_figure = save
    drawn = sum(1 for e in rep.figures if e.files)
    print(f"report: {total:.1f} CPU s, {drawn} figures, by format {dict(by_format)}", flush=True)
    return {"cpu_seconds": total, "figures": drawn, "by_format": dict(by_format)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--studies", type=int, default=4, help="synthetic studies fitted (default 4)")
    ap.add_argument("--no-report", action="store_true", help="time the fits only")
    ap.add_argument("--json", metavar="OUT", help="write the figures here")
    args = ap.parse_args()
    if args.studies < 1:
        print("--studies must be an integer >= 1", file=sys.stderr)
        return 2
    out = {"version": __version__, "machine": platform.processor() or platform.machine()}
    out["fit"] = bench_fit(args.studies)
    if not args.no_report:
        out["report"] = bench_report()
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
