"""The brute-force grid search of chi^2/n over (Sigma_c, nu, beta/nu) (App. B, last line), and the collapse quality.

At each grid point the cubic's coefficients enter ln Y linearly and are solved exactly, so chi^2 is a function
of the three critical values alone: the global-minimum check of the LM fit (:mod:`.window_fit`). Also the
default search box of both. Dimensionless throughout (L in D).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from .points import load_points
from .scaling import check_critical
from .window_fit import (
    MIN_POINTS,
    N_PARAMS,
    PARAM_NAMES,
    FitData,
    check_window_args,
    chi2_profiled,
    finite_or_none,
)

__all__ = [
    "DEFAULT_BETA_OVER_NU_RANGE",
    "DEFAULT_NU_RANGE",
    "GridSearchResult",
    "check_grid_shape",
    "chi2_grid",
    "collapse_quality",
    "default_bounds",
    "grid_search",
    "grid_search_data",
]

#: default search box for (nu, beta/nu); Sigma_c's default is the data's Sigma range
DEFAULT_NU_RANGE = (0.5, 4.0)
DEFAULT_BETA_OVER_NU_RANGE = (-1.0, 3.0)


def chi2_grid(d: FitData, window, sc_vals, nu_vals, b_vals, *, deg: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """chi^2/n on a (Sigma_c, nu, beta/nu) grid, the polynomial's coefficients solved exactly at each point.

    ``window`` is either a fixed boolean mask (the same points at every Sigma_c) or a callable
    ``window(sigma_c) -> mask`` (the window re-selected at each Sigma_c). n = points - (deg + 4).
    """
    NU, B = np.meshgrid(nu_vals, b_vals, indexing="ij")
    nu_f, b_f = NU.ravel(), B.ravel()
    n_par = deg + 4
    out = np.full((len(sc_vals), NU.size), np.inf)
    coefs = np.full((len(sc_vals), NU.size, deg + 1), np.nan)
    for i, sc in enumerate(sc_vals):
        mask = window(sc) if callable(window) else window
        n = int(mask.sum())
        if n < 2 * n_par:
            continue
        chi2, a = chi2_profiled(d, mask, sc, nu_f, b_f, deg)
        out[i] = chi2 / (n - n_par)
        coefs[i] = a
    shape = (len(sc_vals), len(nu_vals), len(b_vals))
    return out.reshape(shape), coefs.reshape(*shape, deg + 1)


@dataclass(frozen=True, eq=False)
class GridSearchResult:
    """Brute-force minimum of chi^2/n over (Sigma_c, nu, beta/nu), the cubic's coefficients solved exactly.

    Attributes
    ----------
    sigma_c, nu, beta_over_nu : float, dimensionless
        The grid point with the lowest chi^2/n (after refinement).
    coeffs : tuple of 4 float
        a0..a3 of ln g there.
    chi2_per_dof : float
        chi^2/n there, n = points - 7.
    n_points : int
        Points in the window at that Sigma_c.
    X_max, L_min : float
        The window (X_max = inf: every point with L >= L_min).
    fixed_window : bool
        True when the same points were used at every grid Sigma_c; False when the window was re-selected.
    step : tuple of 3 float
        Grid spacing of the last (finest) grid in (Sigma_c, nu, beta/nu): the resolution of the minimum.
    at_edge : tuple of str
        Parameters whose minimum lies on the edge of the search box (the box may be too small).
    sigma_c_grid, nu_grid, beta_over_nu_grid : ndarray
        Axes of the coarse grid.
    chi2_per_dof_grid : (n_sigma_c, n_nu, n_beta_over_nu) ndarray
        chi^2/n on the coarse grid (inf where the window had too few points): the landscape.
    """

    sigma_c: float
    nu: float
    beta_over_nu: float
    coeffs: tuple
    chi2_per_dof: float
    n_points: int
    X_max: float
    L_min: float
    fixed_window: bool
    step: tuple
    at_edge: tuple
    sigma_c_grid: np.ndarray = field(repr=False)
    nu_grid: np.ndarray = field(repr=False)
    beta_over_nu_grid: np.ndarray = field(repr=False)
    chi2_per_dof_grid: np.ndarray = field(repr=False)

    def to_dict(self) -> dict:
        """The scalars, JSON-ready."""
        return {
            "sigma_c": self.sigma_c,
            "nu": self.nu,
            "beta_over_nu": self.beta_over_nu,
            "coeffs": list(self.coeffs),
            "chi2_per_dof": finite_or_none(self.chi2_per_dof),
            "n_points": self.n_points,
            "X_max": finite_or_none(self.X_max),
            "L_min": self.L_min,
            "fixed_window": self.fixed_window,
            "step": list(self.step),
            "at_edge": list(self.at_edge),
        }


def default_bounds(d: FitData, bounds) -> tuple:
    """The search box ((lo, hi) of Sigma_c, nu, beta/nu): ``bounds`` where given, else Sigma_c over the measured
    Sigma range, nu in :data:`DEFAULT_NU_RANGE` and beta/nu in :data:`DEFAULT_BETA_OVER_NU_RANGE`."""
    sig = np.unique(d.sigma)
    if bounds is None:
        bounds = {}
    if not isinstance(bounds, dict):
        raise ParameterError(
            "bounds must be a dict like {'sigma_c': (lo, hi), 'nu': (lo, hi), 'beta_over_nu': (lo, hi)}"
        )
    unknown = set(bounds) - {"sigma_c", "nu", "beta_over_nu"}
    if unknown:
        raise ParameterError(f"unknown bounds key(s) {sorted(unknown)}; use sigma_c, nu, beta_over_nu")
    # default Sigma_c box: the measured Sigma range. (It was one grid step inside it, so that a window could
    # reach both sides; but then a Sigma_c interval of data whose grid brackets Sigma_c by a few steps reached
    # the box although the data bound it. A fit whose window is one-sided is flagged as such.)
    sc = bounds.get("sigma_c", (sig[0], sig[-1]))
    nu = bounds.get("nu", DEFAULT_NU_RANGE)
    b = bounds.get("beta_over_nu", DEFAULT_BETA_OVER_NU_RANGE)
    out = []
    for name, (lo, hi) in (("sigma_c", sc), ("nu", nu), ("beta_over_nu", b)):
        lo, hi = float(lo), float(hi)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ParameterError(f"bounds for {name} must be finite with lo < hi (got ({lo}, {hi}))")
        out.append((lo, hi))
    if out[0][0] <= 0:
        raise ParameterError(
            f"the sigma_c range must be > 0, since X = |Sigma - Sigma_c|/Sigma_c (got {out[0]})"
        )
    if out[1][0] <= 0:
        raise ParameterError(f"the nu range must be > 0 (got {out[1]})")
    return tuple(out)


def grid_search_data(
    d: FitData, window, X_max: float, L_min: float, bounds, shape, refine: int, fixed: bool
) -> GridSearchResult:
    axes = [np.linspace(lo, hi, k) for (lo, hi), k in zip(bounds, shape)]
    coarse, coefs = chi2_grid(d, window, axes[0], axes[1], axes[2])
    if not np.isfinite(coarse).any():
        raise ParameterError(
            f"grid search: no Sigma_c in {bounds[0]} leaves {MIN_POINTS} points in the window X < {X_max}, "
            f"L >= {L_min:g}"
        )
    best_i = np.unravel_index(np.argmin(coarse), coarse.shape)
    best = [ax[i] for ax, i in zip(axes, best_i)]
    best_chi, best_coef = float(coarse[best_i]), coefs[best_i]
    steps = [ax[1] - ax[0] for ax in axes]
    edge = tuple(name for name, ax, i in zip(PARAM_NAMES, axes, best_i) if i in (0, len(ax) - 1))
    for _ in range(refine):
        # zoom: 11 points per axis over +-1 step of the previous grid around its minimum
        sub = [np.linspace(max(lo, v - h), min(hi, v + h), 11) for (lo, hi), v, h in zip(bounds, best, steps)]
        fine, fcoefs = chi2_grid(d, window, sub[0], sub[1], sub[2])
        j = np.unravel_index(np.argmin(fine), fine.shape)
        if fine[j] <= best_chi:
            best, best_chi, best_coef = [ax[i] for ax, i in zip(sub, j)], float(fine[j]), fcoefs[j]
        steps = [ax[1] - ax[0] for ax in sub]
    mask = window(best[0]) if callable(window) else window
    return GridSearchResult(
        sigma_c=float(best[0]),
        nu=float(best[1]),
        beta_over_nu=float(best[2]),
        coeffs=tuple(float(v) for v in best_coef),
        chi2_per_dof=best_chi,
        n_points=int(mask.sum()),
        X_max=float(X_max),
        L_min=float(L_min),
        fixed_window=fixed,
        step=tuple(float(s) for s in steps),
        at_edge=edge,
        sigma_c_grid=axes[0],
        nu_grid=axes[1],
        beta_over_nu_grid=axes[2],
        chi2_per_dof_grid=coarse,
    )


def check_grid_shape(shape) -> tuple:
    try:
        shape = tuple(int(k) for k in shape)
    except TypeError as exc:
        raise ParameterError(f"grid shape must be three integers (got {shape!r})") from exc
    if len(shape) != 3 or min(shape) < 3:
        raise ParameterError(f"grid shape must be three integers >= 3 (got {shape})")
    return shape


def grid_search(
    table,
    *,
    X_max: float | None = None,
    L_min: float | None = None,
    window_sigma_c: float | None = None,
    bounds: dict | None = None,
    shape=(31, 29, 29),
    refine: int = 2,
    value: str | None = None,
) -> GridSearchResult:
    """Brute-force search for the global minimum of chi^2/n over (Sigma_c, nu, beta/nu) (App. B, last line).

    Parameters
    ----------
    table : pandas.DataFrame or path
        Points (L, sigma, y, y_err) or runs; see :func:`load_points`.
    X_max : float, optional
        Window half-width in X = |Sigma - Sigma_c|/Sigma_c. None: every point (with L >= L_min).
    L_min : float, optional, in D
        Smallest L used (default: the smallest in the table).
    window_sigma_c : float, optional
        With ``X_max``: hold the window fixed at the points with
        |Sigma - window_sigma_c| < X_max window_sigma_c (what :func:`fit_critical` does, with LM's Sigma_c,
        so that grid and LM minimise the same chi^2).
        None: re-select the window at every grid Sigma_c.
    bounds : dict, optional
        Search box ``{"sigma_c": (lo, hi), "nu": (lo, hi), "beta_over_nu": (lo, hi)}``; defaults: Sigma_c over
        the measured Sigma values without the two extremes, nu in (0.5, 4), beta/nu in (-1, 3).
    shape : 3 ints, optional
        Coarse grid points along (Sigma_c, nu, beta/nu).
    refine : int, optional
        Zoom steps after the coarse grid (each: 11 points per axis over +-1 previous step).
    value : str, optional
        Observable column, for a run table.

    Returns
    -------
    GridSearchResult

    Notes
    -----
    At each grid point the cubic's coefficients a0..a3 enter ln Y linearly, so they are solved exactly
    (weighted linear least squares); chi^2 is then a function of the three critical values alone.

    A window re-selected at every Sigma_c is the literal reading of the paper's search, but it compares
    chi^2/n over different point sets: a Sigma_c near the low end of the data has a window |Sigma - Sigma_c| <
    X_max Sigma_c with few points, which a seven-parameter cubic fits at chi^2/n ~ 1 whatever the physics,
    so that search can prefer a spurious Sigma_c. Fixing the window avoids this.
    """
    pts, _, _ = load_points(table, value)
    d = FitData.from_points(pts)
    b = default_bounds(d, bounds)
    L_min = float(d.L.min()) if L_min is None else float(L_min)
    check_window_args([] if X_max is None else [X_max], [L_min])
    shape = check_grid_shape(shape)
    if X_max is None:
        window = d.window(1.0, np.inf, L_min)
        return grid_search_data(d, window, np.inf, L_min, b, shape, int(refine), fixed=True)
    if window_sigma_c is not None:
        if not (np.isfinite(window_sigma_c) and window_sigma_c > 0):
            raise ParameterError(f"window_sigma_c must be > 0 (got {window_sigma_c})")
        window = d.window(float(window_sigma_c), float(X_max), L_min)
        return grid_search_data(d, window, float(X_max), L_min, b, shape, int(refine), fixed=True)
    return grid_search_data(
        d,
        lambda sc: d.window(sc, float(X_max), L_min),
        float(X_max),
        L_min,
        b,
        shape,
        int(refine),
        fixed=False,
    )


def collapse_quality(
    table,
    sigma_c: float,
    nu: float,
    beta_over_nu: float,
    *,
    X_max: float | None = None,
    L_min: float | None = None,
) -> tuple[float, tuple]:
    """How well the data collapse at given critical values: chi^2/n of the best cubic ln g(u).

    Parameters
    ----------
    table : pandas.DataFrame or path
        Points (L, sigma, y, y_err) or runs.
    sigma_c, nu, beta_over_nu : float, dimensionless
    X_max : float, optional
        Keep only X = |Sigma - Sigma_c|/Sigma_c < X_max (default: all points).
    L_min : float, optional, in D
        Keep only L >= L_min.

    Returns
    -------
    chi2_per_dof : float
        chi^2 / (points - 7), with ln Y errors e_Y/Y. inf if fewer than 8 points.
    coeffs : tuple of 4 float
        a0..a3 of ln g(u) = ln(Y L^(beta/nu)).
    """
    check_critical(sigma_c, nu, beta_over_nu)
    pts, _, _ = load_points(table)
    d = FitData.from_points(pts)
    mask = d.window(sigma_c, np.inf if X_max is None else X_max, -np.inf if L_min is None else L_min)
    n = int(mask.sum())
    if n <= N_PARAMS:
        return float("inf"), (np.nan,) * 4
    chi2, a = chi2_profiled(d, mask, sigma_c, np.array([nu]), beta_over_nu)
    return float(chi2[0] / (n - N_PARAMS)), tuple(float(v) for v in a[0])
