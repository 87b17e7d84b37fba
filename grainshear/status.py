"""How a run ended: the one vocabulary of run statuses, used by the engine's results, the sweep store, the
analysis and the report.

The values are the strings the SQLite store and the run tables have always held, so stored sweeps read
unchanged (``RunStatus("ms") is RunStatus.MS`` and ``RunStatus.MS == "ms"``).

=============  ==========================================================================  =========  ========
status         meaning                                                                     has value  censored
=============  ==========================================================================  =========  ========
``ms``         the driven stage reached a mechanically stable packing: gamma_ms measured   yes        no
``strain_cap`` it was still moving at the strain cap (riverbed: ``delta_cap``)              yes        yes
``step_cap``   it was still moving at ``max_steps_shear``                                  yes        yes
``prepare_cap`` the Sigma = 0 preparation never reached MS: no driven stage, no value       no         no
``failed``     the run raised (a numerical failure, a worker error): no value               no         no
``pending``    named by a study, no result yet (run tables with ``include_pending``)        no         no
=============  ==========================================================================  =========  ========

A censored run is an observation that the value exceeds the cap; a ``prepare_cap`` run is no observation of
the driven stage at all, so it is counted apart, never as censored.
"""

from __future__ import annotations

from enum import StrEnum


class RunStatus(StrEnum):
    """The status of one run (a ``str``: compares equal to its stored value)."""

    MS = "ms"
    STRAIN_CAP = "strain_cap"
    STEP_CAP = "step_cap"
    PREPARE_CAP = "prepare_cap"
    FAILED = "failed"
    PENDING = "pending"

    @property
    def has_value(self) -> bool:
        """True for a run whose driven stage gave a value of the observable (measured or censored)."""
        return self in VALUE_STATUSES

    @property
    def censored(self) -> bool:
        """True for a run cut off at a cap of the driven stage (its value is a lower bound)."""
        return self in CENSORED_STATUSES

    @property
    def finished(self) -> bool:
        """True for every status but ``pending``: the run will not be run again (unless retried)."""
        return self is not RunStatus.PENDING


#: statuses whose run carries a value of the observable (measured or censored at a cap)
VALUE_STATUSES = frozenset({RunStatus.MS, RunStatus.STRAIN_CAP, RunStatus.STEP_CAP})
#: statuses of runs cut off at a cap of the driven stage
CENSORED_STATUSES = frozenset({RunStatus.STRAIN_CAP, RunStatus.STEP_CAP})
#: statuses the store records for a finished run (everything but pending)
STORED_STATUSES = tuple(s for s in RunStatus if s is not RunStatus.PENDING)
