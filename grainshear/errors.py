"""Exception and warning classes of grainshear.

Every input check raises :class:`ParameterError` (a ``ValueError``) naming the parameter, the allowed range
and the value received; the command line maps it to exit status 2 before anything is written.
"""


class ParameterError(ValueError):
    """A model, protocol or analysis parameter is outside its allowed range."""


class SweepSpecError(ValueError):
    """A sweep (study) file is malformed or inconsistent."""


class SimulationError(RuntimeError):
    """A numerical failure during a run (NaN, deep overlap, a grain escaping): the run cannot be trusted."""

    def __init__(self, message: str, step: int | None = None):
        super().__init__(message if step is None else f"{message} (at step {step})")
        self.step = step


class PhysicsWarning(UserWarning):
    """A legal parameter value outside the regime the paper checked (e.g. kappa < 200, Gamma < 3)."""
