r"""``grainshear reproduce``: the paper's whole study at a chosen scale, ending in one report beside the paper.

    grainshear reproduce --scale smoke --out demo-out                 # minutes on 2 cores: the pipeline
    grainshear reproduce --scale small --out runs/small               # under an hour on 2 cores
    grainshear reproduce --scale paper --out runs/paper --scheduler tcp://host:8786   # the paper's design
    grainshear reproduce --scale paper --out runs/paper --fast --slurm --slurm-jobs 100 \
        --slurm-option walltime=04:00:00 --checkpoint-every 300 --bundle-seconds 60     # ... on Slurm

Runs the shipped studies (3D and 2D simple shear, the 2D riverbed; `--show-studies` prints their paths, to
copy as templates for `grainshear sweep`), fits and measures, and writes DIR/report/index.html and report.md.
Re-running on the same --out continues the sweeps (--retry-failed also runs again the runs recorded as
failed); --report-only rewrites the report from what DIR holds.
Exit status: 0 done, 1 some runs failed or another sweep holds DIR, 2 bad input (nothing written),
130 interrupted (finished runs are kept; run again to continue).
"""

from __future__ import annotations

import shlex
import sys
import time
from contextlib import nullcontext

from ..errors import ParameterError
from .args import add_quiet_flag, add_retry_failed_flag, note
from .execution import (
    add_execution_arguments,
    check_execution_arguments,
    execution_argv,
    scheduler_for,
    sigterm_interrupts,
    sweep_options,
)

#: the line of ``grainshear --help`` that names ``grainshear reproduce``
SUMMARY = "run the paper's study at a scale and write the report beside the paper"


def add_arguments(p) -> None:
    from ..study import GEOMETRIES, SCALES

    p.add_argument(
        "--scale",
        choices=SCALES,
        default=None,
        help="smoke (minutes), small (under an hour on 2 cores) or paper (the paper's design); "
        "required except with --show-studies",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (created; resumed if present)")
    add_execution_arguments(p)
    p.add_argument(
        "--geometry",
        action="append",
        choices=GEOMETRIES,
        default=None,
        help="run only this geometry (repeatable; default all three)",
    )
    add_retry_failed_flag(p)
    p.add_argument(
        "--fast",
        action="store_true",
        help="add the fast settings to every study (see grainshear.params.fast_settings: FIRE finish; "
        "dt_factor 0.4, validated as ensembles; the fast preparation in 2D "
        "shear): 3-7 times fewer steps; use a DIR of its own",
    )
    p.add_argument(
        "--friction",
        type=float,
        default=0.0,
        metavar="MU",
        help="frictional grains: the Coulomb coefficient mu in every study (not with --fast); use a DIR of "
        "its own",
    )
    p.add_argument(
        "--report-only",
        action="store_true",
        help="run no sweep: rewrite the report from what DIR holds (partial if runs are missing)",
    )
    p.add_argument(
        "--show-studies",
        action="store_true",
        help="print the paths of the shipped study files (of --scale, or of every scale) and exit",
    )
    add_quiet_flag(p)


class _LineProgress:
    """Sweep progress as a line every ``every`` seconds (for logs: no carriage returns)."""

    def __init__(self, stream, every: float = 30.0):
        self.stream, self.every, self.last = stream, every, 0.0

    def __call__(self, p) -> None:
        from ..sweep.progress import format_seconds

        now = time.monotonic()
        if not p.finished and now - self.last < self.every:
            return
        self.last = now
        self.stream.write(
            f"  {p.done + p.failed}/{p.total} runs  done {p.done}  failed {p.failed}  "
            f"censored {p.censored}  running {p.running}  ETA {format_seconds(p.eta)}\n"
        )
        self.stream.flush()


def run(args) -> int:
    from ..reproduce import check_out, check_workers, reproduce
    from ..study import GEOMETRIES, SCALES, study_path
    from ..sweep import ProgressBar

    geometries = tuple(args.geometry) if args.geometry else GEOMETRIES
    if args.show_studies:
        for scale in (args.scale,) if args.scale else SCALES:
            for g in geometries:
                print(study_path(scale, g))
        return 0
    if args.scale is None:
        raise ParameterError(f"--scale is required: one of {', '.join(SCALES)}")
    if args.out is None:
        raise ParameterError("--out DIR is required (the directory to write the sweeps and the report into)")
    check_workers(args.workers)
    check_execution_arguments(args)
    check_out(args.out, "--out")
    err = sys.stderr
    if args.quiet:
        progress = None
    elif err.isatty():
        progress = ProgressBar(err)
    else:
        progress = _LineProgress(err)

    def log(msg: str) -> None:
        if not args.quiet:
            if err.isatty():
                err.write("\r\x1b[K")
            err.write(f"grainshear reproduce: {msg}\n")
            err.flush()

    command = (
        shlex.join(["grainshear", *sys.argv[1:]])
        if "reproduce" in sys.argv[1:3]
        else shlex.join(
            ["grainshear", "reproduce", "--scale", args.scale, "--out", args.out]
            + execution_argv(args)
            + [x for g in (args.geometry or []) for x in ("--geometry", g)]
            + (["--retry-failed"] if args.retry_failed else [])
            + (["--report-only"] if args.report_only else [])
            + (["--fast"] if args.fast else [])
            + (["--friction", repr(args.friction)] if args.friction else [])
        )
    )
    try:
        with (
            sigterm_interrupts(),
            scheduler_for(args) if not args.report_only else nullcontext(args.scheduler) as scheduler,
        ):
            result = reproduce(
                args.scale,
                args.out,
                workers=args.workers,
                scheduler=scheduler,
                geometries=geometries,
                run=not args.report_only,
                progress=progress,
                log=log,
                command=command,
                retry_failed=args.retry_failed,
                fast=args.fast,
                friction=args.friction,
                **sweep_options(args),
            )
    except KeyboardInterrupt:
        note(
            "reproduce",
            f"interrupted; the finished runs are in {args.out} (run again to continue, "
            "or add --report-only for a partial report now)",
        )
        return 130
    drawn = sum(1 for f in result.figures if not f.skipped)
    skipped = [f.name for f in result.figures if f.skipped]
    print(f"report: {result.index_html}")
    print(f"        {result.report_md}")
    print(
        f"{drawn} figures drawn"
        + (f", {len(skipped)} not drawn ({', '.join(skipped)}; the report says why)" if skipped else "")
        + f"; {result.wall_seconds:.0f} s"
    )
    for g, a in result.analyses.items():
        if a.fit is not None:
            f = a.fit
            print(
                f"{g}: Sigma_c = {f.sigma_c:.4g} +- {f.sigma_c_err:.2g}, nu = {f.nu:.3g} +- {f.nu_err:.2g}, "
                f"beta/nu = {f.beta_over_nu:.3g} +- {f.beta_over_nu_err:.2g} (chi2/n = {f.chi2_per_dof:.3g}); "
                + ("reliable" if f.reliable else "not reliable")
            )
        else:
            print(f"{g}: no fit ({a.fit_error})")
    if not result.complete:
        note("reproduce", "the report is partial (runs are missing); run again to continue")
    if result.failed:
        note("reproduce", f"{result.failed} runs failed; the report lists their errors")
        return 1
    return 0
