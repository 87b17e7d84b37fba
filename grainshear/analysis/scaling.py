"""The finite-size-scaling form of Y = <gamma_ms>^-1 near the yield stress (Eq. 7), and data in its variables.

Y(Sigma, L) = L^(-beta/nu) g(u), u = (Sigma - Sigma_c) L^(+1/nu), equivalently Y = |Sigma - Sigma_c|^beta
f_pm(L^-1 / |Sigma - Sigma_c|^nu) (Eq. 7); every quantity here is dimensionless (L in grain diameters D).

Sign convention. Eq. (B1) of the paper prints (Sigma - Sigma_c) L^(-1/nu); Eq. (7) requires L^(+1/nu),
because L^-1 / |Sigma - Sigma_c|^nu is a function of |Sigma - Sigma_c| L^(1/nu) alone. The package uses +1/nu
throughout.

The fit of these forms to data is :func:`grainshear.analysis.fit_critical` (:mod:`.critical`).

References
----------
Clark et al., Phys. Rev. E 97, 062901 (2018): Eq. (7), Appendix B (Figs. 7-9), Appendix C (Fig. 10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .points import load_points

__all__ = [
    "ScaledData",
    "constant_ltilde_curves",
    "constant_ltilde_data",
    "large_system_limit",
    "plateau_amplitude",
    "scale_single_branch",
    "scale_two_branch",
    "scaling_function_f",
    "scaling_function_g",
    "scaling_variable",
]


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


def check_critical(sigma_c: float, nu: float, beta_over_nu: float) -> None:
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
    check_critical(sigma_c, nu, beta_over_nu)
    pts, _, _ = load_points(table)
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
    check_critical(sigma_c, nu, beta_over_nu)
    pts, _, _ = load_points(table)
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
    check_critical(sigma_c, nu, beta_over_nu)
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
    check_critical(sigma_c, nu, 0.0)
    lt = np.asarray(ltilde_inv, dtype=float).ravel()
    if lt.size == 0 or np.any(~(lt > 0)):
        raise ParameterError("ltilde_inv must be one or more positive numbers")
    pts, _, _ = load_points(table)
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
