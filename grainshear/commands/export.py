"""``grainshear export``: write a sweep's run table as CSV or Parquet, or one packing for other tools.

    grainshear export runs/tiny-2d --format csv                  # -> runs/tiny-2d/runs.csv
    grainshear export runs/tiny-2d --format parquet -o runs.parquet   # needs pyarrow (or fastparquet)
    grainshear export runs/tiny-2d --format csv -o -             # to stdout
    grainshear export runs/x/final.npz --format extxyz           # a packing: extxyz, gsd or vtk

The run table is :func:`grainshear.sweep.load_results`: one row per finished run.
"""

from __future__ import annotations

import importlib.util
import os

from ..atomic import check_writable_file
from ..errors import ParameterError
from ..export import TABLE_FORMATS
from .args import note

PACKING_FORMATS = ("extxyz", "gsd", "vtk")
PACKING_SUFFIX = {"extxyz": ".xyz", "gsd": ".gsd", "vtk": ".vtk"}


#: the line of ``grainshear --help`` that names ``grainshear export``
SUMMARY = "write a sweep's run table (csv, parquet) or a packing (extxyz, gsd, vtk)"


def add_arguments(p) -> None:
    p.add_argument(
        "source", metavar="DIR|PACKING.npz", help="a sweep's --out directory, or a packing .npz file"
    )
    p.add_argument(
        "--format",
        dest="fmt",
        default=None,
        choices=TABLE_FORMATS + PACKING_FORMATS,
        help="csv (default for a directory) or parquet; extxyz, gsd or vtk for a packing",
    )
    p.add_argument(
        "-o",
        "--output",
        default=None,
        metavar="PATH",
        help="file to write (default: DIR/runs.csv or .parquet; the packing's name with the "
        "format's suffix); '-' writes CSV to stdout",
    )
    p.add_argument("--pending", action="store_true", help="also list the runs not finished yet")
    p.add_argument(
        "--chunks",
        metavar="FOLDER",
        help="write the runs no chunk of FOLDER holds yet as its next chunk, FOLDER/part-NNNN.csv.gz "
        "(how a committed study grows: never a rewritten file)",
    )
    p.add_argument(
        "--geometry",
        choices=("shear", "riverbed"),
        help="with --chunks: only the runs of this geometry",
    )


def _export_table(args) -> int:
    from ..export import export_runs

    if args.chunks:
        return _export_chunk(args)
    done = export_runs(args.source, args.output, args.fmt or "csv", pending=args.pending)
    if done.path != "-":
        print(f"{done.path}: {done.rows} runs, {done.columns} columns")
    return 0


def _export_chunk(args) -> int:
    from ..study.chunks import write_chunk
    from ..sweep.layout import db_path

    if args.fmt not in (None, "csv") or args.output or args.pending:
        raise ParameterError("--chunks writes csv.gz chunks: it takes no --format, -o or --pending")
    if not os.path.isfile(db_path(args.source)):
        raise ParameterError(f"{args.source!r} holds no sweep store; give the --out directory of a sweep")
    path, n = write_chunk(args.source, args.chunks, geometry=args.geometry)
    print(f"{path}: {n} runs" if path else f"{args.chunks}: every finished run is already in a chunk")
    return 0


def _export_packing(args) -> int:
    fmt = args.fmt
    if fmt is not None and fmt not in PACKING_FORMATS:
        raise ParameterError(
            f"--format {fmt} is for a sweep directory; a packing exports as {', '.join(PACKING_FORMATS)}"
        )
    if importlib.util.find_spec("grainshear.io") is None:
        note(
            "export", "exporting a packing needs grainshear.io.export_packing, which this installation lacks"
        )
        return 1
    from ..io import export_packing

    out = args.output
    if out is None:
        out = os.path.splitext(args.source)[0] + PACKING_SUFFIX[fmt or "extxyz"]
    check_writable_file(out, "-o/--output")
    written = export_packing(args.source, out, fmt)
    print(written)
    return 0


def run(args) -> int:
    if os.path.isdir(args.source):
        return _export_table(args)
    if args.source.endswith(".npz"):
        return _export_packing(args)
    raise ParameterError(f"{args.source!r} is neither a sweep directory nor a packing .npz file")
