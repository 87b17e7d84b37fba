"""Bundles: many short runs handed to a worker as one task, so that scheduling does not cost more than the runs.

A study of 10^5 runs of a second each is 10^5 tasks for the scheduler, whose own cost per task (a few
milliseconds on the scheduler, more on a batch system's network) then rivals the work. A bundle is a list of
preparations, each with the runs that start from it; its task (:func:`grainshear.sweep.tasks.bundle_task`)
prepares and runs them in turn on one worker and returns every row, stored one by one as today. Only whole
preparations go into a bundle (a preparation and all its runs of the sweep), and only those whose predicted
cost (the engine's cost model, :func:`grainshear.engine.cost.task_seconds`) is below the target; the others
are submitted as separate tasks, as without bundles. Bundles are filled in the study's order up to the target.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Group:
    """One preparation and the runs of the sweep that start from it.

    prep_id : str; task_ids : tuple of str; seconds : float, predicted core-seconds (the preparation's own
    counted only when it is not stored yet).
    """

    prep_id: str
    task_ids: tuple
    seconds: float


def make_bundles(groups, target: float) -> tuple[list[list[Group]], list[Group]]:
    """Pack the groups cheaper than ``target`` seconds into bundles of at most ``target`` (a group whole).

    Parameters
    ----------
    groups : iterable of :class:`Group`, in the order to run them.
    target : float > 0, core-seconds a bundle should not exceed.

    Returns
    -------
    (bundles, alone): bundles, each a list of groups; alone, the groups at or above the target (one task per
    preparation and per run, as without bundles).

    Examples
    --------
    >>> g = [Group("a", ("1", "2"), 4.0), Group("b", ("3",), 5.0), Group("c", ("4",), 40.0), Group("d", ("5",), 2.0)]
    >>> bundles, alone = make_bundles(g, 10.0)
    >>> [[x.prep_id for x in b] for b in bundles], [x.prep_id for x in alone]
    ([['a', 'b'], ['d']], ['c'])
    """
    if not target > 0:
        raise ValueError(f"the bundle target must be a number of seconds > 0 (got {target!r})")
    bundles: list[list[Group]] = []
    alone: list[Group] = []
    current: list[Group] = []
    total = 0.0
    for g in groups:
        if g.seconds >= target:
            alone.append(g)
            continue
        if current and total + g.seconds > target:
            bundles.append(current)
            current, total = [], 0.0
        current.append(g)
        total += g.seconds
    if current:
        bundles.append(current)
    return bundles, alone
