"""``grainshear merge``: fold runs into a results directory from other results directories and run tables.

    grainshear merge runs/large runs/laptop runs/cluster                 # results directories
    grainshear merge runs/large docs/results/large/runs/shear2d/         # a folder of committed chunks
    grainshear merge runs/large docs/results/medium/runs/shear2d.csv.gz \\
        --study docs/results/medium/studies/shear2d.toml                  # a table without parameter columns

A run already in DEST is left as it is (merging twice changes nothing; the order of the sources does not
matter); a source of another study is refused whole (exit 2, nothing written) unless --other-study DIR takes
it. See grainshear.study.merge for the rules.
"""

from __future__ import annotations

import json

from .args import add_json_flag

__all__ = ["SUMMARY", "add_arguments", "run"]


#: the line of ``grainshear --help`` that names ``grainshear merge``
SUMMARY = "fold runs from results directories and run tables into one results directory"


def add_arguments(p) -> None:
    p.add_argument("dest", metavar="DEST", help="the results directory to merge into (created if missing)")
    p.add_argument(
        "sources",
        metavar="SOURCE",
        nargs="+",
        help="a results directory, a run table (.csv, .csv.gz) or a folder of run-table chunks",
    )
    p.add_argument(
        "--study",
        metavar="STUDY.toml",
        help="the study the tables were made with (needed for tables without param_* columns)",
    )
    p.add_argument(
        "--other-study",
        metavar="DIR",
        help="a results directory for the runs of sources that belong to another study than DEST's",
    )
    add_json_flag(p, "print the summary as JSON")


def run(args) -> int:
    from ..atomic import check_writable_dir
    from ..study.merge import merge

    check_writable_dir(
        args.dest, "DEST"
    )  # before any source is read: a DEST that cannot be made is bad input
    if args.other_study is not None:
        check_writable_dir(args.other_study, "--other-study")
    summary = merge(
        args.dest,
        args.sources,
        study=args.study,
        other=args.other_study,
        progress=None if args.json else (lambda line: print(f"  read {line}")),
    )
    if args.json:
        print(json.dumps(summary.to_dict()))
        return 0
    for s in summary.sources:
        extra = f", {s['other']} into --other-study" if s["other"] else ""
        print(f"  {s['name']}: {s['runs']} runs, {s['added']} added, {s['present']} already there{extra}")
    print(
        f"{summary.dest}: {summary.added} runs added, {summary.present} already there"
        f"{f', {summary.other} into the other study' if summary.other else ''} ({summary.seconds:.1f} s)"
    )
    return 0
