"""Ensemble averages of microstructure columns and the two fits of Sec. III B (Figs. 5, 6).

Pure functions over a run table (pandas DataFrame, one row per run, with columns ``L``, ``sigma``, ``dim``
and the columns of :func:`grainshear.measure.measure_packing`): mean and standard error per (L, Sigma), the
fabric slope a of R_xy/R_yy = -a Sigma (and the stress slope, which force balance fixes at 1), and the
jamming fit phi_ms(L) = phi_J - A L^(-1/nu_J).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import OptimizeWarning, curve_fit

from ..errors import ParameterError


@dataclass(frozen=True)
class SlopeFit:
    """Fit of ratio = -a Sigma through the origin (Fig. 6b, 6f).

    a : float, the slope (1 for sigma_xy/sigma_yy by force balance; paper: 0.4 (3D), 0.33 (2D) for the
    fabric); a_err : its standard error; chi2_per_dof : weighted chi^2 / (n - 1) (nan without errors);
    n : number of points used.
    """

    a: float
    a_err: float
    chi2_per_dof: float
    n: int


@dataclass(frozen=True)
class JammingFit:
    """Fit of phi_ms(L) = phi_J - A L^(-1/nu_J) (Fig. 5b and its inset).

    phi_J, A, nu_J : float, with standard errors phi_J_err, A_err, nu_J_err (phi_J_err = 0 when phi_J was
    held fixed); chi2_per_dof : weighted chi^2 / (n - parameters) (nan without errors or degrees of
    freedom); n : number of L values; fixed_phi_J : True when phi_J was given, not fitted.
    """

    phi_J: float
    phi_J_err: float
    A: float
    A_err: float
    nu_J: float
    nu_J_err: float
    chi2_per_dof: float
    n: int
    fixed_phi_J: bool

    def curve(self, L) -> np.ndarray:
        """phi_J - A L^(-1/nu_J) at the given L (array), dimensionless."""
        return self.phi_J - self.A * np.asarray(L, dtype=float) ** (-1.0 / self.nu_J)


def select(
    table: pd.DataFrame, columns=(), dim: int | None = None, include_censored: bool = False
) -> pd.DataFrame:
    """Rows of one dimension, checked for the needed columns; censored runs dropped unless asked for.

    Parameters
    ----------
    table : DataFrame with columns L, sigma (and dim, censored when present).
    columns : names that must be present.
    dim : 2 or 3, or None when the table holds one dimension only.
    include_censored : keep rows whose ``censored`` is True (their final packing is not MS) or missing
        (failed runs).

    Raises
    ------
    ParameterError
        For missing columns, or a table of several dimensions without ``dim``.
    """
    if not isinstance(table, pd.DataFrame):
        raise ParameterError(f"table must be a pandas DataFrame (got {type(table).__name__})")
    missing = [c for c in ("L", "sigma", *columns) if c not in table.columns]
    if missing:
        raise ParameterError(f"the run table lacks column(s) {missing}; it has {list(table.columns)}")
    t = table
    if "dim" in t.columns:
        dims = sorted(pd.unique(t["dim"]))
        if dim is None:
            if len(dims) > 1:
                raise ParameterError(f"the table holds dim = {dims}; pass dim= to choose one")
        else:
            t = t[t["dim"] == dim]
    if not include_censored and "censored" in t.columns:
        cens = t["censored"]
        # failed runs have censored = <NA> (load_results): no final packing, so they are dropped too
        t = t[cens.notna().to_numpy() & ~cens.fillna(True).astype(bool).to_numpy()]
    return t


def initial_rows(table: pd.DataFrame, prefix: str = "init_") -> pd.DataFrame:
    """Sigma = 0 rows from the measure columns of each run's initial packing.

    The sweep's run table stores the microstructure of the final packing under the names of
    :data:`grainshear.measure.COLUMNS` and that of the shared Sigma = 0 packing with the prefix ``init_``.
    This gives one row per Sigma = 0 packing (deduplicated on ``prep_id`` when present, else on dim, L and
    seed), with ``sigma`` = 0, ``censored`` = False and the prefixed columns renamed, ready to be
    concatenated with the table for Figs. 5 and 6.

    Parameters
    ----------
    table : run table; prefix : the prefix of the initial packing's columns.

    Returns
    -------
    DataFrame (empty when the table has no prefixed columns).
    """
    cols = [c for c in table.columns if c.startswith(prefix)]
    keys = [c for c in ("dim", "L", "seed", "prep_id") if c in table.columns]
    if not cols:
        return pd.DataFrame(columns=["L", "sigma"])
    t = table[keys + cols].rename(columns={c: c[len(prefix) :] for c in cols})
    subset = ["prep_id"] if "prep_id" in keys else [k for k in ("dim", "L", "seed") if k in keys]
    t = t.drop_duplicates(subset=subset or None).copy()
    t["sigma"] = 0.0
    t["censored"] = False
    return t.reset_index(drop=True)


def ensemble_mean(
    table: pd.DataFrame,
    column: str,
    by=("L", "sigma"),
    dim: int | None = None,
    include_censored: bool = False,
) -> pd.DataFrame:
    """Mean, standard error of the mean and count of ``column`` per group.

    Parameters
    ----------
    table : run table (see :func:`select`).
    column : a measure column, e.g. "phi_ms".
    by : grouping columns, default (L, sigma).
    dim, include_censored : as for :func:`select`.

    Returns
    -------
    DataFrame with the ``by`` columns and ``mean``, ``sem`` (sample standard deviation / sqrt(n); nan for
    n = 1) and ``n``, sorted by ``by``. NaN values of the column are left out.
    """
    t = select(table, (column, *by), dim=dim, include_censored=include_censored)
    t = t[np.isfinite(t[column].astype(float))]
    g = t.groupby(list(by), sort=True)[column]
    out = pd.DataFrame({"mean": g.mean(), "sem": g.std(ddof=1) / np.sqrt(g.count()), "n": g.count()})
    return out.reset_index()


def fit_ratio_slope(sigma, ratio, err=None) -> SlopeFit:
    """Least-squares slope a of ratio = -a Sigma (a line through the origin).

    Parameters
    ----------
    sigma : (n,) array, Sigma = tau/p.
    ratio : (n,) array, e.g. ensemble means of sigma_xy/sigma_yy or R_xy/R_yy.
    err : (n,) array or None, standard errors of ``ratio`` (weights 1/err^2). Without them (or where any
        is zero or nan) the fit is unweighted and a_err comes from the residual scatter.

    Returns
    -------
    SlopeFit.

    Notes
    -----
    a = -sum w S r / sum w S^2, var(a) = 1 / sum w S^2 with w = 1/err^2 (weighted), or
    s^2 / sum S^2 with s^2 the residual variance over n - 1 (unweighted).
    """
    S = np.asarray(sigma, dtype=float)
    r = np.asarray(ratio, dtype=float)
    if S.shape != r.shape or S.ndim != 1:
        raise ParameterError("sigma and ratio must be 1-D arrays of the same length")
    ok = np.isfinite(S) & np.isfinite(r)
    weighted = err is not None
    if weighted:
        e = np.asarray(err, dtype=float)
        if e.shape != S.shape:
            raise ParameterError("err must have the shape of sigma")
        ok &= np.isfinite(e)
        weighted = bool(ok.any() and np.all(e[ok] > 0))
    S, r = S[ok], r[ok]
    if S.size < 1 or not np.any(S != 0):
        raise ParameterError("fit_ratio_slope needs at least one point with Sigma != 0")
    w = 1.0 / e[ok] ** 2 if weighted else np.ones_like(S)
    sww = float((w * S * S).sum())
    a = -float((w * S * r).sum()) / sww
    resid = r + a * S
    dof = S.size - 1
    if weighted:
        a_err = float(np.sqrt(1.0 / sww))
        chi2 = float((w * resid**2).sum() / dof) if dof > 0 else float("nan")
    else:
        s2 = float((resid**2).sum() / dof) if dof > 0 else float("nan")
        a_err = float(np.sqrt(s2 / sww))
        chi2 = float("nan")
    return SlopeFit(a=a, a_err=a_err, chi2_per_dof=chi2, n=int(S.size))


def fit_jamming(L, phi, err=None, phi_J: float | None = None) -> JammingFit:
    """Fit phi_ms(L) = phi_J - A L^(-1/nu_J), the finite-size approach to jamming (Fig. 5b).

    Parameters
    ----------
    L : (n,) array of system sizes (in D), n >= 3 (n >= 2 with phi_J fixed).
    phi : (n,) array, ensemble means of phi_ms.
    err : (n,) array or None, their standard errors (weights); None: unweighted.
    phi_J : float or None. None: fit phi_J, A and 1/nu_J (Levenberg-Marquardt, started from the linear fit
        in 1/L). A number (e.g. the paper's 0.643): fit the straight line log(phi_J - phi) = log A
        - (1/nu_J) log L, the inset of Fig. 5b; points with phi >= phi_J are left out.

    Returns
    -------
    JammingFit. nu_J = 1/slope, its error propagated from that of the slope.

    Raises
    ------
    ParameterError
        For too few usable points, or a fit that does not converge.
    """
    L = np.asarray(L, dtype=float)
    phi = np.asarray(phi, dtype=float)
    if L.shape != phi.shape or L.ndim != 1:
        raise ParameterError("L and phi must be 1-D arrays of the same length")
    e = None if err is None else np.asarray(err, dtype=float)
    ok = np.isfinite(L) & np.isfinite(phi) & (L > 0)
    if e is not None:
        ok &= np.isfinite(e) & (e > 0)
    if phi_J is not None:
        phi_J = float(phi_J)
        ok &= phi < phi_J
        n = int(ok.sum())
        if n < 2:
            raise ParameterError(f"fit_jamming with fixed phi_J needs >= 2 sizes with phi < phi_J (got {n})")
        x, y = np.log(L[ok]), np.log(phi_J - phi[ok])
        sy = None if e is None else e[ok] / (phi_J - phi[ok])  # d log(phi_J - phi) = dphi / (phi_J - phi)
        coef, cov, chi2 = _line_fit(x, y, sy)
        slope, logA = float(coef[0]), float(coef[1])
        if slope >= 0:
            raise ParameterError(f"phi_J - phi_ms does not decrease with L (log-log slope {slope:.3g})")
        s_err = float(np.sqrt(cov[0, 0]))
        A = float(np.exp(logA))
        return JammingFit(
            phi_J=phi_J,
            phi_J_err=0.0,
            A=A,
            A_err=A * float(np.sqrt(cov[1, 1])),
            nu_J=-1.0 / slope,
            nu_J_err=s_err / slope**2,
            chi2_per_dof=chi2,
            n=n,
            fixed_phi_J=True,
        )
    n = int(ok.sum())
    if n < 3:
        raise ParameterError(
            f"fit_jamming needs >= 3 sizes to fit phi_J, A and nu_J (got {n}); or pass phi_J= to fix phi_J"
        )
    Lk, pk = L[ok], phi[ok]
    sk = None if e is None else e[ok]
    c1, c0 = np.polyfit(1.0 / Lk, pk, 1)  # phi ~ phi_J - A/L: the nu_J = 1 start

    def model(Lv, pj, A, inv_nu):
        return pj - A * Lv ** (-inv_nu)

    try:
        with warnings.catch_warnings():  # three points and no errors: the covariance is undefined (inf)
            warnings.simplefilter("ignore", OptimizeWarning)
            popt, pcov = curve_fit(
                model,
                Lk,
                pk,
                p0=(c0, max(-c1, 1e-6), 1.0),
                sigma=sk,
                absolute_sigma=sk is not None,
                maxfev=20000,
            )
    except (RuntimeError, ValueError) as exc:
        raise ParameterError(f"the jamming fit did not converge ({exc}); try fixing phi_J") from exc
    pj, A, inv_nu = (float(v) for v in popt)
    perr = np.sqrt(np.diag(pcov))
    dof = n - 3
    if sk is not None and dof > 0:
        chi2 = float((((pk - model(Lk, *popt)) / sk) ** 2).sum() / dof)
    else:
        chi2 = float("nan")
    return JammingFit(
        phi_J=pj,
        phi_J_err=float(perr[0]),
        A=A,
        A_err=float(perr[1]),
        nu_J=1.0 / inv_nu,
        nu_J_err=float(perr[2]) / inv_nu**2,
        chi2_per_dof=chi2,
        n=n,
        fixed_phi_J=False,
    )


def _line_fit(x: np.ndarray, y: np.ndarray, sy: np.ndarray | None):
    """Weighted least-squares line y = c0 x + c1: (coef (c0, c1), covariance (2, 2), chi2/dof).

    With errors ``sy`` the covariance is absolute; without, it is scaled by the residual variance over
    n - 2 (nan for two points) and chi2/dof is nan.
    """
    w = np.ones_like(x) if sy is None else 1.0 / sy**2
    X = np.column_stack([x, np.ones_like(x)])
    M = X.T @ (w[:, None] * X)
    coef = np.linalg.solve(M, X.T @ (w * y))
    cov = np.linalg.inv(M)
    dof = x.size - 2
    rss = float((w * (y - X @ coef) ** 2).sum())
    if sy is None:
        cov = cov * (rss / dof if dof > 0 else np.nan)
        chi2 = float("nan")
    else:
        chi2 = rss / dof if dof > 0 else float("nan")
    return coef, cov, chi2


def ratio_slope(
    table: pd.DataFrame, column: str = "fabric_ratio_xy", dim: int | None = None, L=None
) -> SlopeFit:
    """Slope a of ``column`` = -a Sigma from the ensemble means per (L, Sigma) of a run table.

    Parameters
    ----------
    table : run table; column : "fabric_ratio_xy" (R_xy/R_yy, Fig. 6f) or "stress_ratio_xy" (Fig. 6b).
    dim : as for :func:`select`; L : one size, or None for every size together.

    Returns
    -------
    SlopeFit, weighted by the SEM of each mean (unweighted if some mean has a single run).
    """
    m = ensemble_mean(table, column, dim=dim)
    if L is not None:
        m = m[m["L"] == L]
    err = (
        m["sem"].to_numpy() if np.all(np.isfinite(m["sem"].to_numpy()) & (m["sem"].to_numpy() > 0)) else None
    )
    return fit_ratio_slope(m["sigma"].to_numpy(), m["mean"].to_numpy(), err)


def jamming_fit(
    table: pd.DataFrame, dim: int | None = None, phi_J: float | None = None, column: str = "phi_ms"
) -> JammingFit:
    """:func:`fit_jamming` on the mean phi_ms per L of a run table, pooled over every Sigma.

    Pooling follows Fig. 5b, where the curves of every Sigma lie on top of one another; each run counts
    once in its size's mean and SEM.
    """
    m = ensemble_mean(table, column, by=("L",), dim=dim)
    err = (
        m["sem"].to_numpy() if np.all(np.isfinite(m["sem"].to_numpy()) & (m["sem"].to_numpy() > 0)) else None
    )
    return fit_jamming(m["L"].to_numpy(), m["mean"].to_numpy(), err, phi_J=phi_J)
