"""Finite-size scaling of Y = <gamma_ms>^-1 near the yield stress, and the critical fit of Appendix B.

Y(Sigma, L) = L^(-beta/nu) g(u), u = (Sigma - Sigma_c) L^(+1/nu), equivalently Y = |Sigma - Sigma_c|^beta
f_pm(L^-1 / |Sigma - Sigma_c|^nu) (Eq. 7); every quantity here is dimensionless.

Sign convention. Eq. (B1) of the paper prints (Sigma - Sigma_c) L^(-1/nu); Eq. (7) requires L^(+1/nu),
because L^-1 / |Sigma - Sigma_c|^nu is a function of |Sigma - Sigma_c| L^(1/nu) alone. This module uses +1/nu
throughout.

References
----------
Clark et al., Phys. Rev. E 97, 062901 (2018): Eq. (7), Appendix B (Figs. 7-9), Appendix C (Fig. 10).
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import optimize

from ..errors import ParameterError
from .ensemble import VALUE_COLUMNS, clean_runs, ensemble_stats

__all__ = [
    "N_PARAMS",
    "DEFAULT_X_MAX",
    "ScaledData",
    "GridSearchResult",
    "FitResult",
    "scaling_variable",
    "scaling_function_g",
    "scaling_function_f",
    "scale_single_branch",
    "scale_two_branch",
    "collapse_quality",
    "constant_ltilde_curves",
    "constant_ltilde_data",
    "large_system_limit",
    "plateau_amplitude",
    "load_points",
    "grid_search",
    "fit_critical",
]

log = logging.getLogger(__name__)

#: fit parameters: Sigma_c, nu, beta/nu and the cubic's a0..a3
N_PARAMS = 7
#: a window needs at least twice as many points as parameters (issue 5, step 3)
MIN_POINTS = 2 * N_PARAMS
#: the X_max values of the paper's scan (App. B, Figs. 8-9)
DEFAULT_X_MAX = (0.1, 0.15, 0.2, 0.3)
#: largest chi2/n of a fit accepted as good when choosing the primary window: the paper calls chi2/n ~ 1.5
#: "nearly independent of L_min" and good, and chi2/n > 2.5 "a poor fit" (App. B)
GOOD_CHI2_PER_DOF = 2.0
#: the X_max range whose scatter gives the paper's uncertainty (App. B)
PAPER_X_RANGE = (0.1, 0.2)
#: default search box for (nu, beta/nu); Sigma_c's default is the interior of the data's Sigma range
DEFAULT_NU_RANGE = (0.5, 4.0)
DEFAULT_BETA_OVER_NU_RANGE = (-1.0, 3.0)
_NAMES = ("sigma_c", "nu", "beta_over_nu", "beta")


# ----------------------------------------------------------------------------------------------------------
# scaling variables and scaled data


def scaling_variable(sigma, L, sigma_c: float, nu: float) -> np.ndarray:
    """u = (Sigma - Sigma_c) L^(+1/nu), the argument of the single-branch scaling function g.

    Parameters
    ----------
    sigma : array_like of float, dimensionless
        Sigma = tau/p of each point.
    L : array_like of float, in D
        Box edge of each point (broadcast against ``sigma``).
    sigma_c : float, dimensionless
        Critical stress ratio.
    nu : float, dimensionless, > 0
        Correlation-length exponent.

    Returns
    -------
    u : ndarray, dimensionless

    Examples
    --------
    >>> round(float(scaling_variable(0.12, 16.0, 0.11, 2.0)), 12)
    0.04
    """
    if not nu > 0:
        raise ParameterError(f"nu must be > 0 (got {nu})")
    return (np.asarray(sigma, dtype=float) - sigma_c) * np.asarray(L, dtype=float) ** (1.0 / nu)


def scaling_function_g(u, coeffs) -> np.ndarray:
    """The fitted single-branch scaling function g(u) = exp(a0 + a1 u + a2 u^2 + a3 u^3).

    Parameters
    ----------
    u : array_like of float, dimensionless
    coeffs : sequence of 4 float
        a0..a3 of ln g (``FitResult.coeffs``).

    Returns
    -------
    g : ndarray, dimensionless
        Valid only over the range of u the fit saw (a cubic does not extrapolate).
    """
    a = np.asarray(coeffs, dtype=float)
    if a.shape != (4,):
        raise ParameterError(f"coeffs must be 4 numbers a0..a3 (got shape {a.shape})")
    return np.exp(np.polynomial.polynomial.polyval(np.asarray(u, dtype=float), a))


def scaling_function_f(x, branch, nu: float, beta_over_nu: float, coeffs) -> np.ndarray:
    """The two-branch scaling function f_pm(x) of Eq. (7) implied by a fitted g.

    Parameters
    ----------
    x : array_like of float, > 0, dimensionless
        Scaled inverse size L^-1 / |Sigma - Sigma_c|^nu.
    branch : array_like of int
        +1 for Sigma > Sigma_c (f+), -1 for Sigma < Sigma_c (f-).
    nu, beta_over_nu : float, dimensionless
    coeffs : sequence of 4 float
        a0..a3 of ln g.

    Returns
    -------
    f : ndarray, dimensionless

    Notes
    -----
    With L^-1 = x |Sigma - Sigma_c|^nu, Y / |Sigma - Sigma_c|^beta = x^(beta/nu) g(pm x^(-1/nu)).
    """
    x = np.asarray(x, dtype=float)
    if np.any(x <= 0):
        raise ParameterError("x = L^-1/|Sigma - Sigma_c|^nu must be > 0")
    sign = np.sign(np.asarray(branch, dtype=float))
    return x**beta_over_nu * scaling_function_g(sign * x ** (-1.0 / nu), coeffs)


@dataclass(frozen=True, eq=False)
class ScaledData:
    """Data in scaled variables, ready to plot a collapse.

    Attributes
    ----------
    kind : str
        ``"single"`` (x = u, y = Y L^(beta/nu): Fig. 7) or ``"two_branch"``
        (x = L^-1/|Sigma - Sigma_c|^nu, y = Y/|Sigma - Sigma_c|^beta: Figs. 2d, 3b, 4b).
    sigma, L : (n,) ndarray
        The points' Sigma (dimensionless) and box edge (in D).
    x, y, y_err : (n,) ndarray, dimensionless
        Scaled abscissa, ordinate and the ordinate's error (y_err scales as y).
    branch : (n,) ndarray of int
        +1 above Sigma_c, -1 below, 0 exactly at Sigma_c (dropped from ``two_branch`` data).
    sigma_c, nu, beta_over_nu : float
        The critical values used.
    """

    kind: str
    sigma: np.ndarray = field(repr=False)
    L: np.ndarray = field(repr=False)
    x: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    y_err: np.ndarray = field(repr=False)
    branch: np.ndarray = field(repr=False)
    sigma_c: float
    nu: float
    beta_over_nu: float

    def to_frame(self) -> pd.DataFrame:
        """The scaled points as a DataFrame with columns sigma, L, x, y, y_err, branch."""
        return pd.DataFrame(
            {
                "sigma": self.sigma,
                "L": self.L,
                "x": self.x,
                "y": self.y,
                "y_err": self.y_err,
                "branch": self.branch,
            }
        )


def _check_critical(sigma_c: float, nu: float, beta_over_nu: float) -> None:
    for name, val in (("sigma_c", sigma_c), ("nu", nu), ("beta_over_nu", beta_over_nu)):
        if not np.isfinite(val):
            raise ParameterError(f"{name} must be finite (got {val})")
    if not nu > 0:
        raise ParameterError(f"nu must be > 0 (got {nu})")


def scale_single_branch(table, sigma_c: float, nu: float, beta_over_nu: float) -> ScaledData:
    """Scaled data for the single-branch form Y = L^(-beta/nu) g(u) (Eq. B1 with +1/nu; Fig. 7).

    Parameters
    ----------
    table : pandas.DataFrame or path
        Points with columns L, sigma, y, y_err (or anything :func:`load_points` accepts).
    sigma_c, nu, beta_over_nu : float, dimensionless
        Critical values.

    Returns
    -------
    ScaledData
        x = u = (Sigma - Sigma_c) L^(1/nu), y = Y L^(beta/nu), y_err = e_Y L^(beta/nu).
    """
    _check_critical(sigma_c, nu, beta_over_nu)
    pts, _, _ = _prepare(table)
    sig, L = pts["sigma"].to_numpy(), pts["L"].to_numpy(dtype=float)
    factor = L**beta_over_nu
    return ScaledData(
        kind="single",
        sigma=sig,
        L=L,
        x=scaling_variable(sig, L, sigma_c, nu),
        y=pts["y"].to_numpy() * factor,
        y_err=pts["y_err"].to_numpy() * factor,
        branch=np.sign(sig - sigma_c).astype(int),
        sigma_c=float(sigma_c),
        nu=float(nu),
        beta_over_nu=float(beta_over_nu),
    )


def scale_two_branch(table, sigma_c: float, nu: float, beta_over_nu: float) -> ScaledData:
    """Scaled data for the two branches f_pm of Eq. (7) (Figs. 2d, 3b, 4b).

    Parameters
    ----------
    table : pandas.DataFrame or path
        Points with columns L, sigma, y, y_err.
    sigma_c, nu, beta_over_nu : float, dimensionless
        Critical values; beta = beta_over_nu * nu.

    Returns
    -------
    ScaledData
        x = L^-1 / |Sigma - Sigma_c|^nu, y = Y / |Sigma - Sigma_c|^beta, branch +1 (f+, Sigma > Sigma_c) or
        -1 (f-). Points exactly at Sigma_c have no two-branch coordinates and are left out.
    """
    _check_critical(sigma_c, nu, beta_over_nu)
    pts, _, _ = _prepare(table)
    sig, L = pts["sigma"].to_numpy(), pts["L"].to_numpy(dtype=float)
    keep = sig != sigma_c
    sig, L = sig[keep], L[keep]
    dev = np.abs(sig - sigma_c)
    beta = beta_over_nu * nu
    return ScaledData(
        kind="two_branch",
        sigma=sig,
        L=L,
        x=1.0 / (L * dev**nu),
        y=pts["y"].to_numpy()[keep] / dev**beta,
        y_err=pts["y_err"].to_numpy()[keep] / dev**beta,
        branch=np.sign(sig - sigma_c).astype(int),
        sigma_c=float(sigma_c),
        nu=float(nu),
        beta_over_nu=float(beta_over_nu),
    )


def large_system_limit(sigma, sigma_c: float, beta: float, amplitude: float) -> np.ndarray:
    """The L -> infinity limit implied by Eq. (7): Y = A |Sigma - Sigma_c|^beta below Sigma_c, 0 above.

    Parameters
    ----------
    sigma : array_like of float, dimensionless
    sigma_c, beta : float, dimensionless
    amplitude : float, dimensionless
        A = lim_{x -> 0} f_-(x), e.g. from :func:`plateau_amplitude`.

    Returns
    -------
    Y : ndarray, dimensionless
        The dashed curve of Fig. 2(d) inset. Above Sigma_c, f+ -> 0 as L/xi grows, so Y -> 0.
    """
    sig = np.asarray(sigma, dtype=float)
    return np.where(sig < sigma_c, amplitude * np.abs(sig - sigma_c) ** beta, 0.0)


def plateau_amplitude(
    table, sigma_c: float, nu: float, beta_over_nu: float, x_cut: float
) -> tuple[float, float, int]:
    """A = lim f_-(x -> 0), the weighted mean of the f- branch over x = L^-1/|Sigma - Sigma_c|^nu < x_cut.

    Parameters
    ----------
    table : pandas.DataFrame or path
        Points with columns L, sigma, y, y_err.
    sigma_c, nu, beta_over_nu : float, dimensionless
    x_cut : float, > 0, dimensionless
        Largest scaled inverse size counted as on the plateau (L > xi / x_cut).

    Returns
    -------
    A, A_err : float, dimensionless
        Inverse-variance weighted mean of Y/|Sigma - Sigma_c|^beta and its standard error.
    n : int
        Points used.

    Raises
    ------
    ParameterError
        No f- point below ``x_cut``.
    """
    if not x_cut > 0:
        raise ParameterError(f"x_cut must be > 0 (got {x_cut})")
    sd = scale_two_branch(table, sigma_c, nu, beta_over_nu)
    sel = (sd.branch < 0) & (sd.x < x_cut)
    if not sel.any():
        raise ParameterError(f"no f- point (Sigma < Sigma_c) has L^-1/|Sigma - Sigma_c|^nu < x_cut = {x_cut}")
    w = 1.0 / sd.y_err[sel] ** 2
    A = float(np.sum(w * sd.y[sel]) / w.sum())
    return A, float(1.0 / np.sqrt(w.sum())), int(sel.sum())


def constant_ltilde_curves(
    sigma, ltilde_inv, sigma_c: float, nu: float, beta_over_nu: float, coeffs
) -> pd.DataFrame:
    """Appendix C's curves at constant L~^-1 = L^-1/|Sigma - Sigma_c|^nu: Y = A_pm |Sigma - Sigma_c|^beta.

    Parameters
    ----------
    sigma : (m,) array_like of float, dimensionless
        Sigma values at which to draw the curves.
    ltilde_inv : (k,) array_like of float, > 0, dimensionless
        The constant scaled inverse sizes.
    sigma_c, nu, beta_over_nu : float, dimensionless
    coeffs : sequence of 4 float
        a0..a3 of the fitted ln g; A_pm = f_pm(L~^-1) from :func:`scaling_function_f`.

    Returns
    -------
    pandas.DataFrame
        One row per (ltilde_inv, sigma), sigma != sigma_c: columns ``ltilde_inv``, ``sigma``, ``branch``,
        ``amplitude`` (A_pm), ``y`` (the curve), ``L`` (the box edge that has this L~ at this Sigma,
        1/(L~^-1 |Sigma - Sigma_c|^nu), in D) and ``u`` (the g argument, for checking it lies in the fitted
        range).

    Notes
    -----
    At fixed L~^-1, Eq. (7) reduces to Y = A |Sigma - Sigma_c|^beta with A = f_pm(L~^-1) (App. C, Fig. 10).
    """
    _check_critical(sigma_c, nu, beta_over_nu)
    sig = np.asarray(sigma, dtype=float).ravel()
    sig = sig[sig != sigma_c]
    lt = np.asarray(ltilde_inv, dtype=float).ravel()
    if lt.size == 0 or np.any(~(lt > 0)):
        raise ParameterError("ltilde_inv must be one or more positive numbers")
    LT, S = np.meshgrid(lt, sig, indexing="ij")
    branch = np.sign(S - sigma_c).astype(int)
    A = scaling_function_f(LT, branch, nu, beta_over_nu, coeffs)
    dev = np.abs(S - sigma_c)
    return pd.DataFrame(
        {
            "ltilde_inv": LT.ravel(),
            "sigma": S.ravel(),
            "branch": branch.ravel(),
            "amplitude": A.ravel(),
            "y": (A * dev ** (beta_over_nu * nu)).ravel(),
            "L": (1.0 / (LT * dev**nu)).ravel(),
            "u": (branch * LT ** (-1.0 / nu)).ravel(),
        }
    )


def constant_ltilde_data(table, sigma_c: float, nu: float, ltilde_inv) -> pd.DataFrame:
    """Data at constant L~^-1 (Fig. 10): at each Sigma, Y interpolated in L to L* = 1/(L~^-1 |dSigma|^nu).

    Parameters
    ----------
    table : pandas.DataFrame or path
        Points with columns L, sigma, y, y_err.
    sigma_c, nu : float, dimensionless
    ltilde_inv : (k,) array_like of float, > 0, dimensionless

    Returns
    -------
    pandas.DataFrame
        Columns ``ltilde_inv``, ``sigma``, ``branch``, ``L`` (L*, in D), ``y``, ``y_err``. A row exists only
        where L* lies within the L values measured at that Sigma (no extrapolation).

    Notes
    -----
    The data sit at fixed L, so constant L~ needs an L that changes with Sigma. ln Y and the relative error
    are interpolated linearly in ln L between the two bracketing sizes, which is exact for a power law in L.
    """
    _check_critical(sigma_c, nu, 0.0)
    lt = np.asarray(ltilde_inv, dtype=float).ravel()
    if lt.size == 0 or np.any(~(lt > 0)):
        raise ParameterError("ltilde_inv must be one or more positive numbers")
    pts, _, _ = _prepare(table)
    rows = []
    for sigma, grp in pts.groupby("sigma", sort=True):
        if sigma == sigma_c or grp["L"].nunique() < 2:
            continue
        g = grp.groupby("L", sort=True)[["y", "y_err"]].mean()
        lnL = np.log(g.index.to_numpy(dtype=float))
        lny = np.log(g["y"].to_numpy())
        rel = g["y_err"].to_numpy() / g["y"].to_numpy()
        dev = abs(sigma - sigma_c)
        for lti in lt:
            lnLstar = -math.log(lti * dev**nu)
            if not lnL[0] <= lnLstar <= lnL[-1]:
                continue
            y = float(np.exp(np.interp(lnLstar, lnL, lny)))
            rows.append(
                {
                    "ltilde_inv": float(lti),
                    "sigma": float(sigma),
                    "branch": int(np.sign(sigma - sigma_c)),
                    "L": float(np.exp(lnLstar)),
                    "y": y,
                    "y_err": y * float(np.interp(lnLstar, lnL, rel)),
                }
            )
    return pd.DataFrame(rows, columns=["ltilde_inv", "sigma", "branch", "L", "y", "y_err"])


# ----------------------------------------------------------------------------------------------------------
# input tables


def _read_source(source, value: str | None):
    """A DataFrame from a DataFrame, a CSV path, or a sweep results directory."""
    if isinstance(source, pd.DataFrame):
        return source.copy()
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        if os.path.isdir(path):
            try:
                from grainshear.sweep import load_results
            except ImportError as exc:
                raise ParameterError(
                    f"{path!r} is a directory, but this installation cannot read sweep results "
                    f"(grainshear.sweep.load_results is unavailable: {exc}); export the runs to CSV and fit "
                    "that"
                ) from exc
            df = load_results(path)
            if not isinstance(df, pd.DataFrame):
                raise ParameterError(f"grainshear.sweep.load_results({path!r}) did not return a DataFrame")
            return df
        if os.path.isfile(path):
            try:
                return pd.read_csv(path)
            except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
                raise ParameterError(f"cannot read {path!r} as CSV: {exc}") from exc
        raise ParameterError(f"source {path!r} is neither a file nor a directory")
    raise ParameterError(
        "source must be a pandas DataFrame, a CSV path or a sweep results directory "
        f"(got {type(source).__name__})"
    )


def _list_points(rows, fmt: str, most: int = 8) -> str:
    rows = list(rows)
    text = ", ".join(fmt.format(*r) for r in rows[:most])
    return text + (f", and {len(rows) - most} more" if len(rows) > most else "")


def load_points(source, value: str | None = None) -> tuple[pd.DataFrame, pd.DataFrame | None, list[str]]:
    """Read a table of points (L, sigma, y, y_err) or of raw runs, checked, with Y and e_Y per point.

    Parameters
    ----------
    source : pandas.DataFrame, str or os.PathLike
        A table of points with columns ``L``, ``sigma``, ``y`` (= Y, > 0) and ``y_err`` (> 0); or a table of
        runs with columns ``L``, ``sigma``, the observable (``gamma_ms``, ``delta_ms`` or ``gamma``) and
        optionally ``censored``/``status``, reduced by :func:`~grainshear.analysis.ensemble_stats`; or a path
        to a CSV file holding either; or a sweep results directory (read by
        ``grainshear.sweep.load_results``).
    value : str, optional
        Observable column of a run table.

    Returns
    -------
    points : pandas.DataFrame
        Columns ``sigma``, ``L``, ``y``, ``y_err`` (and, for runs, the other :func:`ensemble_stats` columns),
        sorted by (sigma, L).
    runs : pandas.DataFrame or None
        The cleaned runs (columns L, sigma, value, censored) when the source held runs, else None.
    notes : list of str
        Warnings about the input (points dropped because every run was censored, points > 10 % censored).

    Raises
    ------
    ParameterError
        A missing column, NaN, non-positive Y, negative or zero errors, L < 1, fewer than two distinct L or
        Sigma.
    """
    df = _read_source(source, value)
    notes: list[str] = []
    runs = None
    cols = set(map(str, df.columns))
    if {"y", "y_err"} & cols or not (set(VALUE_COLUMNS) & cols or value in cols):
        missing = [c for c in ("L", "sigma", "y", "y_err") if c not in cols]
        if missing:
            raise ParameterError(
                f"the table is missing column(s) {', '.join(map(repr, missing))}: a table of points needs L, "
                "sigma, y, y_err, and a table of runs needs L, sigma, gamma_ms (or delta_ms) and censored"
            )
        pts = df
    else:
        runs, used = clean_runs(df, value)
        pts = ensemble_stats(runs.rename(columns={"value": used}), used)
        dead = ~(pts["y"] > 0) | ~np.isfinite(pts["y_err"])
        if dead.any():
            where = _list_points(pts.loc[dead, ["sigma", "L"]].itertuples(index=False), "(sigma={:g}, L={})")
            notes.append(
                f"{int(dead.sum())} point(s) with every run censored (or every value 0) dropped: "
                f"{where}; raise the strain cap there"
            )
            pts = pts[~dead]
        if pts["flag_censored"].any():
            flagged = pts[pts["flag_censored"]]
            where = _list_points(
                flagged[["sigma", "L", "censored_fraction"]].itertuples(index=False),
                "(sigma={:g}, L={}: {:.0%})",
            )
            notes.append(f"{len(flagged)} point(s) more than 10% censored (exponential MLE used): {where}")
    for col in ("L", "sigma", "y", "y_err"):
        vals = pd.to_numeric(pts[col], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(vals)
        if bad.any():
            raise ParameterError(
                f"column {col!r} has {int(bad.sum())} NaN, infinite or non-numeric value(s) (first at row "
                f"{pts.index[np.argmax(bad)]!r}); remove or fix those points"
            )
    out = pts.copy()
    for col in ("L", "sigma", "y", "y_err"):
        out[col] = pd.to_numeric(out[col]).astype(float)
    if (out["y_err"] < 0).any():
        raise ParameterError(
            f"column 'y_err' has {int((out['y_err'] < 0).sum())} negative error(s) "
            f"(min {out['y_err'].min():.6g}); errors must be > 0 standard errors of Y"
        )
    if (out["y_err"] == 0).any():
        raise ParameterError(
            f"column 'y_err' has {int((out['y_err'] == 0).sum())} zero error(s); a weighted fit needs "
            "y_err > 0"
        )
    if (out["y"] <= 0).any():
        raise ParameterError(
            f"column 'y' must be > 0 (Y = 1/<gamma_ms>; got min {out['y'].min():.6g}); the fit works in log Y"
        )
    if (out["L"] < 1).any():
        raise ParameterError(f"column 'L' must be >= 1 (got min {out['L'].min():g})")
    if out["L"].nunique() < 2:
        raise ParameterError(
            f"finite-size scaling needs at least two distinct L (got only L = {out['L'].iloc[0]:g})"
        )
    if out["sigma"].nunique() < 2:
        raise ParameterError(
            f"the fit needs at least two distinct sigma (got only sigma = {out['sigma'].iloc[0]:g})"
        )
    out = out.sort_values(["sigma", "L"], kind="stable").reset_index(drop=True)
    return out, runs, notes


def _prepare(table, value=None):
    return load_points(table, value)


# ----------------------------------------------------------------------------------------------------------
# the fit machinery


@dataclass(frozen=True, eq=False)
class _Data:
    """Arrays of one point table in the form the fit uses: ln Y with its error e_Y/Y."""

    sigma: np.ndarray
    L: np.ndarray
    lnL: np.ndarray
    lny: np.ndarray
    s: np.ndarray
    valid: np.ndarray

    @classmethod
    def from_points(cls, pts: pd.DataFrame) -> _Data:
        y, e = pts["y"].to_numpy(dtype=float), pts["y_err"].to_numpy(dtype=float)
        L = pts["L"].to_numpy(dtype=float)
        return cls(
            sigma=pts["sigma"].to_numpy(dtype=float),
            L=L,
            lnL=np.log(L),
            lny=np.log(y),
            s=e / y,
            valid=np.ones(y.shape, dtype=bool),
        )

    def window(self, sigma_c: float, X_max: float, L_min: float) -> np.ndarray:
        """Points with X = |Sigma - Sigma_c|/Sigma_c < X_max and L >= L_min."""
        return self.valid & (np.abs(self.sigma - sigma_c) < X_max * abs(sigma_c)) & (self.L >= L_min)


def _profile(
    d: _Data, mask: np.ndarray, sigma_c: float, nu, b, deg: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """chi^2 minimised over the polynomial's coefficients (a linear weighted least-squares problem).

    Vectorised over arrays ``nu`` and ``b`` (beta/nu) of shape (G,) at one Sigma_c. Returns chi2 (G,) and
    the coefficients a0..a_deg (G, deg + 1) in powers of u. Each row's u is scaled to [-1, 1] before solving,
    which changes no chi^2 (it reparametrises the polynomial) but keeps the normal equations well conditioned;
    these are built from the weighted moments sum_i w_i t_i^m, so the cost is O(G n deg).
    """
    nu = np.atleast_1d(np.asarray(nu, dtype=float))
    b = np.broadcast_to(np.asarray(b, dtype=float), nu.shape)
    k = deg + 1
    sig, lnL, lny, w = d.sigma[mask], d.lnL[mask], d.lny[mask], 1.0 / d.s[mask] ** 2
    with np.errstate(over="ignore", invalid="ignore"):
        u = (sig - sigma_c)[None, :] * np.exp(lnL[None, :] / nu[:, None])
    scale = np.max(np.abs(u), axis=1)
    scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
    t = u / scale[:, None]
    z = lny[None, :] + b[:, None] * lnL[None, :]
    S = np.empty((nu.size, 2 * deg + 1))
    R = np.empty((nu.size, k))
    p = np.ones_like(t)
    zw = z * w[None, :]
    for m in range(2 * deg + 1):
        S[:, m] = p @ w
        if m < k:
            R[:, m] = np.sum(p * zw, axis=1)
        p *= t
    A = S[:, np.arange(k)[:, None] + np.arange(k)[None, :]]
    coef = np.full(R.shape, np.nan)
    good = np.all(np.isfinite(A), axis=(1, 2)) & np.all(np.isfinite(R), axis=1)
    if good.any():
        try:
            coef[good] = np.linalg.solve(A[good], R[good][..., None])[..., 0]
        except np.linalg.LinAlgError:
            for i in np.flatnonzero(good):
                coef[i] = np.linalg.lstsq(A[i], R[i], rcond=None)[0]
    P = np.zeros_like(t)
    for j in range(deg, -1, -1):
        P = P * t + coef[:, j : j + 1]
    chi2 = np.sum(w[None, :] * (z - P) ** 2, axis=1)
    chi2 = np.where(np.isfinite(chi2), chi2, np.inf)
    return chi2, coef / scale[:, None] ** np.arange(k)


@dataclass
class _LMFit:
    ok: bool
    message: str
    x: np.ndarray | None = None  # sigma_c, nu, b, a0..a3 (a in powers of u)
    cov: np.ndarray | None = None  # (7, 7), same order
    chi2: float = np.nan
    n: int = 0
    at_bound: tuple = ()


def _lm(d: _Data, mask: np.ndarray, start: np.ndarray, a_start, bounds) -> _LMFit:
    """Levenberg-Marquardt over (Sigma_c, nu, beta/nu, a0..a3) on a fixed set of points (App. B)."""
    sig, lnL, lny, s = d.sigma[mask], d.lnL[mask], d.lny[mask], d.s[mask]
    n = sig.size
    sc0, nu0, b0 = (float(v) for v in start[:3])
    if a_start is None:
        chi2, a = _profile(d, mask, sc0, np.array([nu0]), b0)
        a_start = a[0]
    # fixed scale of u for this fit, so that the cubic's coefficients are of similar size
    c = float(np.max(np.abs((sig - sc0) * np.exp(lnL / nu0)))) or 1.0
    powers = np.arange(4)
    x0 = np.concatenate(([sc0, nu0, b0], np.asarray(a_start, dtype=float) * c**powers))
    if not np.all(np.isfinite(x0)):
        return _LMFit(False, "no finite starting values (the cubic collapse failed)", n=n)

    def parts(x):
        sc, nu, b = x[:3]
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            E = np.exp(lnL / nu)
            u = (sig - sc) * E
            t = u / c
        return sc, nu, b, E, u, t

    def resid(x):
        _, _, b, _, _, t = parts(x)
        with np.errstate(over="ignore", invalid="ignore"):
            P = x[3] + t * (x[4] + t * (x[5] + t * x[6]))
            r = (lny + b * lnL - P) / s
        return np.where(np.isfinite(r), r, 1e10)

    def jac(x):
        _, nu, _, E, u, t = parts(x)
        J = np.empty((n, N_PARAMS))
        with np.errstate(over="ignore", invalid="ignore"):
            dPdu = (x[4] + t * (2 * x[5] + 3 * x[6] * t)) / c
            J[:, 0] = dPdu * E / s
            J[:, 1] = dPdu * u * lnL / nu**2 / s
            J[:, 2] = lnL / s
            J[:, 3:] = -(t[:, None] ** powers) / s[:, None]
        return np.where(np.isfinite(J), J, 0.0)

    lo = np.array([bounds[0][0], bounds[1][0], bounds[2][0]])
    hi = np.array([bounds[0][1], bounds[1][1], bounds[2][1]])
    try:
        res = optimize.least_squares(resid, x0, jac=jac, method="lm", x_scale="jac", max_nfev=500)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return _LMFit(False, f"Levenberg-Marquardt failed: {exc}", n=n)
    x = res.x
    at_bound: tuple = ()
    if not (np.all(np.isfinite(x)) and np.all(x[:3] >= lo) and np.all(x[:3] <= hi)):
        # LM left the physical box (e.g. nu -> 0 or Sigma_c outside the data): refit inside it and say so
        x0b = x0.copy()
        x0b[:3] = np.clip(x0b[:3], lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
        lob = np.concatenate((lo, np.full(4, -np.inf)))
        hib = np.concatenate((hi, np.full(4, np.inf)))
        try:
            res = optimize.least_squares(
                resid, x0b, jac=jac, method="trf", bounds=(lob, hib), x_scale="jac", max_nfev=500
            )
        except (ValueError, np.linalg.LinAlgError) as exc:
            return _LMFit(False, f"bounded refit failed: {exc}", n=n)
        x = res.x
        tol = 1e-6 * (hi - lo)
        at_bound = tuple(
            name for i, name in enumerate(_NAMES[:3]) if x[i] - lo[i] < tol[i] or hi[i] - x[i] < tol[i]
        )
        if not at_bound:
            at_bound = ("LM left the box; refitted inside it",)
    if not (res.status > 0 and np.all(np.isfinite(x))):
        return _LMFit(False, f"fit did not converge: {res.message}", n=n)
    r = resid(x)
    chi2 = float(r @ r)
    J = jac(x)
    # covariance as in scipy's curve_fit: pseudo-inverse of J^T J from the SVD of J
    _, sv, VT = np.linalg.svd(J, full_matrices=False)
    thresh = np.finfo(float).eps * max(J.shape) * sv[0]
    sv = sv[sv > thresh]
    VT = VT[: sv.size]
    cov = (VT.T / sv**2) @ VT
    dof = n - N_PARAMS
    if dof > 0 and chi2 / dof > 1.0:
        # errors are known standard errors; inflate only when the fit is worse than they allow (chi2/n > 1)
        cov = cov * (chi2 / dof)
    T = np.concatenate((np.ones(3), c ** (-powers.astype(float))))
    x_out = x * T
    return _LMFit(True, "ok", x=x_out, cov=cov * np.outer(T, T), chi2=chi2, n=n, at_bound=at_bound)


@dataclass
class _WindowFit:
    X_max: float
    L_min: float
    status: str
    fit: _LMFit | None = None
    mask: np.ndarray | None = None
    settled: bool = False
    n_iter: int = 0

    def row(self, d: _Data | None) -> dict:
        row = {
            "X_max": self.X_max,
            "L_min": self.L_min,
            "status": self.status,
            "n_points": 0,
            "n_below": 0,
            "n_above": 0,
            "dof": 0,
            "chi2_per_dof": np.nan,
        }
        for name in _NAMES:
            row[name] = np.nan
            row[f"{name}_err"] = np.nan
        row.update({"settled": self.settled, "n_iter": self.n_iter, "at_bound": ""})
        if self.fit is not None and self.fit.ok:
            f = self.fit
            sc = f.x[0]
            sig = d.sigma[self.mask]
            vals, errs = _values_errors(f)
            row.update(
                {
                    "n_points": f.n,
                    "n_below": int(np.sum(sig < sc)),
                    "n_above": int(np.sum(sig > sc)),
                    "dof": f.n - N_PARAMS,
                    "chi2_per_dof": f.chi2 / (f.n - N_PARAMS),
                    "at_bound": ",".join(f.at_bound),
                }
            )
            for name in _NAMES:
                row[name], row[f"{name}_err"] = vals[name], errs[name]
        return row


def _values_errors(f: _LMFit) -> tuple[dict, dict]:
    sc, nu, b = f.x[:3]
    C = f.cov[:3, :3]
    # beta = (beta/nu) nu, first-order propagation with the nu-(beta/nu) covariance
    grad = np.array([0.0, b, nu])
    var_beta = float(grad @ C @ grad)
    vals = {"sigma_c": sc, "nu": nu, "beta_over_nu": b, "beta": b * nu}
    errs = {
        "sigma_c": math.sqrt(max(C[0, 0], 0.0)),
        "nu": math.sqrt(max(C[1, 1], 0.0)),
        "beta_over_nu": math.sqrt(max(C[2, 2], 0.0)),
        "beta": math.sqrt(max(var_beta, 0.0)),
    }
    return vals, errs


def _fit_window(
    d: _Data, X_max: float, L_min: float, start, bounds, max_iter: int, a_start=None
) -> _WindowFit:
    """LM fit with the window X < X_max, L >= L_min re-selected at each new Sigma_c until it settles."""
    start = np.asarray(start, dtype=float)
    mask = d.window(start[0], X_max, L_min)
    history: list[tuple[bytes, _LMFit, np.ndarray]] = []
    for it in range(1, max_iter + 1):
        if mask.sum() < MIN_POINTS:
            return _WindowFit(X_max, L_min, f"too few points ({int(mask.sum())} < {MIN_POINTS})", n_iter=it)
        fit = _lm(d, mask, start, a_start, bounds)
        if not fit.ok:
            return _WindowFit(X_max, L_min, fit.message, n_iter=it)
        new = d.window(fit.x[0], X_max, L_min)
        key = mask.tobytes()
        history.append((key, fit, mask))
        if np.array_equal(new, mask):
            return _WindowFit(X_max, L_min, "ok", fit=fit, mask=mask, settled=True, n_iter=it)
        seen = [h[0] for h in history]
        if new.tobytes() in seen:
            # the window cycles between point sets: keep the best fit of the cycle, and say it did not settle
            cyc = history[seen.index(new.tobytes()) :]
            k, best, m = min(cyc, key=lambda h: h[1].chi2 / max(h[1].n - N_PARAMS, 1))
            return _WindowFit(X_max, L_min, "ok", fit=best, mask=m, settled=False, n_iter=it)
        mask, start, a_start = new, fit.x[:3], fit.x[3:]
    k, best, m = history[-1]
    return _WindowFit(X_max, L_min, "ok", fit=best, mask=m, settled=False, n_iter=max_iter)


def _grid(d: _Data, window, sc_vals, nu_vals, b_vals, deg: int = 3) -> tuple[np.ndarray, np.ndarray]:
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
        chi2, a = _profile(d, mask, sc, nu_f, b_f, deg)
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
            "chi2_per_dof": _finite_or_none(self.chi2_per_dof),
            "n_points": self.n_points,
            "X_max": _finite_or_none(self.X_max),
            "L_min": self.L_min,
            "fixed_window": self.fixed_window,
            "step": list(self.step),
            "at_edge": list(self.at_edge),
        }


def _default_bounds(d: _Data, bounds) -> tuple:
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
    # default Sigma_c box: the interior of the measured Sigma values, so that a window can reach both sides
    sc = bounds.get("sigma_c", (sig[1], sig[-2]) if sig.size >= 4 else (sig[0], sig[-1]))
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


def _grid_search(
    d: _Data, window, X_max: float, L_min: float, bounds, shape, refine: int, fixed: bool
) -> GridSearchResult:
    axes = [np.linspace(lo, hi, k) for (lo, hi), k in zip(bounds, shape)]
    coarse, coefs = _grid(d, window, *axes)
    if not np.isfinite(coarse).any():
        raise ParameterError(
            f"grid search: no Sigma_c in {bounds[0]} leaves {MIN_POINTS} points in the window X < {X_max}, "
            f"L >= {L_min:g}"
        )
    best_i = np.unravel_index(np.argmin(coarse), coarse.shape)
    best = [ax[i] for ax, i in zip(axes, best_i)]
    best_chi, best_coef = float(coarse[best_i]), coefs[best_i]
    steps = [ax[1] - ax[0] for ax in axes]
    edge = tuple(name for name, ax, i in zip(_NAMES, axes, best_i) if i in (0, len(ax) - 1))
    for _ in range(refine):
        # zoom: 11 points per axis over +-1 step of the previous grid around its minimum
        sub = [np.linspace(max(lo, v - h), min(hi, v + h), 11) for (lo, hi), v, h in zip(bounds, best, steps)]
        fine, fcoefs = _grid(d, window, *sub)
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


def _check_shape(shape) -> tuple:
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
    d = _Data.from_points(pts)
    b = _default_bounds(d, bounds)
    L_min = float(d.L.min()) if L_min is None else float(L_min)
    _check_window_args([] if X_max is None else [X_max], [L_min])
    shape = _check_shape(shape)
    if X_max is None:
        window = d.window(1.0, np.inf, L_min)
        return _grid_search(d, window, np.inf, L_min, b, shape, int(refine), fixed=True)
    if window_sigma_c is not None:
        if not (np.isfinite(window_sigma_c) and window_sigma_c > 0):
            raise ParameterError(f"window_sigma_c must be > 0 (got {window_sigma_c})")
        window = d.window(float(window_sigma_c), float(X_max), L_min)
        return _grid_search(d, window, float(X_max), L_min, b, shape, int(refine), fixed=True)
    return _grid_search(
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
    _check_critical(sigma_c, nu, beta_over_nu)
    pts, _, _ = load_points(table)
    d = _Data.from_points(pts)
    mask = d.window(sigma_c, np.inf if X_max is None else X_max, -np.inf if L_min is None else L_min)
    n = int(mask.sum())
    if n <= N_PARAMS:
        return float("inf"), (np.nan,) * 4
    chi2, a = _profile(d, mask, sigma_c, np.array([nu]), beta_over_nu)
    return float(chi2[0] / (n - N_PARAMS)), tuple(float(v) for v in a[0])


def _check_window_args(X_max, L_min) -> None:
    for x in X_max:
        if not (np.isfinite(x) and x > 0):
            raise ParameterError(f"X_max values must be > 0 (got {x})")
    if L_min is not None:
        for v in L_min:
            if not (np.isfinite(v) and v >= 1):
                raise ParameterError(f"L_min values must be >= 1 (got {v})")


def _finite_or_none(v):
    v = float(v)
    return v if math.isfinite(v) else None


# ----------------------------------------------------------------------------------------------------------
# the fit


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
        Points (columns L, sigma, y, y_err), runs (L, sigma, gamma_ms or delta_ms, censored), a CSV of either,
        or a sweep results directory; see :func:`load_points`.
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
