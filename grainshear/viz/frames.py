"""Recording a driven run: frames (packings every k steps or every delta-gamma) and a log CSV per block.

A run directory holds ``frames/frame_NNNNNN.npz`` (each a :class:`~grainshear.model.state.Packing` file that
``grainshear show`` draws), ``frames.csv`` (one row per frame) and ``log.csv`` (one row per block of the
engine). :func:`record_run` writes them while it drives the run; :func:`read_run` and :func:`read_log` read
them back. Strains are dimensionless (riverbed: displacements in D), forces in p D^(d-1).
"""

from __future__ import annotations

import csv
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.state import Packing
from ..protocols import iter_shear
from ..protocols.results import RunResult

#: Columns of the log CSV (the value column is "strain" for simple shear, "displacement" for the riverbed).
LOG_COLUMNS = ("stage", "step", "{value}", "residual", "max_speed", "steps_per_second", "wall_seconds")
#: Columns of the frame index.
FRAME_COLUMNS = ("frame", "step", "{value}", "residual", "max_speed", "file")
FRAMES_DIR = "frames"
FRAME_INDEX = "frames.csv"
LOG_NAME = "log.csv"
#: Steps per block when frames are taken by strain: fine enough to place frames within ~1e-3 of strain
#: (about 2e6 steps per unit strain at kappa = 1000), coarse enough that the Python overhead stays ~1%.
STRAIN_BLOCK_CHECKS = 10


def value_name(geometry: str) -> str:
    """Name of the order-parameter column: "strain" (simple shear) or "displacement" (riverbed)."""
    return "displacement" if geometry == "riverbed" else "strain"


def _positive_number(name, val, integer=False):
    if val is None:
        return None
    ok = isinstance(val, (int, np.integer)) if integer else isinstance(val, (int, float, np.number))
    if isinstance(val, bool) or not ok or not math.isfinite(float(val)) or not val > 0:
        kind = "a positive integer" if integer else "a positive number"
        raise ParameterError(f"{name} must be {kind} (got {val!r})")
    return int(val) if integer else float(val)


class _CsvWriter:
    """Rows appended and flushed one by one, so that a run stopped half-way leaves a readable file."""

    def __init__(self, path, header):
        self.path = path
        self.fh = open(path, "w", newline="")
        self.w = csv.writer(self.fh)
        self.w.writerow(header)

    def row(self, values):
        self.w.writerow(values)
        self.fh.flush()

    def close(self):
        self.fh.close()


