"""The options of the critical fit in one typed, checked, frozen container: :class:`FitOptions`.

``grainshear fit``, :func:`~grainshear.analysis.fit_critical`, the report and the planner take the same
defaults from here, so that they give the same numbers on the same runs. Dimensionless (L in D).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .correction import check_omega
from .grid import check_grid_shape
from .selection import DEFAULT_CENSORED_SHARE, DEFAULT_KS_ALPHA, DEFAULT_MIN_RUNS, check_min_runs
from .window_fit import DEFAULT_X_MAX, check_window_args

__all__ = ["CORRECTION_MODES", "EXTENDED_X_MAX", "FitOptions"]

#: the wider windows tried when none of the scan's windows can be fitted (outside the paper's method: said so)
EXTENDED_X_MAX = (0.5, 1.0)
#: how the correction to scaling enters (the first is the default): decided by a likelihood-ratio test with
#: intervals that count a correction of the expected size, the test alone, always kept, never fitted, a prior
CORRECTION_MODES = ("marginal", "test", "always", "never", "prior")


def _floats(v) -> tuple:
    return tuple(float(x) for x in np.atleast_1d(np.asarray(v, dtype=float)))


@dataclass(frozen=True)
class FitOptions:
    """Every option of the critical fit (App. B), checked when made.

    Attributes
    ----------
    X_max : tuple of float
        Window half-widths in X = |Sigma - Sigma_c|/Sigma_c to scan (the paper's 0.1, 0.15, 0.2, 0.3).
    L_min : tuple of float or None, in D
        Smallest sizes to scan (None: every measured L while a window keeps >= 14 points).
    u_max : float or None
        Also bound every window in u = (Sigma - Sigma_c) L^(1/nu): keep the points with |u| < u_max (None,
        the default: windows bounded in X alone, as the paper's). An X window spans a range of u that grows
        like L^(1/nu), over which a cubic ln g stops fitting the largest sizes to their precision; a u bound
        fits g over one range of u at every size.
    extend_X_max : tuple of float
        Wider half-widths scanned when no window of ``X_max`` can be fitted (default 0.5, 1; () never): the
        fit then says it left the paper's method (``fallback``) and is not ``reliable``.
    primary : (X_max, L_min) or None
        The window whose fit gives the best values (None: chosen by the rule of :func:`choose_window`).
    initial : (sigma_c, nu, beta_over_nu) or None
        Starting values for every window (None: several, found from the data).
    bounds : dict or None
        The search box ``{"sigma_c": (lo, hi), "nu": ..., "beta_over_nu": ...}`` (None: Sigma_c over the
        measured Sigma range, nu in (0.5, 4), beta/nu in (-1, 3)).
    n_bootstrap : int or None
        Resamplings of the runs within each point (None: 200 for a run table, 0 for points).
    grid, grid_shape : bool, 3 ints
        The brute-force grid search cross-check, and its coarse grid.
    seed : int
        Seed of the bootstrap and of the selection's Monte Carlo.
    value : str or None
        Observable column of a run table (gamma_ms, delta_ms).
    max_iter : int
        Most re-selections of a window as Sigma_c moves.
    select, ks_alpha, censored_share, min_runs : bool, float, float, int or None
        The point selection (:mod:`~grainshear.analysis.selection`) and its thresholds: a point of fewer
        than ``min_runs`` runs (default 8) does not enter the fit, nor count as a size.
    omega : float, "fit" or None
        Exponent of the correction to scaling Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) (default 1, the leading
        analytic correction; "fit" fits it too; None: no correction fitted).
    correction : "marginal", "test", "always", "never" or "prior"
        "marginal" (default): fit with and without the correction and keep it when a likelihood-ratio test
        at 5 % asks for it; when it is not kept, the profile intervals count a correction of the expected
        size all the same (b ~ N(0, B_PRIOR_SD^2), minimised over b:
        :func:`~grainshear.analysis.intervals.correction_profile_intervals`), since on a few sizes the test
        cannot tell one from a shift of beta/nu. "test": the same test, intervals without a correction;
        "always": keep it; "never": do not fit it; "prior": the corrected fit with the prior
        b ~ N(0, B_PRIOR_SD^2), always.
    collapse_check : bool
        The Houdayer-Hartmann collapse cross-check.
    intervals : bool
        The profile-chi^2 intervals (False: the bootstrap's alone, or none).
    strict : bool
        Raise instead of falling back to a window the paper would not use.
    """

    X_max: tuple = DEFAULT_X_MAX
    L_min: tuple | None = None
    u_max: float | None = None
    extend_X_max: tuple = EXTENDED_X_MAX
    primary: tuple | None = None
    initial: tuple | None = None
    bounds: dict | None = None
    n_bootstrap: int | None = None
    grid: bool = True
    grid_shape: tuple = (31, 29, 29)
    seed: int = 0
    value: str | None = None
    max_iter: int = 20
    select: bool = True
    ks_alpha: float = DEFAULT_KS_ALPHA
    censored_share: float = DEFAULT_CENSORED_SHARE
    min_runs: int | None = DEFAULT_MIN_RUNS
    omega: float | str | None = 1.0
    correction: str = "marginal"
    collapse_check: bool = True
    intervals: bool = True
    strict: bool = False

    def __post_init__(self) -> None:
        put = object.__setattr__
        X = _floats(self.X_max)
        if not X:
            raise ParameterError("X_max must list at least one window half-width")
        L = None if self.L_min is None else _floats(self.L_min)
        ext = _floats(self.extend_X_max) if len(np.atleast_1d(self.extend_X_max)) else ()
        check_window_args(X, L)
        check_window_args(ext, None)
        put(self, "X_max", X)
        put(self, "L_min", L)
        put(self, "extend_X_max", ext)
        if self.u_max is not None:
            try:
                u = float(self.u_max)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"u_max must be a number > 0 or None (got {self.u_max!r})") from exc
            if not (math.isfinite(u) and u > 0):
                raise ParameterError(f"u_max must be a number > 0 or None (got {self.u_max!r})")
            put(self, "u_max", u)
        if self.primary is not None:
            try:
                pX, pL = float(self.primary[0]), float(self.primary[1])
            except (TypeError, ValueError, IndexError) as exc:
                raise ParameterError(f"primary must be (X_max, L_min) (got {self.primary!r})") from exc
            put(self, "primary", (pX, pL))
        if self.initial is not None:
            init = np.asarray(self.initial, dtype=float)
            if init.shape != (3,) or not np.all(np.isfinite(init)) or init[1] <= 0 or init[0] <= 0:
                raise ParameterError(
                    f"initial must be (sigma_c > 0, nu > 0, beta_over_nu), finite (got {self.initial})"
                )
            put(self, "initial", tuple(float(v) for v in init))
        if self.n_bootstrap is not None and int(self.n_bootstrap) < 0:
            raise ParameterError(f"n_bootstrap must be >= 0 (got {self.n_bootstrap})")
        if int(self.max_iter) < 1:
            raise ParameterError(f"max_iter must be >= 1 (got {self.max_iter})")
        put(self, "grid_shape", check_grid_shape(self.grid_shape))
        put(self, "omega", check_omega(self.omega))
        if self.correction not in CORRECTION_MODES:
            raise ParameterError(
                f"correction must be one of {', '.join(CORRECTION_MODES)} (got {self.correction!r})"
            )
        put(self, "min_runs", check_min_runs(self.min_runs))
        for name in ("ks_alpha", "censored_share"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and 0 < v <= 1):
                raise ParameterError(f"{name} must be in (0, 1] (got {getattr(self, name)!r})")

    def replace(self, **changes) -> FitOptions:
        """A copy with ``changes`` (checked again); an unknown name is a ParameterError."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ParameterError(
                f"unknown fit option(s) {', '.join(unknown)}; the options are {', '.join(sorted(names))}"
            )
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}

    @property
    def fits_correction(self) -> bool:
        """Whether the correction to scaling is fitted at all."""
        return self.omega is not None and self.correction != "never"
