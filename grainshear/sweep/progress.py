"""Progress of a sweep: the counts the runner reports, and a one-line bar for a terminal.

The runner calls a ``progress`` callable with a :class:`SweepProgress` after every batch of results (and about
once a second while waiting); :class:`ProgressBar` is such a callable, drawing on a stream (the CLI passes
stderr, and only when it is a terminal).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SweepProgress:
    """Counts of the runs of one study at one moment of a sweep.

    Attributes
    ----------
    total : runs the study names.
    skipped : runs already finished in the directory when this sweep began (not run again).
    done : runs finished, this sweep and before (failed ones excluded).
    censored : of ``done``, those stopped by a cap of the driven stage (strain or steps).
    failed : runs recorded as failed (this sweep and before).
    running : runs being computed now (at most the number of worker threads).
    pending : runs neither finished nor running.
    elapsed : seconds since this sweep began handing out work.
    rate : runs finished per second by this sweep (0 until the first one).
    eta : seconds left at that rate (None when unknown).
    finished : True for the last report of the sweep.
    prepare_cap : of ``done``, those whose preparation never reached MS (no value; not censored).
    """

    total: int
    skipped: int
    done: int
    censored: int
    failed: int
    running: int
    pending: int
    elapsed: float
    rate: float
    eta: float | None
    finished: bool = False
    prepare_cap: int = 0


def format_seconds(s: float | None) -> str:
    """``h:mm:ss`` (``--:--`` when unknown)."""
    if s is None:
        return "--:--"
    s = int(round(s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class ProgressBar:
    """Draw a :class:`SweepProgress` as one rewritten line: bar, done/failed/censored/running, rate, ETA.

    Parameters
    ----------
    stream : a text stream (a terminal: the line is redrawn with a carriage return).
    width : int, characters of the bar itself.
    """

    def __init__(self, stream, width: int = 30):
        self.stream = stream
        self.width = width

    def render(self, p: SweepProgress) -> str:
        ended = p.done + p.failed
        frac = ended / p.total if p.total else 1.0
        n = int(round(frac * self.width))
        return (
            f"[{'#' * n}{'.' * (self.width - n)}] {ended}/{p.total}  done {p.done}  failed {p.failed}  "
            f"censored {p.censored}  {f'prepare_cap {p.prepare_cap}  ' if p.prepare_cap else ''}running {p.running}  {p.rate:.3g} runs/s  "
            f"ETA {format_seconds(p.eta)}"
        )

    def __call__(self, p: SweepProgress) -> None:
        self.stream.write("\r" + self.render(p) + "\x1b[K")
        if p.finished:
            self.stream.write("\n")
        self.stream.flush()
