"""Checkpoints inside a stage: the whole state of a running stage in one small npz, to continue bit for bit.

A stage (preparation or driven run, :func:`.stages.iter_stage`) given a :class:`Checkpoint` saves, between
two blocks of steps, every ``every_seconds`` seconds (or ``every_steps`` steps) of its own: the arrays of the
:class:`~grainshear.engine.integrate.Simulation` (positions and velocities in the engine's order, the Verlet
list, the plate, the counters) and of its FIRE finish, with the step reached. A stage started again with the
same checkpoint file continues from there; since it saves only between blocks, and the blocks of a stage are
the same whether it was interrupted or not, the resumed stage ends with the same gamma_ms, steps and bits as
an uninterrupted one.

The file: ``np.savez`` (no pickle; read with ``allow_pickle=False``), written to a temporary name and moved
into place (:mod:`grainshear.atomic`), holding ``sim.<name>`` and ``fire.<name>`` arrays and ``meta``, a JSON
text with the format, the stage, the run's identity (a hash of its parameters, seed and initial packing), the
step, the stage's seconds so far, the writer's pid and host, and a SHA-256 of every array. A file that is
truncated, corrupted or of another run is not used: the stage starts from its beginning (the Sigma = 0 packing
for a driven run), with a :class:`CheckpointWarning`.

With a ``deadline`` (seconds since the epoch: the end of the worker's walltime), a stage whose next block
could end within ``margin`` seconds of it saves at once and raises :class:`HandBack`: the caller gives the
task back to be continued elsewhere.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import socket
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..atomic import atomic_path, remove_temporaries

#: version of the file layout
FORMAT = 1


class CheckpointWarning(UserWarning):
    """A checkpoint could not be used (truncated, corrupted, or of another run); the stage starts over."""


class HandBack(Exception):  # noqa: N818 - what it does, not an error
    """The worker's walltime is nearly over: the stage saved its checkpoint and stopped.

    Attributes: ``stage`` (str), ``step`` (int, the step saved), ``path`` (str, the checkpoint file).
    """

    def __init__(self, stage: str, step: int, path: str):
        super().__init__(f"{stage}: handed back at step {step} (checkpoint {path})")
        self.stage, self.step, self.path = stage, int(step), path


#: the fields added after checkpoints existed, at the values that leave a run as it was (frictionless, prepared
#: with its own dt and finish): left out of identities there, so that the checkpoints of runs written before
#: they existed still match
_LATER_DEFAULTS = {
    "friction": 0.0, "kt_ratio": 2.0 / 7.0, "rot_drag": 1.0, "prepare_dt_factor": None, "prepare_finish": None,
}  # fmt: skip


def identity(stage: str, params: dict, seed, initial) -> str:
    """The identity of a stage of a run: SHA-256 of its stage name, parameters, seed and initial packing
    (with its spins and contact stretches, for a frictional packing)."""
    params = {k: v for k, v in params.items() if not (k in _LATER_DEFAULTS and v == _LATER_DEFAULTS[k])}
    h = hashlib.sha256()
    h.update(json.dumps({"stage": stage, "params": params, "seed": seed}, sort_keys=True).encode())
    arrays = [initial.pos, initial.diam, initial.vel, initial.plate_pos]
    if getattr(initial, "omega", None) is not None:
        arrays.append(initial.omega)
    if getattr(initial, "contacts", None) is not None:
        arrays.extend(initial.contacts)
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:32]


def _digest(arrays: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


@dataclass
class Saved:
    """A checkpoint read back: ``sim`` and ``fire`` state dicts, ``step``, ``elapsed`` (s), ``meta``."""

    sim: dict
    fire: dict
    step: int
    elapsed: float
    meta: dict


@dataclass
class Checkpoint:
    """Where and how often a stage saves its state (see the module's text).

    Parameters
    ----------
    path : str, the checkpoint file (``.npz``); its folder is created when the first checkpoint is written.
    every_seconds : float > 0 or None, wall-clock seconds of the stage between checkpoints.
    every_steps : int > 0 or None, steps between checkpoints (rounded up to whole blocks).
    deadline : float or None, seconds since the epoch by which the worker will be gone.
    margin : float >= 0, seconds kept in hand before ``deadline`` (beyond one block's time).
    """

    path: str
    every_seconds: float | None = None
    every_steps: int | None = None
    deadline: float | None = None
    margin: float = 30.0
    #: checkpoints written by this object, and the step of the last one
    written: int = field(default=0, init=False)
    _last_time: float = field(default=0.0, init=False, repr=False)
    _last_step: int = field(default=0, init=False, repr=False)

    def __post_init__(self):
        if self.every_seconds is not None and not self.every_seconds > 0:
            raise ValueError(f"every_seconds must be > 0 (got {self.every_seconds!r})")
        if self.every_steps is not None and not int(self.every_steps) > 0:
            raise ValueError(f"every_steps must be an integer > 0 (got {self.every_steps!r})")
        if not self.margin >= 0:
            raise ValueError(f"margin must be >= 0 s (got {self.margin!r})")
        self.path = os.fspath(self.path)

    # ------------------------------------------------------------------ reading
    def load(self, stage: str, ident: str) -> Saved | None:
        """The saved state of ``stage`` of the run ``ident``, or None (no file; or, with a
        :class:`CheckpointWarning`, an unreadable file or one of another run or stage)."""
        if not os.path.exists(self.path):
            return None
        try:
            with np.load(self.path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                arrays = {k: z[k] for k in z.files if k != "meta"}
            if meta.get("format") != FORMAT or meta.get("checksum") != _digest(arrays):
                raise ValueError("its checksum or format does not match its contents")
        except Exception as exc:  # noqa: BLE001 - any unreadable file: start the stage again
            warnings.warn(
                f"checkpoint {self.path} is unreadable ({type(exc).__name__}: {exc}); "
                f"the {stage} stage starts from its beginning",
                CheckpointWarning,
                stacklevel=3,
            )
            return None
        if meta.get("identity") != ident or meta.get("stage") != stage:
            warnings.warn(
                f"checkpoint {self.path} belongs to another run or stage ({meta.get('stage')}); "
                f"the {stage} stage starts from its beginning",
                CheckpointWarning,
                stacklevel=3,
            )
            return None
        sim = {k[4:]: v for k, v in arrays.items() if k.startswith("sim.")}
        fire = {k[5:]: v for k, v in arrays.items() if k.startswith("fire.")}
        return Saved(sim, fire, int(meta["step"]), float(meta["elapsed"]), meta)

    # ------------------------------------------------------------------ writing
    def start(self, step: int) -> None:
        """Begin counting the interval at ``step`` (a stage calls it when it starts or resumes)."""
        self._last_time = time.monotonic()
        self._last_step = int(step)

    def after_block(self, stage, ident, sim, finisher, elapsed: float, block_seconds: float) -> None:
        """Save if one is due; save and raise :class:`HandBack` when the deadline is within reach."""
        now = time.monotonic()
        if self.deadline is not None and time.time() + block_seconds + self.margin >= self.deadline:
            self.save(stage, ident, sim, finisher, elapsed)
            raise HandBack(stage, sim.step, self.path)
        due = (self.every_seconds is not None and now - self._last_time >= self.every_seconds) or (
            self.every_steps is not None and sim.step - self._last_step >= int(self.every_steps)
        )
        if due:
            self.save(stage, ident, sim, finisher, elapsed)

    def save(self, stage: str, ident: str, sim, finisher, elapsed: float) -> None:
        """Write the state of ``sim`` (and ``finisher``) now."""
        arrays = {f"sim.{k}": v for k, v in sim.get_state().items()}
        if finisher is not None:
            arrays.update({f"fire.{k}": v for k, v in finisher.get_state().items()})
        meta = {
            "format": FORMAT,
            "stage": stage,
            "identity": ident,
            "step": int(sim.step),
            "elapsed": float(elapsed),
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "time": time.time(),
            "checksum": _digest(arrays),
        }
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        with atomic_path(self.path) as tmp:
            np.savez(tmp, meta=np.array(json.dumps(meta)), **arrays)
        self.written += 1
        self._last_time = time.monotonic()
        self._last_step = int(sim.step)

    def clear(self) -> None:
        """Delete the checkpoint file (when the run has finished and its result is safe), and the temporary
        file of a save that was killed mid-write."""
        with contextlib.suppress(FileNotFoundError):
            os.remove(self.path)
        remove_temporaries(self.path)


def read_meta(path) -> dict | None:
    """The ``meta`` of a checkpoint file (stage, step, pid, ...), or None when it cannot be read."""
    try:
        with np.load(os.fspath(path), allow_pickle=False) as z:
            return json.loads(str(z["meta"]))
    except Exception:  # noqa: BLE001 - absent, partial or foreign: no meta
        return None