def record_run(
    packing: Packing,
    params,
    out_dir=None,
    every_steps: int | None = None,
    every_strain: float | None = None,
    progress=None,
    *,
    log=None,
    seed: int | None = None,
    block_steps: int | None = None,
) -> RunResult:
    """Drive ``packing`` at ``params.sigma`` to the next MS packing (as :func:`~grainshear.protocols.shear_to_ms`),
    recording frames and a log.

    Parameters
    ----------
    packing : Packing, an MS packing at Sigma = 0.
    params : ShearParams or RiverbedParams with the packing's dim and L.
    out_dir : path or None, the run directory: frames go to ``out_dir/frames/``, their index to
        ``out_dir/frames.csv`` and the log to ``out_dir/log.csv`` (unless ``log`` names another file).
        Created if missing.
    every_steps : int or None, take a frame every this many steps; a positive multiple of
        ``params.n_check`` (blocks end only at MS checks, so that recording does not change the run).
    every_strain : float or None, take a frame each time the strain (riverbed: the mean displacement, in
        D) passes another multiple of this, dimensionless. Frames land at the first block end past each
        multiple (blocks of ``block_steps``, default 10 n_check steps when taking frames by strain).
    progress : callable(Progress) or None, called after every block (as in ``shear_to_ms``).
    log : path or None, the log CSV (default ``out_dir/log.csv`` when ``out_dir`` is given, else none).
        One row per block: stage, step, strain (or displacement), residual (largest net force, p D^(d-1)),
        max_speed (sqrt(p D / m)), steps_per_second, wall_seconds since the start.
    seed : int or None, recorded in the result.
    block_steps : int or None, steps per block (default: the engine's ~0.1 s blocks, or as above).

    Returns
    -------
    RunResult, equal to what ``shear_to_ms`` returns for this packing and params: blocks end only at MS
    checks, so the trajectory, the step count and gamma_ms do not depend on the recording.

    Raises
    ------
    ParameterError
        For frames asked without ``out_dir``, an every_steps that is not a multiple of n_check, a
        non-positive every_strain, an ``out_dir`` that is a file, or a packing that does not match params.

    Notes
    -----
    Frame 0 is the initial packing (step 0), and the final state is always the last frame. Each frame is
    a Packing file whose meta carries the run's params and ``frame``, ``step``, the strain and the residual.
    """
    every_steps = _positive_number("every_steps", every_steps, integer=True)
    every_strain = _positive_number("every_strain", every_strain)
    block_steps = _positive_number("block_steps", block_steps, integer=True)
    n_check = int(params.n_check)
    if every_steps is not None and every_steps % n_check:
        lo = max(n_check, every_steps // n_check * n_check)
        raise ParameterError(
            f"every_steps must be a multiple of n_check = {n_check} (got {every_steps}); "
            f"try {lo} or {lo + n_check}"
        )
    want_frames = every_steps is not None or every_strain is not None
    if want_frames and out_dir is None:
        raise ParameterError("frames (every_steps / every_strain) need an out_dir to be written to")
    if out_dir is not None and os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise ParameterError(f"out_dir {os.fspath(out_dir)!r} exists and is not a directory")
    if every_steps is not None:
        block = every_steps
    elif block_steps is not None:
        block = block_steps
    elif every_strain is not None:
        block = STRAIN_BLOCK_CHECKS * n_check
    else:
        block = None
    vname = value_name(params.geometry)
    gen = iter_shear(packing, params, seed=seed, block_steps=block)
    t0 = time.perf_counter()
    # the first block runs before any file is made: iter_shear checks the packing against params there
    result = None
    try:
        pr = next(gen)
    except StopIteration as stop:  # a run with no steps to take
        pr, result = None, stop.value
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
    if log is None and out_dir is not None:
        log = os.path.join(out_dir, LOG_NAME)
    log_w = _CsvWriter(log, [c.format(value=vname) for c in LOG_COLUMNS]) if log is not None else None
    idx_w = None
    frames_dir = None
    if want_frames:
        frames_dir = os.path.join(out_dir, FRAMES_DIR)
        os.makedirs(frames_dir, exist_ok=True)
        for old in os.listdir(frames_dir):  # a rerun into the same directory replaces the old frames
            if old.startswith("frame_") and old.endswith(".npz"):
                os.remove(os.path.join(frames_dir, old))
        idx_w = _CsvWriter(os.path.join(out_dir, FRAME_INDEX), [c.format(value=vname) for c in FRAME_COLUMNS])
    n_frames = 0
    base_meta = dict(packing.meta)
    base_meta.update(sigma=params.sigma, params=params.to_dict())
    last_frame = [None, None]

    def save_frame(snap: Packing, step, value, residual, max_speed):
        nonlocal n_frames
        name = f"frame_{n_frames:06d}.npz"
        meta = dict(base_meta)
        meta.update(
            stage="frame",
            frame=n_frames,
            step=int(step),
            residual=float(residual),
            status="running",
            value_name=vname,
        )
        meta[vname] = float(value)
        snap.meta = meta
        snap.to_npz(os.path.join(frames_dir, name))
        last_frame[:] = [snap, name]
        idx_w.row(
            [
                n_frames,
                int(step),
                repr(float(value)),
                repr(float(residual)),
                repr(float(max_speed)),
                f"{FRAMES_DIR}/{name}",
            ]
        )
        n_frames += 1

    last_step = 0
    next_strain = every_strain
    try:
        if want_frames:
            save_frame(packing.copy(), 0, 0.0, math.nan, float(np.sqrt((packing.vel**2).sum(axis=1)).max()))
        while pr is not None:
            if log_w is not None:
                log_w.row(
                    [
                        pr.stage,
                        pr.step,
                        repr(float(pr.value)),
                        repr(float(pr.residual)),
                        repr(float(pr.max_speed)),
                        repr(float(pr.steps_per_second)),
                        repr(time.perf_counter() - t0),
                    ]
                )
            if want_frames:
                take = pr.done or every_steps is not None
                if every_strain is not None and abs(pr.value) >= next_strain:
                    take = True
                    next_strain = (math.floor(abs(pr.value) / every_strain) + 1) * every_strain
                if take and pr.step != last_step:
                    save_frame(pr.snapshot(), pr.step, pr.value, pr.residual, pr.max_speed)
                    last_step = pr.step
            if progress is not None:
                progress(pr)
            try:
                pr = next(gen)
            except StopIteration as stop:
                pr, result = None, stop.value
    finally:
        for w in (log_w, idx_w):
            if w is not None:
                w.close()
    if want_frames and n_frames > 1:  # the last frame is the final state: record how the run ended
        snap, name = last_frame
        snap.meta["status"] = result.status
        snap.to_npz(os.path.join(frames_dir, name))
    return result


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
    path : path of a log written by :func:`record_run`.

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
    """Read the frame index of a run directory written by :func:`record_run`.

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
