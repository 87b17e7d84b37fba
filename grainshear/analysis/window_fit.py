"""The windowed Levenberg-Marquardt fit of Appendix B: ln Y = -(beta/nu) ln L + cubic(u) on a window of points.

Internal to the critical fit (:mod:`.critical`, :mod:`.grid`): the arrays of a point table in the form the fit
uses (:class:`FitData`), chi^2 profiled over the cubic's coefficients (:func:`chi2_profiled`, exact: they enter
linearly), one LM fit on a fixed set of points (:func:`lm_fit`), and the window X = |Sigma - Sigma_c|/Sigma_c <
X_max, L >= L_min re-selected at each new Sigma_c until it settles (:func:`fit_window`). Dimensionless
throughout (L in D).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import optimize

from ..errors import ParameterError

__all__ = [
    "DEFAULT_X_MAX",
    "MIN_POINTS",
    "N_PARAMS",
    "PARAM_NAMES",
    "FitData",
    "LMFit",
    "WindowFit",
    "check_window_args",
    "chi2_profiled",
    "finite_or_none",
    "fit_window",
    "lm_fit",
    "lm_solve",
    "minpack_lm",
    "values_errors",
]

#: fit parameters: Sigma_c, nu, beta/nu and the cubic's a0..a3
N_PARAMS = 7
#: a window needs at least twice as many points as parameters (issue 5, step 3)
MIN_POINTS = 2 * N_PARAMS
#: the X_max values of the paper's scan (App. B, Figs. 8-9)
DEFAULT_X_MAX = (0.1, 0.15, 0.2, 0.3)
PARAM_NAMES = ("sigma_c", "nu", "beta_over_nu", "beta")


@dataclass(frozen=True, eq=False)
class FitData:
    """Arrays of one point table in the form the fit uses: ln Y with its error e_Y/Y."""

    sigma: np.ndarray
    L: np.ndarray
    lnL: np.ndarray
    lny: np.ndarray
    s: np.ndarray
    valid: np.ndarray
    #: the largest |u| = |Sigma - Sigma_c| L^(1/nu) a window keeps (None: windows bounded in X alone)
    u_max: float | None = None

    @classmethod
    def from_points(cls, pts: pd.DataFrame) -> FitData:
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

    def window(self, sigma_c: float, X_max: float, L_min: float, nu: float | None = None) -> np.ndarray:
        """Points with X = |Sigma - Sigma_c|/Sigma_c < X_max and L >= L_min; given ``nu`` and with
        :attr:`u_max` set, also |u| = |Sigma - Sigma_c| L^(1/nu) < u_max (the cubic g(u) is fitted over the
        same range of u at every size, not a range that grows like L^(1/nu))."""
        dist = np.abs(self.sigma - sigma_c)
        mask = self.valid & (dist < X_max * abs(sigma_c)) & (L_min <= self.L)
        if self.u_max is not None and nu is not None:
            with np.errstate(over="ignore"):
                mask &= dist * np.exp(self.lnL / float(nu)) < self.u_max
        return mask


def chi2_profiled(
    d: FitData, mask: np.ndarray, sigma_c: float, nu, b, deg: int = 3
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
class LMFit:
    ok: bool
    message: str
    x: np.ndarray = field(default_factory=lambda: np.empty(0))  # sigma_c, nu, b, a0..a3 (a in powers of u)
    cov: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))  # (7, 7), same order
    chi2: float = np.nan
    n: int = 0
    at_bound: tuple = ()


#: MINPACK's exit codes as scipy.optimize.least_squares reports them (status > 0: converged)
_MINPACK_STATUS = {0: -1, 1: 2, 2: 3, 3: 4, 4: 1, 5: 0}


def minpack_lm(resid, jac, x0: np.ndarray, max_nfev: int) -> tuple[np.ndarray, int, str]:
    """``least_squares(resid, x0, jac=jac, method="lm", x_scale="jac", max_nfev=max_nfev)``: the same MINPACK
    call (lmder, its default tolerances 1e-8, its own scaling from the Jacobian's columns), so the same
    iterates bit for bit, without least_squares' per-evaluation wrappers (about half a window fit's time:
    the residuals here cost tens of microseconds). Returns x, least_squares' status and MINPACK's message."""
    if resid(x0).size < x0.size:
        raise ValueError(
            "Method 'lm' doesn't work when the number of residuals is less than the number of variables."
        )
    x, _, _, message, ier = optimize.leastsq(
        resid, np.array(x0, dtype=float), Dfun=jac, full_output=True,
        ftol=1e-8, xtol=1e-8, gtol=1e-8, maxfev=max_nfev,
    )  # fmt: skip
    return x, _MINPACK_STATUS.get(ier, -1), message


def lm_fit(d: FitData, mask: np.ndarray, start: np.ndarray, a_start, bounds) -> LMFit:
    """Levenberg-Marquardt over (Sigma_c, nu, beta/nu, a0..a3) on a fixed set of points (App. B)."""
    sig, lnL, lny, s = d.sigma[mask], d.lnL[mask], d.lny[mask], d.s[mask]
    n = sig.size
    sc0, nu0, b0 = (float(v) for v in start[:3])
    if a_start is None:
        _, a = chi2_profiled(d, mask, sc0, np.array([nu0]), b0)
        a_start = a[0]
    # fixed scale of u for this fit, so that the cubic's coefficients are of similar size
    c = float(np.max(np.abs((sig - sc0) * np.exp(lnL / nu0)))) or 1.0
    powers = np.arange(4)
    x0 = np.concatenate(([sc0, nu0, b0], np.asarray(a_start, dtype=float) * c**powers))
    if not np.all(np.isfinite(x0)):
        return LMFit(False, "no finite starting values (the cubic collapse failed)", n=n)

    # the model's floating-point warnings (exp overflow at nu -> 0, inf - inf) are expected and handled:
    # non-finite residuals become 1e10 and non-finite derivatives 0; one errstate for the whole fit below
    def parts(x):
        sc, nu, b = x[:3]
        E = np.exp(lnL / nu)
        u = (sig - sc) * E
        t = u / c
        return sc, nu, b, E, u, t

    def resid(x):
        _, _, b, _, _, t = parts(x)
        P = x[3] + t * (x[4] + t * (x[5] + t * x[6]))
        r = (lny + b * lnL - P) / s
        return np.where(np.isfinite(r), r, 1e10)

    def jac(x):
        _, nu, _, E, u, t = parts(x)
        J = np.empty((n, N_PARAMS))
        dPdu = (x[4] + t * (2 * x[5] + 3 * x[6] * t)) / c
        J[:, 0] = dPdu * E / s
        J[:, 1] = dPdu * u * lnL / nu**2 / s
        J[:, 2] = lnL / s
        J[:, 3:] = -(t[:, None] ** powers) / s[:, None]
        return np.where(np.isfinite(J), J, 0.0)

    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return lm_solve(resid, jac, x0, bounds, n, c)


def lm_solve(resid, jac, x0: np.ndarray, bounds, n: int, c: float) -> LMFit:
    """:func:`lm_fit`'s minimisation from ``x0``: LM, a bounded refit where LM left the box, the covariance (``c``
    is the fit's scale of u: the cubic's coefficients are returned in powers of u, not of u / c)."""
    powers = np.arange(4)
    lo = np.array([bounds[0][0], bounds[1][0], bounds[2][0]])
    hi = np.array([bounds[0][1], bounds[1][1], bounds[2][1]])
    try:
        x, status, message = minpack_lm(resid, jac, x0, max_nfev=500)
    except (ValueError, TypeError, np.linalg.LinAlgError) as exc:
        return LMFit(False, f"Levenberg-Marquardt failed: {exc}", n=n)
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
            return LMFit(False, f"bounded refit failed: {exc}", n=n)
        x, status, message = res.x, res.status, res.message
        tol = 1e-6 * (hi - lo)
        at_bound = tuple(
            name for i, name in enumerate(PARAM_NAMES[:3]) if x[i] - lo[i] < tol[i] or hi[i] - x[i] < tol[i]
        )
        if not at_bound:
            at_bound = ("LM left the box; refitted inside it",)
    if not (status > 0 and np.all(np.isfinite(x))):
        return LMFit(False, f"fit did not converge: {message}", n=n)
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
    return LMFit(True, "ok", x=x_out, cov=cov * np.outer(T, T), chi2=chi2, n=n, at_bound=at_bound)


@dataclass
class WindowFit:
    X_max: float
    L_min: float
    status: str
    fit: LMFit | None = None
    mask: np.ndarray | None = None
    settled: bool = False
    n_iter: int = 0
    start: str = ""

    @property
    def lm(self) -> LMFit:
        """The LM fit of a window whose status is "ok"."""
        if self.fit is None or self.fit.x.size == 0:
            raise ValueError(f"window (X_max={self.X_max:g}, L_min={self.L_min:g}) has no fit: {self.status}")
        return self.fit

    @property
    def sel(self) -> np.ndarray:
        """The points of a fitted window (bool mask)."""
        if self.mask is None:
            raise ValueError(
                f"window (X_max={self.X_max:g}, L_min={self.L_min:g}) has no points: {self.status}"
            )
        return self.mask

    def row(self, d: FitData | None) -> dict:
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
        for name in PARAM_NAMES:
            row[name] = np.nan
            row[f"{name}_err"] = np.nan
        row.update({"settled": self.settled, "n_iter": self.n_iter, "at_bound": "", "start": self.start})
        if self.fit is not None and self.fit.ok and d is not None:
            f = self.fit
            sc = f.x[0]
            sig = d.sigma[self.sel]
            vals, errs = values_errors(f)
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
            for name in PARAM_NAMES:
                row[name], row[f"{name}_err"] = vals[name], errs[name]
        return row


def values_errors(f: LMFit) -> tuple[dict, dict]:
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


def fit_window(
    d: FitData, X_max: float, L_min: float, start, bounds, max_iter: int, a_start=None
) -> WindowFit:
    """LM fit with the window X < X_max, L >= L_min (and |u| < ``d.u_max``) re-selected at each new Sigma_c
    (and nu) until it settles."""
    start = np.asarray(start, dtype=float)
    mask = d.window(start[0], X_max, L_min, start[1])
    history: list[tuple[bytes, LMFit, np.ndarray]] = []
    for it in range(1, max_iter + 1):
        if mask.sum() < MIN_POINTS:
            return WindowFit(X_max, L_min, f"too few points ({int(mask.sum())} < {MIN_POINTS})", n_iter=it)
        fit = lm_fit(d, mask, start, a_start, bounds)
        if not fit.ok:
            return WindowFit(X_max, L_min, fit.message, n_iter=it)
        new = d.window(fit.x[0], X_max, L_min, fit.x[1])
        key = mask.tobytes()
        history.append((key, fit, mask))
        if np.array_equal(new, mask):
            return WindowFit(X_max, L_min, "ok", fit=fit, mask=mask, settled=True, n_iter=it)
        seen = [h[0] for h in history]
        if new.tobytes() in seen:
            # the window cycles between point sets: keep the best fit of the cycle, and say it did not settle
            cyc = history[seen.index(new.tobytes()) :]
            _k, best, m = min(cyc, key=lambda h: h[1].chi2 / max(h[1].n - N_PARAMS, 1))
            return WindowFit(X_max, L_min, "ok", fit=best, mask=m, settled=False, n_iter=it)
        mask, start, a_start = new, fit.x[:3], fit.x[3:]
    _, best, m = history[-1]
    return WindowFit(X_max, L_min, "ok", fit=best, mask=m, settled=False, n_iter=max_iter)


def check_window_args(X_max, L_min) -> None:
    for x in X_max:
        if not (np.isfinite(x) and x > 0):
            raise ParameterError(f"X_max values must be > 0 (got {x})")
    if L_min is not None:
        for v in L_min:
            if not (np.isfinite(v) and v >= 1):
                raise ParameterError(f"L_min values must be >= 1 (got {v})")


def finite_or_none(v):
    v = float(v)
    return v if math.isfinite(v) else None
