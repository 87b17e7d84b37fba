"""A model-light cross-check of the critical fit: the Houdayer-Hartmann collapse quality S.

App. B fits one cubic ln g(u) through every size; Houdayer and Hartmann (Phys. Rev. B 70, 014418, 2004)
assume no form of g at all. For each point i the other sizes' points that bracket its u (two per other L) give,
by a weighted straight line, the collapse curve at u_i and its error; S = (1/N) sum_i (y_i - Y_i)^2 /
(dy_i^2 + dY_i^2) with y = ln(Y L^(beta/nu)) and dy = e_Y/Y. S ~ 1 for a collapse within the errors. S is
minimised over (Sigma_c, nu, beta/nu) (Nelder-Mead from the LM values); N S is read as a chi^2 for the
errors (where it has risen by 1, the other two values held), which makes them comparable with LM's.

Dimensionless throughout (L in D).
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from .window_fit import FitData

__all__ = ["collapse_s", "houdayer_hartmann"]


# at small nu the rescaled u = (Sigma - Sigma_c) L^(1/nu) overflows: such points get no weight (det is not
# finite), so their floating-point warnings say nothing to the user
@np.errstate(over="ignore", invalid="ignore")
def collapse_s(sigma, L, lny, s, sigma_c: float, nu: float, beta_over_nu: float) -> tuple[float, int]:
    """The Houdayer-Hartmann S of the points at the given critical values, and the number of terms N.

    Arrays ``sigma``, ``L``, ``lny`` (ln Y) and ``s`` (e_Y/Y) of equal length. Points with no bracketing point
    of another size contribute nothing; S is inf when no point has a neighbour.
    """
    if not nu > 0:
        return float("inf"), 0
    x = (sigma - sigma_c) * L ** (1.0 / nu)
    y = lny + beta_over_nu * np.log(L)
    w_all = 1.0 / s**2
    n = x.size
    W = np.zeros(n)
    Wt = np.zeros(n)
    Wtt = np.zeros(n)
    Wy = np.zeros(n)
    Wty = np.zeros(n)
    sizes = np.unique(L)
    for Lb in sizes:
        other = np.flatnonzero(Lb == L)
        order = other[np.argsort(x[other])]
        xb = x[order]
        if xb.size < 2:
            continue
        me = np.flatnonzero(Lb != L)
        k = np.searchsorted(xb, x[me])
        inside = (k > 0) & (k < xb.size)
        me, k = me[inside], k[inside]
        for nb in (order[k - 1], order[k]):
            t = x[nb] - x[me]
            w = w_all[nb]
            # each point appears once in ``me``: plain fancy-index addition is exact
            W[me] += w
            Wt[me] += w * t
            Wtt[me] += w * t * t
            Wy[me] += w * y[nb]
            Wty[me] += w * t * y[nb]
    det = W * Wtt - Wt**2
    ok = (W > 0) & (det > 1e-300 * np.maximum(W * Wtt, 1e-300))
    if not ok.any():
        return float("inf"), 0
    Y = (Wtt[ok] * Wy[ok] - Wt[ok] * Wty[ok]) / det[ok]
    varY = Wtt[ok] / det[ok]
    terms = (y[ok] - Y) ** 2 / (s[ok] ** 2 + varY)
    return float(terms.mean()), int(ok.sum())


def houdayer_hartmann(d: FitData, mask: np.ndarray, start, bounds) -> dict:
    """Minimise S over (Sigma_c, nu, beta/nu) on the points ``mask``, from ``start`` (3,), inside ``bounds``.

    Returns a JSON-ready dict: method, sigma_c, nu, beta_over_nu, their errors (``*_err``: N S + 1, the others
    held; None where S does not rise by 1 inside the box), S_min, n_terms, n_points, at_bound.
    """
    sig, L, lny, s = d.sigma[mask], d.L[mask], d.lny[mask], d.s[mask]
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    width = hi - lo

    def S_at(x):
        return collapse_s(sig, L, lny, s, *x)

    def f(z):
        # in units of the box, so that one tolerance suits all three
        zc = np.clip(z, 0.0, 1.0)
        S, _ = S_at(lo + zc * width)
        return S + 1e3 * float(np.sum((z - zc) ** 2))

    z0 = np.clip((np.asarray(start, dtype=float)[:3] - lo) / width, 0.0, 1.0)
    simplex = np.vstack([z0] + [z0 + np.eye(3)[k] * 0.03 for k in range(3)])
    with np.errstate(invalid="ignore"):  # S = inf off the collapse's overlap: inf - inf in the simplex test
        res = optimize.minimize(
            f,
            z0,
            method="Nelder-Mead",
            options={"initial_simplex": simplex, "xatol": 2e-4, "fatol": 1e-4, "maxiter": 600},
        )
    x = lo + np.clip(res.x, 0.0, 1.0) * width
    S, N = S_at(x)
    errs: list[float | None] = [None, None, None]
    if np.isfinite(S) and N > 0:
        # N S read as a chi^2: each error is where N S has risen by 1 (the other two held), both sides averaged
        target = N * S + 1.0
        for i in range(3):
            half = []
            for sign in (-1.0, 1.0):
                a, b = 0.0, 1e-3 * width[i]
                while N * S_at(x + sign * b * np.eye(3)[i])[0] < target and b < width[i]:
                    a, b = b, 2 * b
                if b >= width[i]:
                    continue
                for _ in range(12):
                    m = 0.5 * (a + b)
                    if N * S_at(x + sign * m * np.eye(3)[i])[0] < target:
                        a = m
                    else:
                        b = m
                half.append(0.5 * (a + b))
            if half:
                errs[i] = float(np.mean(half))
    names = ("sigma_c", "nu", "beta_over_nu")
    edge = [n for n, v, a, b in zip(names, x, lo, hi) if min(v - a, b - v) < 1e-4 * (b - a)]
    return {
        "method": "Houdayer-Hartmann collapse quality S (no form of g assumed)",
        "sigma_c": float(x[0]),
        "nu": float(x[1]),
        "beta_over_nu": float(x[2]),
        "sigma_c_err": errs[0],
        "nu_err": errs[1],
        "beta_over_nu_err": errs[2],
        "S_min": float(S) if np.isfinite(S) else None,
        "n_terms": int(N),
        "n_points": int(mask.sum()),
        "at_bound": edge,
    }
