"""Calibration of the critical fit on synthetic studies with a known answer (issue 29).

    python benchmarks/fit_calibration.py [--draws 100] [--size-draws 200] [--cases paper2d,one_side,...]
                                         [--json benchmarks/fit_calibration.json]

Each case of :data:`grainshear.analysis.calibration.CASES` (several truths; with and without a correction to
scaling; designs that can and cannot see Sigma_c) is drawn ``--draws`` times (``paper2d``: ``--size-draws``)
and fitted as ``grainshear fit`` fits a run table, except that the bootstrap is off (``n_bootstrap=0``: the
95 % intervals are the profile-chi^2 ones) and so is the collapse cross-check (it only adds a warning), to fit
the CPU budget. Per case it writes:

- coverage of each 95 % interval (how often it holds the truth) and the pooled one;
- interval width against the real scatter: the mean width of the closed intervals against the central 95 %
  range of the estimates over the draws (1 when the intervals are as wide as the scatter says they should be);
- the reliability flag: how often it is true (on designs that can see Sigma_c, 1 - that is its false-alarm
  rate; on those that cannot, that is its miss rate), and the coverage among the reliable draws;
- how often the correction to scaling was kept (the likelihood-ratio test at 5 %);
- the median number of warnings;
- the one consistency rule against the paper's 2D values with their errors: how often "not consistent" with
  the published central values as printed (``at_published``) and with published values drawn about the truth
  with the quoted errors (``scattered_published``, the rule's null: both results scatter about one truth). At
  the paper's values that is the rule's size; at Sigma_c = 0.12 (one paper sigma away) its power.

CPU seconds (``time.process_time``) of this process; results are written after every case, so an interrupted
run keeps what it finished. Not in CI.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from grainshear import __version__  # noqa: E402
from grainshear.analysis import FitOptions, fit_critical  # noqa: E402
from grainshear.analysis.calibration import CASES, draw, score  # noqa: E402
from grainshear.errors import ParameterError  # noqa: E402

NAMES = ("sigma_c", "nu", "beta_over_nu")
#: as grainshear fit, without the bootstrap and the collapse cross-check (see the module docstring)
OPTIONS = FitOptions(n_bootstrap=0, collapse_check=False)


def _rate(xs) -> float | None:
    xs = list(xs)
    return None if not xs else float(np.mean(xs))


def summarise(case, rows: list[dict], failed: int) -> dict:
    ok = list(rows)
    out: dict = {
        "what": case.what,
        "sees_sigma_c": case.sees,
        "draws": len(rows) + failed,
        "fit_failed": failed,
    }
    if not ok:
        return out
    cover = {n: _rate(r[f"{n}_covered"] for r in ok) for n in NAMES}
    out["coverage_95"] = cover
    out["coverage_95_pooled"] = _rate(r[f"{n}_covered"] for r in ok for n in NAMES)
    width = {}
    for n in NAMES:
        est = np.array([r[n] for r in ok])
        spread = float(np.subtract(*np.percentile(est, [97.5, 2.5]))) if len(est) > 3 else None
        closed = [r[f"{n}_width"] for r in ok if r[f"{n}_width"] is not None and not r[f"{n}_open"]]
        w = float(np.mean(closed)) if closed else None
        width[n] = {
            "mean_width_closed": w,
            "estimates_central_95": spread,
            "ratio": None if (w is None or not spread) else w / spread,
            "open_share": _rate(r[f"{n}_open"] for r in ok),
            "bias": float(np.mean(est) - case.truth[n]),
        }
    out["width_vs_scatter"] = width
    rel = [r for r in ok if r["reliable"]]
    out["reliable_share"] = _rate(r["reliable"] for r in rows + [{"reliable": False}] * failed)
    out["coverage_95_when_reliable"] = _rate(r[f"{n}_covered"] for r in rel for n in NAMES)
    out["correction_kept_share"] = _rate(r["correction_kept"] for r in ok)
    out["median_warnings"] = statistics.median(r["n_warnings"] for r in ok)
    for key in ("at_published", "scattered_published"):
        v = [r[f"verdict_{key}"] for r in ok]
        out[f"not_consistent_{key}"] = _rate(x == "not consistent" for x in v)
        out[f"no_verdict_{key}"] = _rate(x == "no verdict" for x in v)
    out["joint_only_share"] = _rate(r["joint_only"] for r in ok)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=100)
    ap.add_argument("--size-draws", type=int, default=200, help="draws of the paper2d case (the rule's size)")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--json", default=os.path.join(ROOT, "benchmarks", "fit_calibration.json"))
    ap.add_argument(
        "--rescore-unreliable",
        default="",
        metavar="CASES",
        help="refit only the draws of these cases (in --json) that were not reliable, after a change of the "
        "reliability rule that can only make more draws reliable (the fitted numbers do not depend on it)",
    )
    ap.add_argument(
        "--u-max",
        type=float,
        default=None,
        help="bound the windows in u too (FitOptions.u_max; write to a --json of its own, e.g. "
        "benchmarks/fit_calibration_umax.json)",
    )
    ap.add_argument(
        "--correction",
        default=OPTIONS.correction,
        help="FitOptions.correction (test, always, never, prior; write another mode to a --json of its own)",
    )
    args = ap.parse_args(argv)
    options = OPTIONS.replace(u_max=args.u_max, correction=args.correction)
    names = [c for c in args.cases.split(",") if c]
    if args.rescore_unreliable and args.cases == ",".join(CASES):
        names = []  # only the rescoring
    unknown = [c for c in names if c not in CASES]
    if unknown:
        print(f"unknown case(s) {unknown}; the cases are {', '.join(CASES)}", file=sys.stderr)
        return 2
    result = {
        "version": __version__,
        "options": options.to_dict(),
        "command": "python benchmarks/fit_calibration.py "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "cases": {},
    }
    if os.path.exists(args.json):  # keep the cases of an earlier, partial run
        with open(args.json) as fh:
            old = json.load(fh)
        result["cases"] = {k: v for k, v in old.get("cases", {}).items() if k not in names}
        result["command"] = old.get("command", "") + " ; " + result["command"]
    for name in [c for c in args.rescore_unreliable.split(",") if c]:
        case, old = CASES[name], result["cases"][name]
        rows, t0 = list(old["draws_rows"]), time.process_time()
        redo = [i for i, r in enumerate(rows) if not r["reliable"]]
        for i in redo:
            seed = rows[i]["seed"]
            rows[i] = score(fit_critical(draw(case, 7000 + seed), options), case, seed)
        s = summarise(case, rows, old["fit_failed"])
        s["cpu_seconds"] = old["cpu_seconds"] + time.process_time() - t0
        s["rescored"] = f"{len(redo)} draws that were not reliable refitted with the current rule"
        s["draws_rows"] = rows
        result["cases"][name] = s
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
        print(name, "rescored", len(redo), "reliable_share", s["reliable_share"], flush=True)
    for name in names:
        case = CASES[name]
        n = args.size_draws if name == "paper2d" else args.draws
        rows, failed, t0 = [], 0, time.process_time()
        for seed in range(n):
            try:
                fit = fit_critical(draw(case, 7000 + seed), options)
            except ParameterError:
                failed += 1
                continue
            rows.append(score(fit, case, seed))
        s = summarise(case, rows, failed)
        s["cpu_seconds"] = time.process_time() - t0
        s["draws_rows"] = rows
        result["cases"][name] = s
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
        brief = {k: v for k, v in s.items() if k not in ("draws_rows", "width_vs_scatter", "what")}
        print(name, json.dumps(brief), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
