"""Progress of a sweep: the counts the runner keeps and reports, and a one-line bar for a terminal.

The runner counts the runs as they finish (:class:`Tally`) and calls a ``progress`` callable with a
:class:`SweepProgress` after every batch of results (and about once a second while waiting);
:class:`ProgressBar` is such a callable, drawing on a stream (the CLI passes stderr, and only when it is a
terminal).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from ..status import RunStatus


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


class Tally:
    """The counts of one sweep's runs, from those finished before it began to the last one it stores.

    Parameters
    ----------
    points : the study's statepoints; finished : {task_id: status} of the stored results when the sweep
    began; todo : the statepoints it runs (:func:`.plan.remaining`); progress : callable(SweepProgress) or
    None.

    Attributes
    ----------
    total, skipped, done, censored, prepare_cap, failed : as in :class:`SweepProgress` (study totals);
    executed : runs this sweep finished.
    """

    def __init__(self, points, finished: dict, todo, progress=None):
        todo_ids = {p.task_id for p in todo}
        mine = [finished[p.task_id] for p in points if p.task_id in finished and p.task_id not in todo_ids]
        self.progress = progress
        self.total = len(points)
        self.skipped = len(mine)
        self.done = sum(s != RunStatus.FAILED for s in mine)
        self.censored = sum(RunStatus(s).censored for s in mine)
        self.prepare_cap = sum(s == RunStatus.PREPARE_CAP for s in mine)
        self.failed = sum(s == RunStatus.FAILED for s in mine)
        self.executed = 0
        self.t_start = time.perf_counter()
        self.t_report = 0.0

    def count(self, status) -> None:
        """One more run finished by this sweep, with ``status``."""
        self.executed += 1
        status = RunStatus(status)
        if status is RunStatus.FAILED:
            self.failed += 1
        else:
            self.done += 1
            self.censored += status.censored
            self.prepare_cap += status is RunStatus.PREPARE_CAP

    def report(self, running: int, finished: bool = False, throttle: float = 0.2) -> None:
        """Call ``progress`` with the counts now (``running``: runs being computed), at most once every
        ``throttle`` seconds but for the last report (``finished``)."""
        if self.progress is None:
            return
        now = time.perf_counter()
        if not finished and now - self.t_report < throttle:
            return
        self.t_report = now
        elapsed = now - self.t_start
        rate = self.executed / elapsed if self.executed and elapsed > 0 else 0.0
        left = self.total - self.done - self.failed
        eta = left / rate if rate > 0 else (0.0 if left == 0 else None)
        self.progress(
            SweepProgress(
                total=self.total,
                skipped=self.skipped,
                done=self.done,
                censored=self.censored,
                failed=self.failed,
                running=running,
                pending=max(0, left - running),
                elapsed=elapsed,
                rate=rate,
                eta=eta,
                finished=finished,
                prepare_cap=self.prepare_cap,
            )
        )
