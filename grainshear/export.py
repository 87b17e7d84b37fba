"""A sweep's run table written as CSV or Parquet: what ``grainshear export DIR`` does, as one call.

The table is :func:`grainshear.sweep.load_results` (one row per finished run; with ``pending``, the runs not
finished yet too). Every input is checked before anything is read or written; the file is written
atomically (complete or absent).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import sys

from .atomic import atomic_path, check_writable_file
from .errors import ParameterError

#: the formats of a run table
TABLE_FORMATS = ("csv", "parquet")


def parquet_engine() -> str:
    """The installed Parquet engine of pandas ("pyarrow" or "fastparquet").

    Raises
    ------
    ParameterError : neither is installed (``pip install pyarrow``).
    """
    for name in ("pyarrow", "fastparquet"):
        if importlib.util.find_spec(name) is not None:
            return name
    raise ParameterError(
        "--format parquet needs pyarrow (or fastparquet), which is not installed: "
        "pip install pyarrow, or use --format csv"
    )


@dataclasses.dataclass(frozen=True)
class ExportedTable:
    """What :func:`export_runs` wrote: ``path`` ("-" for the stream), ``rows`` (runs), ``columns``."""

    path: str
    rows: int
    columns: int


def export_runs(
    source, output=None, fmt: str = "csv", *, pending: bool = False, stream=None
) -> ExportedTable:
    """Write the run table of the sweep results directory ``source``.

    Parameters
    ----------
    source : path of a sweep's results directory (its ``--out``).
    output : path of the file to write, "-" for CSV on ``stream`` (default ``sys.stdout``), or None for
        ``source/runs.csv`` (``runs.parquet``).
    fmt : "csv" or "parquet" (needs pyarrow or fastparquet).
    pending : bool, list the runs not finished yet too.

    Returns
    -------
    ExportedTable.

    Raises
    ------
    ParameterError
        Bad input (the format, a directory without a sweep store, an output that cannot be written), before
        anything is written. StoreError: a store that cannot be read.
    """
    from .sweep import load_results
    from .sweep.layout import db_path

    source = os.fspath(source)
    if fmt not in TABLE_FORMATS:
        raise ParameterError(f"--format {fmt} is for packings; a sweep directory exports as csv or parquet")
    if not os.path.isfile(db_path(source)):
        raise ParameterError(f"{source!r} holds no sweep store; give the --out directory of a sweep")
    engine = None
    if fmt == "parquet":
        if output == "-":
            raise ParameterError("-o - (stdout) is for csv only")
        engine = parquet_engine()
    out = os.fspath(output) if output is not None else os.path.join(source, f"runs.{fmt}")
    if out != "-":
        check_writable_file(out, "-o/--output")
    df = load_results(source, include_pending=pending)
    if out == "-":
        df.to_csv(stream if stream is not None else sys.stdout, index=False)
    else:
        with atomic_path(out) as tmp:
            if fmt == "csv":
                df.to_csv(tmp, index=False)
            else:
                df.to_parquet(tmp, index=False, engine=engine)
    return ExportedTable(path=out, rows=len(df), columns=len(df.columns))


__all__ = ["TABLE_FORMATS", "ExportedTable", "export_runs", "parquet_engine"]
