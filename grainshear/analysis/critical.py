"""The critical fit of Appendix B: :func:`fit_critical` and its result, :class:`FitResult`.

Steps: start values from collapses, the windowed LM fit (:mod:`.window_fit`) scanned over (X_max, L_min), the
primary window and the paper's uncertainty (the scatter over 0.1 <= X_max <= 0.2), a bootstrap over runs and the
grid search (:mod:`.grid`) in the primary window. Tables in, results out: a sweep's runs come from
``grainshear.sweep.load_results``. Every quantity is dimensionless (L in D).

References
----------
Clark et al., Phys. Rev. E 97, 062901 (2018): Eq. (7), Appendix B (Figs. 7-9).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .grid import GridSearchResult, _check_shape, _default_bounds, _grid, _grid_search
from .points import load_points
from .scaling import scaling_function_g, scaling_variable
from .window_fit import (
    _NAMES,
    DEFAULT_X_MAX,
    MIN_POINTS,
    N_PARAMS,
    _check_window_args,
    _Data,
    _finite_or_none,
    _fit_window,
    _values_errors,
    _WindowFit,
)

__all__ = ["FitResult", "fit_critical"]

log = logging.getLogger(__name__)

#: largest chi2/n of a fit accepted as good when choosing the primary window: the paper calls chi2/n ~ 1.5
#: "nearly independent of L_min" and good, and chi2/n > 2.5 "a poor fit" (App. B)
GOOD_CHI2_PER_DOF = 2.0
#: the X_max range whose scatter gives the paper's uncertainty (App. B)
PAPER_X_RANGE = (0.1, 0.2)


@dataclass(frozen=True, eq=False)
class FitResult:
    """Critical values from the finite-size-scaling fit of Appendix B.

    Attributes
    ----------
    sigma_c, nu, beta_over_nu, beta : float, dimensionless
        Best values: the LM fit in the primary window (``X_max``, ``L_min``).
    sigma_c_err, nu_err, beta_over_nu_err, beta_err : float
        The paper's uncertainty: the scatter of the values over the windows with 0.1 <= X_max <= 0.2 (their
        standard deviation, each window weighted by 1/LM error^2), plus the median LM standard deviation of
        those windows. Windows whose fit ended at a parameter bound or has no point on one side of its Sigma_c
        are left out of both (and named in ``warnings``). On synthetic data of the paper's size this is
        conservative, about twice the actual spread of the best values; ``lm_err`` alone is somewhat
        optimistic (0.5-0.75 of that spread).
    coeffs : tuple of 4 float
        a0..a3 of ln g(u), u = (Sigma - Sigma_c) L^(1/nu), in the primary window.
    chi2_per_dof : float
        chi^2/n of the primary fit, n = points - 7.
    n_points, dof : int
        Points in the primary window, and n = n_points - 7.
    X_max, L_min : float
        The primary window.
    lm_err, scatter : dict
        Per parameter (keys sigma_c, nu, beta_over_nu, beta): the primary fit's own LM standard deviation, and
        the weighted scatter over the paper's windows (the scatter part of the paper's uncertainty).
    bootstrap_err : dict or None
        Standard deviation of the primary-window fit over resamplings of the runs within each point (None
        when the table held no runs or ``n_bootstrap == 0``).
    n_bootstrap : int
        Successful bootstrap refits.
    covariance : (7, 7) ndarray
        LM covariance of (Sigma_c, nu, beta/nu, a0..a3) in the primary window.
    windows : pandas.DataFrame
        One row per scanned window (X_max, L_min): status, n_points, n_below, n_above, dof, chi2_per_dof,
        each parameter with its LM error, settled (the window re-selection reached a fixed point), n_iter,
        at_bound (Figs. 8 and 9).
    points : pandas.DataFrame
        The points fitted (sigma, L, y, y_err), with u, X and in_window for the primary fit.
    grid : GridSearchResult or None
        The brute-force cross-check in the primary window.
    warnings : tuple of str
        Everything a reader of the numbers should know: too few points, one-sided windows, fits at a bound,
        unsettled windows, LM and grid disagreeing, censoring.
    """

    sigma_c: float
    sigma_c_err: float
    nu: float
    nu_err: float
    beta_over_nu: float
    beta_over_nu_err: float
    beta: float
    beta_err: float
    coeffs: tuple
    chi2_per_dof: float
    n_points: int
    dof: int
    X_max: float
    L_min: float
    lm_err: dict
    scatter: dict
    bootstrap_err: dict | None
    n_bootstrap: int
    covariance: np.ndarray = field(repr=False)
    windows: pd.DataFrame = field(repr=False)
    points: pd.DataFrame = field(repr=False)
    grid: GridSearchResult | None = field(repr=False)
    warnings: tuple = ()

    def g(self, u) -> np.ndarray:
        """The fitted scaling function g(u), dimensionless (valid over the fitted u range)."""
        return scaling_function_g(u, self.coeffs)

    def to_dict(self) -> dict:
        """The result as plain JSON-ready Python (NaN and inf become None)."""
        windows = [
            {
                k: (
                    _finite_or_none(v)
                    if isinstance(v, (float, np.floating))
                    else (v.item() if isinstance(v, np.generic) else v)
                )
                for k, v in rec.items()
            }
            for rec in self.windows.to_dict("records")
        ]
        out = {
            "sigma_c": self.sigma_c,
            "sigma_c_err": self.sigma_c_err,
            "nu": self.nu,
            "nu_err": self.nu_err,
            "beta_over_nu": self.beta_over_nu,
            "beta_over_nu_err": self.beta_over_nu_err,
            "beta": self.beta,
            "beta_err": self.beta_err,
            "chi2_per_dof": self.chi2_per_dof,
            "n_points": self.n_points,
            "dof": self.dof,
            "X_max": self.X_max,
            "L_min": self.L_min,
            "coeffs": list(self.coeffs),
            "lm_err": dict(self.lm_err),
            "scatter": dict(self.scatter),
            "bootstrap_err": None if self.bootstrap_err is None else dict(self.bootstrap_err),
            "n_bootstrap": self.n_bootstrap,
            "grid": None if self.grid is None else self.grid.to_dict(),
            "windows": windows,
            "warnings": list(self.warnings),
        }
        for k in (
            "sigma_c",
            "sigma_c_err",
            "nu",
            "nu_err",
            "beta_over_nu",
            "beta_over_nu_err",
            "beta",
            "beta_err",
            "chi2_per_dof",
        ):
            out[k] = _finite_or_none(out[k])
        for k in ("lm_err", "scatter", "bootstrap_err"):
            if out[k] is not None:
                out[k] = {name: _finite_or_none(v) for name, v in out[k].items()}
        return out


def _weighted_sd(values, errors) -> float:
    """Scatter of window results: their standard deviation about the mean, each weighted by 1/error^2.

    A plain range would be set by the window with the fewest points, where nu is barely constrained (LM
    errors of 1-3 against 0.1-0.3 in the large windows); weighting reads the scatter as one reads Fig. 8.
    """
    v, e = np.asarray(values, dtype=float), np.asarray(errors, dtype=float)
    if v.size < 2:
        return 0.0
    w = np.where(e > 0, 1.0 / np.maximum(e, 1e-300) ** 2, 0.0)
    if not w.sum() > 0:
        return float(np.std(v))
    m = np.sum(w * v) / w.sum()
    return float(np.sqrt(np.sum(w * (v - m) ** 2) / w.sum()))


def _one_sided(d: _Data, w: _WindowFit) -> bool:
    sig = d.sigma[w.mask]
    return not (np.any(sig < w.fit.x[0]) and np.any(sig > w.fit.x[0]))


def _start_values(d: _Data, L_min: float, bounds) -> np.ndarray:
    """Step 1 of App. B: (Sigma_c, nu, beta/nu) from collapses of ln(Y L^(beta/nu)) against u.

    The paper starts LM from a collapse found by eye (Fig. 7); this automates it in two grid searches, each
    over one fixed set of points so that chi^2/n compares like with like: (1) every point with L >= L_min and
    a quintic ln g, flexible enough for the whole measured range of u; (2) the points with X < 0.3 about that
    Sigma_c and the paper's cubic. A window that followed Sigma_c here would favour spurious Sigma_c whose
    window holds few points (see :func:`grid_search`).
    """
    axes = [np.linspace(lo, hi, k) for (lo, hi), k in zip(bounds, (21, 15, 15))]
    everything = d.window(1.0, np.inf, L_min)
    start = np.array([np.mean(bounds[0]), np.mean(bounds[1]), np.mean(bounds[2])])
    chi, _ = _grid(d, everything, *axes, deg=5)
    if np.isfinite(chi).any():
        i = np.unravel_index(np.argmin(chi), chi.shape)
        start = np.array([ax[k] for ax, k in zip(axes, i)])
    near = d.window(start[0], 0.3, L_min)
    if near.sum() >= MIN_POINTS:
        chi, _ = _grid(d, near, *axes, deg=3)
        if np.isfinite(chi).any():
            i = np.unravel_index(np.argmin(chi), chi.shape)
            start = np.array([ax[k] for ax, k in zip(axes, i)])
    return start


def _bootstrap(
    runs: pd.DataFrame,
    pts: pd.DataFrame,
    X_max: float,
    L_min: float,
    best: np.ndarray,
    bounds,
    max_iter: int,
    n_boot: int,
    seed: int,
) -> tuple[np.ndarray, int]:
    """Refit the primary window on resamplings of the runs within each (sigma, L) point."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    n_pts = len(pts)
    lny = np.full((n_boot, n_pts), np.nan)
    s = np.full((n_boot, n_pts), np.nan)
    groups = {key: grp for key, grp in runs.groupby(["sigma", "L"], sort=False)}
    for j, (sigma, L) in enumerate(pts[["sigma", "L"]].itertuples(index=False)):
        grp = groups[(float(sigma), int(L))]
        t = grp["value"].to_numpy()
        c = grp["censored"].to_numpy()
        idx = rng.integers(0, t.size, size=(n_boot, t.size))
        tt, cc = t[idx], c[idx]
        d_done = np.count_nonzero(~cc, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            # the same estimator as censored_mean: the sample mean and SEM without censoring, else the MLE
            plain = d_done == t.size
            mean = np.where(plain, tt.mean(axis=1), tt.sum(axis=1) / d_done)
            err = np.where(plain, tt.std(axis=1, ddof=1) / np.sqrt(t.size), mean / np.sqrt(d_done))
            lny[:, j] = -np.log(mean)
            s[:, j] = err / mean
    base = _Data.from_points(pts)
    out = []
    for k in range(n_boot):
        valid = np.isfinite(lny[k]) & np.isfinite(s[k]) & (s[k] > 0)
        d = _Data(
            sigma=base.sigma,
            L=base.L,
            lnL=base.lnL,
            lny=np.where(valid, lny[k], 0.0),
            s=np.where(valid, s[k], 1.0),
            valid=valid,
        )
        w = _fit_window(d, X_max, L_min, best[:3], bounds, max_iter, a_start=best[3:])
        if w.fit is not None and w.fit.ok and not w.fit.at_bound:
            vals, _ = _values_errors(w.fit)
            out.append([vals[name] for name in _NAMES])
    return np.array(out).reshape(-1, len(_NAMES)), len(out)


def fit_critical(
    source,
    *,
    X_max=DEFAULT_X_MAX,
    L_min=None,
    primary: tuple | None = None,
    initial: tuple | None = None,
    bounds: dict | None = None,
    n_bootstrap: int | None = 0,
    grid: bool = True,
    grid_shape=(31, 29, 29),
    seed: int = 0,
    value: str | None = None,
    max_iter: int = 20,
) -> FitResult:
    """Fit Sigma_c, nu and beta/nu to Y = <gamma_ms>^-1 as Appendix B does, with the paper's error and checks.

    Parameters
    ----------
    source : pandas.DataFrame, str or os.PathLike
        Points (columns L, sigma, y, y_err), runs (L, sigma, gamma_ms or delta_ms, censored; a sweep's table
        from ``grainshear.sweep.load_results(path)``), or a CSV of either; see :func:`load_points`.
    X_max : sequence of float, optional
        Window half-widths in X = |Sigma - Sigma_c|/Sigma_c to scan (default the paper's 0.1, 0.15, 0.2, 0.3).
    L_min : sequence of float, optional, in D
        Smallest sizes to scan. Default: every measured L, as long as the window keeps at least
        2 x 7 = 14 points.
    primary : (X_max, L_min), optional
        The window whose fit gives the best values. Default: among the windows with 0.1 <= X_max <= 0.2 whose
        fit has chi2/n <= 2, the largest X_max with the smallest L_min (the most points); if none is that
        good, the one with the lowest chi2/n, with a warning.
    initial : (sigma_c, nu, beta_over_nu), optional
        Starting values for every window. Default: found from the data by collapses on coarse grids (step 1 of
        App. B; see the Notes).
    bounds : dict, optional
        Physical box ``{"sigma_c": (lo, hi), "nu": (lo, hi), "beta_over_nu": (lo, hi)}`` (defaults: Sigma_c
        over the interior of the measured Sigma values, nu in (0.5, 4), beta/nu in (-1, 3)). LM runs
        unbounded; a solution outside the box is refitted inside it and reported as at a bound. It is also the
        grid's box.
    n_bootstrap : int or None, optional
        Resamplings of the runs within each point for ``bootstrap_err`` (needs runs, not points). 0 skips it;
        None means 200 when the source holds runs and 0 otherwise.
    grid : bool, optional
        Run the brute-force grid search in the primary window as the global-minimum check.
    grid_shape : 3 ints, optional
        Coarse grid of the search in (Sigma_c, nu, beta/nu); refined twice around its minimum.
    seed : int, optional
        Seed of the bootstrap.
    value : str, optional
        Observable column of a run table (``gamma_ms``, ``delta_ms``).
    max_iter : int, optional
        Most re-selections of a window as Sigma_c moves.

    Returns
    -------
    FitResult

    Raises
    ------
    ParameterError
        Bad input (see :func:`load_points`), bad options, or no window with enough points to fit.

    Notes
    -----
    Model (Eq. 7 in its single-branch form): ln Y = -(beta/nu) ln L + a0 + a1 u + a2 u^2 + a3 u^3 with
    u = (Sigma - Sigma_c) L^(1/nu). The residuals are (ln Y_i - model_i) / (e_Y,i / Y_i).

    Why ln Y and not Y: (i) the paper's step 1 fits the cubic to ln(Y L^(beta/nu)), so step 2 stays in the
    same space; (ii) for exponential ensembles the relative error e_Y/Y ~ 1/sqrt(n) hardly depends on the
    sample, whereas e_Y itself grows with the sample's own Y, so weighting Y by e_Y would pull the fit towards
    downward fluctuations; (iii) the cubic's coefficients enter linearly, which makes the grid search exact.
    To first order in e_Y/Y (7 % for 200 runs) this chi^2 equals the paper's chi^2 = sum (Delta_i / e_i)^2.

    Steps (App. B and issue 5):

    1. starting values from collapses on coarse grids: a quintic ln g over every point, then the paper's cubic
       over X < 0.3 about that Sigma_c (the paper found its start by eye);
    2. Levenberg-Marquardt over the seven parameters (``scipy.optimize.least_squares(method="lm")``, analytic
       Jacobian), chi^2/n with n = points - 7, covariance (J^T J)^-1 multiplied by chi^2/n when that
       exceeds 1;
    3. the window X < X_max, L >= L_min re-selected at the fitted Sigma_c and refitted until it no longer
       changes (a window that cycles between point sets keeps the cycle's best fit, and is reported);
    4. the uncertainty as the paper states it, a bootstrap over runs, and the grid search on the primary
       window's points.
    """
    X_list = tuple(float(x) for x in np.atleast_1d(np.asarray(X_max, dtype=float)))
    if not X_list:
        raise ParameterError("X_max must list at least one window half-width")
    L_list = None if L_min is None else tuple(float(v) for v in np.atleast_1d(np.asarray(L_min, dtype=float)))
    _check_window_args(X_list, L_list)
    if n_bootstrap is not None and int(n_bootstrap) < 0:
        raise ParameterError(f"n_bootstrap must be >= 0 (got {n_bootstrap})")
    if int(max_iter) < 1:
        raise ParameterError(f"max_iter must be >= 1 (got {max_iter})")
    shape = _check_shape(grid_shape)
    pts, runs, notes = load_points(source, value)
    d = _Data.from_points(pts)
    bnds = _default_bounds(d, bounds)
    if initial is not None:
        initial = np.asarray(initial, dtype=float)
        if initial.shape != (3,) or not np.all(np.isfinite(initial)) or initial[1] <= 0 or initial[0] <= 0:
            raise ParameterError(
                f"initial must be (sigma_c > 0, nu > 0, beta_over_nu), finite (got {initial})"
            )
    warn = list(notes)
    if n_bootstrap is None:
        n_bootstrap = 200 if runs is not None else 0
    Ls = np.unique(d.L)
    L_scan = tuple(Ls) if L_list is None else L_list

    if primary is not None:
        try:
            pX, pL = float(primary[0]), float(primary[1])
        except (TypeError, ValueError, IndexError) as exc:
            raise ParameterError(f"primary must be (X_max, L_min) (got {primary!r})") from exc
        if not (any(abs(pX - x) < 1e-12 for x in X_list) and any(abs(pL - v) < 1e-12 for v in L_scan)):
            raise ParameterError(
                f"primary window X_max={pX:g}, L_min={pL:g} is not in the scan (X_max in {list(X_list)}, "
                f"L_min in {[float(v) for v in L_scan]})"
            )

    fits: list[_WindowFit] = []
    start = initial if initial is not None else _start_values(d, float(Ls[0]), bnds)
    for X in X_list:
        for Lm in L_scan:
            n0 = int(d.window(start[0], X, Lm).sum())
            if L_list is None and n0 < MIN_POINTS and Lm > Ls[0]:
                # larger L_min only removes points: stop this X_max's scan here
                fits.append(_WindowFit(X, Lm, f"too few points ({n0} < {MIN_POINTS})"))
                break
            fits.append(_fit_window(d, X, Lm, start, bnds, int(max_iter)))
    windows = pd.DataFrame([w.row(d) for w in fits])
    ok = [w for w in fits if w.status == "ok"]
    if not ok:
        raise ParameterError(
            f"no window has enough points to fit {N_PARAMS} parameters (each needs >= {MIN_POINTS} points): "
            + "; ".join(f"X_max={w.X_max:g}, L_min={w.L_min:g}: {w.status}" for w in fits)
        )
    few, one_sided, bound, unsettled, failed = [], [], [], [], []
    for w in fits:
        tag = f"(X_max={w.X_max:g}, L_min={w.L_min:g})"
        if w.status != "ok":
            (few if w.status.startswith("too few") else failed).append(f"{tag}: {w.status}")
            continue
        if _one_sided(d, w):
            one_sided.append(tag)
        if w.fit.at_bound:
            bound.append(f"{tag} ({', '.join(w.fit.at_bound)})")
        if not w.settled:
            unsettled.append(tag)
    if few:
        warn.append(f"too few points (< {MIN_POINTS}) in {len(few)} window(s), not fitted: " + "; ".join(few))
    if failed:
        warn.append("fit failed in: " + "; ".join(failed))
    if one_sided:
        warn.append(
            "no points on one side of Sigma_c in window(s) "
            + ", ".join(one_sided)
            + "; excluded from the scatter"
        )
    if bound:
        warn.append(
            "fit at a parameter bound in window(s) " + ", ".join(bound) + "; excluded from the scatter"
        )
    if unsettled:
        warn.append(
            "the window did not settle as Sigma_c moved (it cycles between point sets; the "
            "cycle's best fit is kept) in " + ", ".join(unsettled)
        )

    lo, hi = PAPER_X_RANGE
    usable = [w for w in ok if not w.fit.at_bound and not _one_sided(d, w)]
    in_paper = [w for w in usable if lo - 1e-12 <= w.X_max <= hi + 1e-12]
    if primary is not None:
        cand = [w for w in ok if abs(w.X_max - pX) < 1e-12 and abs(w.L_min - pL) < 1e-12]
        if not cand:
            raise ParameterError(
                f"primary window X_max={pX:g}, L_min={pL:g} could not be fitted (see the windows table)"
            )
        prim = cand[0]
    else:
        pool = in_paper or usable or ok
        if not in_paper:
            warn.append(
                "no window with 0.1 <= X_max <= 0.2 fitted: the best values come from outside the "
                "paper's range and the scatter part of the error is taken over all windows"
            )
        # "we search for fits where chi2/n ~ 1" (App. B): the window with the most points among the good fits
        good = [w for w in pool if w.fit.chi2 / (w.fit.n - N_PARAMS) <= GOOD_CHI2_PER_DOF]
        if good:
            prim = max(good, key=lambda w: (w.X_max, -w.L_min))
        else:
            prim = min(pool, key=lambda w: w.fit.chi2 / (w.fit.n - N_PARAMS))
            best = prim.fit.chi2 / (prim.fit.n - N_PARAMS)
            warn.append(
                f"no candidate window has chi2/n <= {GOOD_CHI2_PER_DOF:g} (best {best:.3g}): "
                "the scaling form with a cubic g does not describe these data within their errors; "
                "the best values come from the window with the lowest chi2/n"
            )
    scatter_pool = in_paper or usable or [prim]
    if len(scatter_pool) < 2:
        warn.append("only one window in the paper's range fitted: the error has no scatter part")

    vals, lm_err = _values_errors(prim.fit)
    per_w = [_values_errors(w.fit) for w in scatter_pool]
    scatter = {n: _weighted_sd([v[n] for v, _ in per_w], [e[n] for _, e in per_w]) for n in _NAMES}
    typical = {n: float(np.median([e[n] for _, e in per_w])) for n in _NAMES}
    err = {n: scatter[n] + typical[n] for n in _NAMES}

    dof = prim.fit.n - N_PARAMS
    chi2n = prim.fit.chi2 / dof

    boot_err, n_ok = None, 0
    if n_bootstrap and runs is None:
        warn.append("n_bootstrap ignored: the source held points, not runs, so there is nothing to resample")
    elif n_bootstrap:
        samples, n_ok = _bootstrap(
            runs, pts, prim.X_max, prim.L_min, prim.fit.x, bnds, int(max_iter), int(n_bootstrap), seed
        )
        if n_ok >= 2:
            boot_err = {n: float(v) for n, v in zip(_NAMES, samples.std(axis=0, ddof=1))}
        if n_ok < 0.9 * n_bootstrap:
            warn.append(f"bootstrap: only {n_ok} of {n_bootstrap} resamplings gave a fit inside the bounds")

    g_res = None
    if grid:
        # the same points as the primary LM fit, so that both minimise the same chi^2 (see grid_search)
        g_res = _grid_search(d, prim.mask, prim.X_max, prim.L_min, bnds, shape, refine=2, fixed=True)
        if g_res.at_edge:
            warn.append(f"grid search: minimum on the edge of the box in {', '.join(g_res.at_edge)}")
        # a grid minimum lower by more than Delta chi^2 = 1 than LM's means LM stopped in a local minimum
        if (g_res.chi2_per_dof - chi2n) * dof < -1.0:
            warn.append(
                f"grid search found chi2/n = {g_res.chi2_per_dof:.4g} at (Sigma_c, nu, beta/nu) = "
                f"({g_res.sigma_c:.4g}, {g_res.nu:.4g}, {g_res.beta_over_nu:.4g}), below LM's {chi2n:.4g}: "
                "LM may have stopped in a local minimum"
            )

    sc, nu, b = prim.fit.x[:3]
    p = pts[["sigma", "L", "y", "y_err"]].copy()
    p["u"] = scaling_variable(p["sigma"], p["L"], sc, nu)
    p["X"] = np.abs(p["sigma"] - sc) / sc
    p["in_window"] = prim.mask
    for extra in ("n", "n_censored", "flag_censored"):
        if extra in pts.columns:
            p[extra] = pts[extra].to_numpy()
    log.info(
        "fit_critical: Sigma_c = %.4g +- %.2g, nu = %.3g +- %.2g, beta/nu = %.3g +- %.2g (chi2/n = %.3g)",
        sc,
        err["sigma_c"],
        nu,
        err["nu"],
        b,
        err["beta_over_nu"],
        chi2n,
    )
    return FitResult(
        sigma_c=float(sc),
        sigma_c_err=err["sigma_c"],
        nu=float(nu),
        nu_err=err["nu"],
        beta_over_nu=float(b),
        beta_over_nu_err=err["beta_over_nu"],
        beta=float(vals["beta"]),
        beta_err=err["beta"],
        coeffs=tuple(float(v) for v in prim.fit.x[3:]),
        chi2_per_dof=float(chi2n),
        n_points=int(prim.fit.n),
        dof=int(dof),
        X_max=float(prim.X_max),
        L_min=float(prim.L_min),
        lm_err=lm_err,
        scatter=scatter,
        bootstrap_err=boot_err,
        n_bootstrap=int(n_ok),
        covariance=prim.fit.cov,
        windows=windows,
        points=p,
        grid=g_res,
        warnings=tuple(warn),
    )
