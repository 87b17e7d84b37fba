"""The critical fit with a correction to scaling: Y = L^(-beta/nu) (1 + b L^(-omega)) g(u).

A leading irrelevant variable adds b L^(-omega) to the scaling form; over L = 7-40 a b ~ 0.5 with omega = 1
already moves beta/nu by ~0.1. Fitted on the primary window's points, omega given or fitted, from the values
without the correction (b = 0). Dimensionless throughout (L in D).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from ..errors import ParameterError
from .window_fit import FitData

__all__ = ["B_PRIOR_SD", "OMEGA_RANGE", "check_omega", "fit_with_correction", "likelihood_ratio"]

#: box of a fitted omega
OMEGA_RANGE = (0.2, 4.0)
#: the standard deviation of the prior on the correction's amplitude b (omega = 1) of correction='prior', and
#: the planner's width of what is known of a correction the data have not measured: a modest leading
#: correction, Y times 1 + 2/L (the size the fit's calibration tests with)
B_PRIOR_SD = 2.0


def check_omega(omega):
    """None, a float > 0 or "fit"; anything else is a ParameterError."""
    if omega is None or omega == "fit":
        return omega
    try:
        w = float(omega)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"omega must be a number > 0 or 'fit' (got {omega!r})") from exc
    if not (math.isfinite(w) and w > 0):
        raise ParameterError(f"omega must be a number > 0 or 'fit' (got {omega!r})")
    return w


def fit_with_correction(
    d: FitData, mask: np.ndarray, best: np.ndarray, omega, bounds, b_prior: float | None = None
) -> dict:
    """Least squares of ln Y = -(beta/nu) ln L + ln(1 + b L^-omega) + cubic(u) on the points ``mask``.

    ``best`` is the (7,) uncorrected fit (Sigma_c, nu, beta/nu, a0..a3 in powers of u). Returns a JSON-ready
    dict: sigma_c, nu, beta_over_nu, b, omega, each with ``*_err`` (from the Jacobian, inflated by chi^2/n
    when above 1), chi2_per_dof, dof, omega_fitted, and the shift of each critical value from ``best``.

    ``b_prior``: a Gaussian prior b ~ N(0, b_prior^2) on the amplitude, one more residual b / b_prior (a
    constrained fit: the errors then carry a correction of about that size, which these sizes alone cannot
    tell from a shift of beta/nu). ``chi2`` and ``dof`` count the prior as a point.
    """
    sig, lnL, lny, s = d.sigma[mask], d.lnL[mask], d.lny[mask], d.s[mask]
    fit_w = omega == "fit"
    n_par = 9 if fit_w else 8
    n = sig.size
    if n <= n_par:
        return {"error": f"{n} points cannot fit {n_par} parameters"}
    sc0, nu0 = float(best[0]), float(best[1])
    c = float(np.max(np.abs((sig - sc0) * np.exp(lnL / nu0)))) or 1.0
    powers = np.arange(4)
    a0 = np.asarray(best[3:], dtype=float) * c**powers
    w0 = 1.0 if fit_w else float(omega)
    x0 = np.concatenate((best[:3], a0, [0.0], [w0] if fit_w else []))

    def resid(x):
        sc, nu, b = x[:3]
        a = x[3:7]
        amp = x[7]
        w = x[8] if fit_w else w0
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            t = (sig - sc) * np.exp(lnL / nu) / c
            corr = 1.0 + amp * np.exp(-w * lnL)
            model = (
                -b * lnL
                + np.log(np.where(corr > 0, corr, np.nan))
                + a[0]
                + t * (a[1] + t * (a[2] + t * a[3]))
            )
            r = (lny - model) / s
        r = np.where(np.isfinite(r), r, 1e6)
        return r if b_prior is None else np.append(r, amp / b_prior)

    lo = np.concatenate(
        ([b[0] for b in bounds], np.full(4, -np.inf), [-np.inf], [OMEGA_RANGE[0]] if fit_w else [])
    )
    hi = np.concatenate(
        ([b[1] for b in bounds], np.full(4, np.inf), [np.inf], [OMEGA_RANGE[1]] if fit_w else [])
    )
    x0 = np.clip(x0, lo + 1e-9 * np.where(np.isfinite(lo), 1, 0), hi - 1e-9 * np.where(np.isfinite(hi), 1, 0))
    try:
        res = optimize.least_squares(resid, x0, method="trf", bounds=(lo, hi), x_scale="jac", max_nfev=2000)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return {"error": f"the corrected fit failed: {exc}"}
    x = res.x
    r = resid(x)
    chi2 = float(r @ r)
    dof = n - n_par + (0 if b_prior is None else 1)
    J = res.jac
    try:
        cov = np.linalg.pinv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((n_par, n_par), np.nan)
    if chi2 / dof > 1:
        cov = cov * chi2 / dof
    err = np.sqrt(np.clip(np.diag(cov), 0, None))
    names = ["sigma_c", "nu", "beta_over_nu"]
    out = {"method": "Y = L^(-beta/nu) (1 + b L^(-omega)) exp(cubic(u))", "omega_fitted": bool(fit_w)}
    if b_prior is not None:
        out["b_prior"] = float(b_prior)
    for i, name in enumerate(names):
        out[name] = float(x[i])
        out[f"{name}_err"] = float(err[i])
        out[f"{name}_shift"] = float(x[i] - best[i])
    out["b"], out["b_err"] = float(x[7]), float(err[7])
    out["omega"] = float(x[8]) if fit_w else w0
    out["omega_err"] = float(err[8]) if fit_w else None
    out["chi2_per_dof"] = chi2 / dof
    out["dof"] = int(dof)
    out["converged"] = bool(res.status > 0)
    out["chi2"] = chi2
    # the covariance of (Sigma_c, nu, beta/nu, a0..a3) in powers of u / c, and c (JSON-ready)
    out["covariance"] = [[float(v) for v in row] for row in cov[:7, :7]]
    tol = 1e-6
    out["at_bound"] = [
        name
        for i, name in enumerate(names + ["a0", "a1", "a2", "a3", "b"] + (["omega"] if fit_w else []))
        if (np.isfinite(lo[i]) and x[i] - lo[i] < tol * max(1, abs(lo[i])))
        or (np.isfinite(hi[i]) and hi[i] - x[i] < tol * max(1, abs(hi[i])))
    ]
    return out


#: the likelihood-ratio test's level: the correction is kept when the data ask for it at 5 %
CORRECTION_LEVEL = 0.05


def likelihood_ratio(chi2_without: float, corrected: dict, level: float = CORRECTION_LEVEL) -> dict:
    """Whether the data ask for the correction: the likelihood-ratio test of the nested fits on one set of points.

    Delta chi^2 = chi^2 (without) - chi^2 (with), divided by s = max(1, chi^2/n of the corrected fit) as the
    intervals are, against the chi^2 quantile of k degrees of freedom (k = 1 for a given omega: b alone; 2 when
    omega is fitted too). The correction is kept when Delta chi^2 / s exceeds it and the corrected fit converged
    inside its box. Returns ``kept``, ``delta_chi2``, ``threshold``, ``k``, ``p_value``, ``criterion``.
    """
    from scipy import stats  # here: scipy.stats costs 0.7 s to import

    k = 2 if corrected.get("omega_fitted") else 1
    out = {"criterion": f"likelihood-ratio test at {level:.0%}", "k": k, "kept": False}
    if "error" in corrected:
        return {**out, "delta_chi2": None, "threshold": None, "p_value": None, "why": corrected["error"]}
    s = max(1.0, float(corrected["chi2_per_dof"]))
    delta = max(float(chi2_without) - float(corrected["chi2"]), 0.0) / s
    thr = float(stats.chi2.ppf(1.0 - level, k))
    p = float(stats.chi2.sf(delta, k))
    kept = bool(delta > thr and corrected.get("converged") and not corrected.get("at_bound"))
    return {**out, "kept": kept, "delta_chi2": delta, "threshold": thr, "p_value": p}
