"""The run directory of a recorded driven run: its layout, and reading it back.

A run directory holds ``frames/frame_NNNNNN.npz`` (each a :class:`~grainshear.model.state.Packing` file that
``grainshear show`` draws), ``frames.csv`` (one row per frame) and ``log.csv`` (one row per block of the
engine). :func:`grainshear.io.record.record_run` writes them while it drives the run; :func:`read_run` and
:func:`read_log` read them back. Strains are dimensionless (riverbed: displacements in D), forces in
p D^(d-1).
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.state import Packing

#: Columns of the log CSV (the value column is "strain" for simple shear, "displacement" for the riverbed).
LOG_COLUMNS = ("stage", "step", "{value}", "residual", "max_speed", "steps_per_second", "wall_seconds")
#: Columns of the frame index.
FRAME_COLUMNS = ("frame", "step", "{value}", "residual", "max_speed", "file")
FRAMES_DIR = "frames"
#: a frame's meta status while the run goes on (the last frame carries the run's RunStatus)
FRAME_RUNNING = "running"
FRAME_INDEX = "frames.csv"
LOG_NAME = "log.csv"


def value_name(geometry: str) -> str:
    """Name of the order-parameter column: "strain" (simple shear) or "displacement" (riverbed)."""
    return "displacement" if geometry == "riverbed" else "strain"


class CsvWriter:
    """Rows appended and flushed one by one, so that a run stopped half-way leaves a readable file."""

    def __init__(self, path, header):
        self.path = path
        self.fh = open(path, "w", newline="")  # noqa: SIM115 - kept open, closed by close()
        self.w = csv.writer(self.fh)
        self.w.writerow(header)

    def row(self, values):
        self.w.writerow(values)
        self.fh.flush()

    def close(self):
        self.fh.close()


def _read_csv(path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ParameterError(f"{os.fspath(path)!r} is empty, not a grainshear CSV")
    return rows[0], rows[1:]


def read_log(path) -> dict:
    """Read a run's log CSV into columns.

    Parameters
    ----------
    path : path of a log written by :func:`~grainshear.io.record.record_run`.

    Returns
    -------
    dict: "stage" (list of str) and float64 arrays "step", "strain" or "displacement", "residual",
    "max_speed", "steps_per_second", "wall_seconds" (whichever the file has), plus "value_name".

    Raises
    ------
    ParameterError
        If the file is missing or lacks the step and residual columns.
    """
    if not os.path.isfile(path):
        raise ParameterError(f"no such log file {os.fspath(path)!r}")
    try:
        header, rows = _read_csv(path)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ParameterError(f"cannot read {os.fspath(path)!r} as a CSV log ({exc})") from exc
    need = {"step", "residual"}
    if not need <= set(header) or not ({"strain", "displacement"} & set(header)):
        raise ParameterError(
            f"{os.fspath(path)!r} is not a grainshear run log (columns {header}; need step, "
            "strain or displacement, residual)"
        )
    out = {"value_name": "strain" if "strain" in header else "displacement"}
    for k, name in enumerate(header):
        col = [r[k] for r in rows if len(r) == len(header)]
        if name == "stage":
            out[name] = col
        else:
            try:
                out[name] = np.array(col, dtype=float)
            except ValueError as exc:
                raise ParameterError(f"column {name!r} of {os.fspath(path)!r} is not numeric") from exc
    return out


@dataclass(frozen=True)
class RunFrames:
    """The frames of a recorded run.

    Attributes
    ----------
    run_dir : str.
    files : list of str, the frame files in order.
    step : (n,) int64; value : (n,) float64, strain (or displacement, in D); residual, max_speed : (n,).
    value_name : "strain" or "displacement".
    """

    run_dir: str
    files: list
    step: np.ndarray
    value: np.ndarray
    residual: np.ndarray
    max_speed: np.ndarray
    value_name: str

    def __len__(self) -> int:
        return len(self.files)

    def packing(self, k: int) -> Packing:
        """Frame ``k`` as a Packing."""
        return Packing.from_npz(self.files[k])


def read_run(run_dir) -> RunFrames:
    """Read the frame index of a run directory written by :func:`~grainshear.io.record.record_run`.

    Raises
    ------
    ParameterError
        If ``run_dir`` is not a directory with a frames.csv, or a listed frame file is missing.
    """
    run_dir = os.fspath(run_dir)
    index = os.path.join(run_dir, FRAME_INDEX)
    if not os.path.isdir(run_dir) or not os.path.isfile(index):
        raise ParameterError(
            f"{run_dir!r} is not a run directory with frames (no {FRAME_INDEX}); record one "
            "with grainshear run --frames-every-steps K (or --frames-every-strain DG)"
        )
    header, rows = _read_csv(index)
    vname = "strain" if "strain" in header else "displacement"
    if not {"frame", "step", vname, "residual", "file"} <= set(header):
        raise ParameterError(f"{index!r} is not a grainshear frame index (columns {header})")
    col = {name: k for k, name in enumerate(header)}
    rows = [r for r in rows if len(r) == len(header)]
    if not rows:
        raise ParameterError(f"{index!r} lists no frames")
    files = [os.path.join(run_dir, r[col["file"]]) for r in rows]
    missing = [f for f in files if not os.path.isfile(f)]
    if missing:
        raise ParameterError(
            f"{len(missing)} frame file(s) listed in {index!r} are missing, e.g. {missing[0]!r}"
        )
    return RunFrames(
        run_dir=run_dir,
        files=files,
        step=np.array([int(r[col["step"]]) for r in rows]),
        value=np.array([float(r[col[vname]]) for r in rows]),
        residual=np.array([float(r[col["residual"]]) for r in rows]),
        max_speed=np.array([float(r[col["max_speed"]]) for r in rows])
        if "max_speed" in col
        else np.full(len(rows), np.nan),
        value_name=vname,
    )
