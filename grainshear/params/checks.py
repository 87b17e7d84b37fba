"""Checks of parameter values: each raises :class:`~grainshear.errors.ParameterError` naming the parameter,
the allowed range and the value. The small ``Real``, ``Int`` and ``Choice`` rules carry a range with its
check, so that the parameter definitions (:mod:`grainshear.params.base`) state each range once, for the check
and for the CLI's help alike."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from ..errors import ParameterError


def _is_number(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def check_real(name: str, value, lo=None, hi=None, lo_open=False, hi_open=False, allow_none=False):
    """Return ``float(value)`` after checking it is a finite real number in the stated range."""
    if value is None and allow_none:
        return None
    if not _is_number(value) or not math.isfinite(float(value)):
        raise ParameterError(f"{name} must be a finite real number (got {value!r})")
    v = float(value)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ParameterError(f"{name} must be {'>' if lo_open else '>='} {lo} (got {value!r})")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ParameterError(f"{name} must be {'<' if hi_open else '<='} {hi} (got {value!r})")
    return v


def check_int(name: str, value, lo=None, hi=None, allow_none=False):
    """Return ``int(value)`` after checking it is an integer (an integral float is refused) in range."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{name} must be an integer (got {value!r})")
    v = int(value)
    if lo is not None and v < lo:
        raise ParameterError(f"{name} must be an integer >= {lo} (got {value!r})")
    if hi is not None and v > hi:
        raise ParameterError(f"{name} must be an integer <= {hi} (got {value!r})")
    return v


def check_choice(name: str, value, choices):
    """Return ``value`` after checking it is one of ``choices``."""
    if value not in choices:
        raise ParameterError(f"{name} must be one of {', '.join(map(repr, choices))} (got {value!r})")
    return value


def _g(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


@dataclass(frozen=True)
class Real:
    """A finite real in [lo, hi] (ends open where asked; None where ``allow_none``)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    allow_none: bool = False

    def __call__(self, name, value):
        return check_real(name, value, self.lo, self.hi, self.lo_open, self.hi_open, self.allow_none)

    def describe(self) -> str:
        if self.lo is not None and self.hi is not None:
            text = (
                f"in {'(' if self.lo_open else '['}{_g(self.lo)}, {_g(self.hi)}{')' if self.hi_open else ']'}"
            )
        elif self.lo is not None:
            text = f"{'>' if self.lo_open else '>='} {_g(self.lo)}"
        elif self.hi is not None:
            text = f"{'<' if self.hi_open else '<='} {_g(self.hi)}"
        else:
            text = "any real"
        return text + (" or None" if self.allow_none else "")


@dataclass(frozen=True)
class Int:
    """An integer in [lo, hi]."""

    lo: int | None = None
    hi: int | None = None

    def __call__(self, name, value):
        return check_int(name, value, self.lo, self.hi)

    def describe(self) -> str:
        if self.lo is not None and self.hi is not None:
            return f"integer in [{self.lo}, {self.hi}]"
        return f"integer >= {self.lo}" if self.lo is not None else "integer"


@dataclass(frozen=True)
class Choice:
    """One of a fixed list of names."""

    choices: tuple

    def __call__(self, name, value):
        return check_choice(name, value, self.choices)

    def describe(self) -> str:
        return "one of " + ", ".join(map(str, self.choices))
