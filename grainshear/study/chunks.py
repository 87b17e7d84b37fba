"""Committed run tables that grow by new files: one chunk per batch, never a rewritten one.

A study that outlives a session commits its runs under ``docs/results/<study>/runs/<geometry>/`` as
``part-0001.csv.gz``, ``part-0002.csv.gz``, ...: each chunk holds the runs of one batch that no earlier chunk
holds, so the repository carries each run once, not every earlier version of a growing table. The next
session merges the folder (``grainshear merge DEST docs/results/<study>/runs/<geometry>/``) and continues.
"""

from __future__ import annotations

import glob
import os
import re

import pandas as pd

from ..atomic import atomic_path
from ..errors import ParameterError
from ..sweep import load_results

__all__ = ["TABLE_SUFFIXES", "chunk_files", "chunked_task_ids", "write_chunk"]

_PART = re.compile(r"^part-(\d{4,})\.csv\.gz$")
#: the names of merge sources that are run tables (``source`` of a merged run): their runs are not chunked again
TABLE_SUFFIXES = (".csv", ".csv.gz")


def chunk_files(folder) -> list:
    """The chunks of a folder, in order (``part-NNNN.csv.gz``)."""
    folder = os.fspath(folder)
    names = [os.path.basename(f) for f in glob.glob(os.path.join(folder, "part-*.csv.gz"))]
    return [os.path.join(folder, n) for n in sorted(n for n in names if _PART.match(n))]


def chunked_task_ids(folder) -> set:
    """The task ids every chunk of ``folder`` holds."""
    ids: set = set()
    for f in chunk_files(folder):
        ids.update(pd.read_csv(f, usecols=["task_id"]).task_id.astype(str))
    return ids


def write_chunk(out, folder, geometry: str | None = None) -> tuple[str | None, int]:
    """Write the runs of the results directory ``out`` that no chunk of ``folder`` holds as its next chunk.

    Parameters
    ----------
    out : a results directory; folder : the chunks' folder (created if missing);
    geometry : str, optional: only the runs of this geometry ("shear" or "riverbed").

    Returns
    -------
    (path of the new chunk or None when every finished run is already chunked, number of runs written).
    Failed runs are not written (a later session runs them again), nor runs merged in from a run table (their
    ``source`` ends in .csv or .csv.gz: that table holds them, e.g. another study's committed runs that this
    one started from); runs merged from another results directory are written. Every stored row is written
    (each run under each cap it was run with), with its parameter columns, so the chunk merges without a
    study file.
    """
    folder = os.fspath(folder)
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise ParameterError(f"--chunks: {folder!r} exists and is not a folder")
    df = load_results(out, each_run_once=False)
    if geometry is not None:
        df = df[df.geometry == geometry]
    df = df[df.status != "failed"]
    if "source" in df:  # runs merged in from a run table are committed already, in that table
        df = df[~df["source"].fillna("").astype(str).str.endswith(TABLE_SUFFIXES)]
    done = chunked_task_ids(folder) if os.path.isdir(folder) else set()
    new = df[~df.task_id.astype(str).isin(done)]
    if new.empty:
        return None, 0
    parts = chunk_files(folder)
    k = 1 + max((int(_PART.match(os.path.basename(f)).group(1)) for f in parts), default=0)  # type: ignore[union-attr]
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"part-{k:04d}.csv.gz")
    drop = [c for c in ("traceback", "packing_file", "init_file", "worker", "cap") if c in new]
    with atomic_path(path) as tmp:
        new.drop(columns=drop).to_csv(tmp, index=False, compression="gzip")
    return path, len(new)
