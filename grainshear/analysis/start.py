"""Start values of the critical fit (step 1 of App. B): where the curves Y L^(beta/nu) of different L cross.

At Sigma = Sigma_c the scaling variable u vanishes for every L, so the curves ln(Y L^(beta/nu)) against Sigma
of all sizes pass through one point, ln g(0), when beta/nu is right: the crossing estimate scans beta/nu, takes
the crossings of consecutive sizes and keeps the beta/nu where they agree best (their Sigma spread smallest);
Sigma_c is their mean. The slopes d ln(Y L^(beta/nu))/d Sigma at Sigma_c grow as L^(1/nu), which gives nu.
The paper found its start by eye on the collapse (Fig. 7); :func:`collapse_start` is that, automated on coarse
grids. Both stay inside the search box, never on its edge. Dimensionless throughout (L in D).
"""

from __future__ import annotations

import itertools

import numpy as np

from .grid import chi2_grid
from .window_fit import MIN_POINTS, FitData

__all__ = ["collapse_start", "crossing_start", "start_candidates"]


def _interior(v: float, lo: float, hi: float, margin: float = 0.05) -> float:
    """Clip into the box, keeping ``margin`` of its width from either edge."""
    m = margin * (hi - lo)
    return float(min(max(v, lo + m), hi - m))


def _smooth_curves(d: FitData, use: np.ndarray, deg: int = 3) -> list[tuple[float, np.ndarray, float, float]]:
    """Per L: (ln L, coefficients of a weighted cubic of ln Y in Sigma, Sigma range), noise smoothed out."""
    out = []
    for L in np.unique(d.L[use]):
        m = use & (d.L == L)
        sig, lny, s = d.sigma[m], d.lny[m], d.s[m]
        if sig.size < deg + 2:
            continue
        c = np.polynomial.polynomial.polyfit(sig, lny, deg, w=1.0 / s)
        out.append((float(np.log(L)), c, float(sig.min()), float(sig.max())))
    return out


def _crossings(curves, b: float, lo: float, hi: float) -> list[float]:
    """Sigma of the crossing of ln(Y L^b) of each pair of consecutive sizes inside [lo, hi] (smoothed curves).

    Where a pair's curves cross more than once, the crossing where they separate fastest is kept."""
    out = []
    P = np.polynomial.polynomial
    for (la, ca, a0, a1), (lb, cb, b0, b1) in itertools.pairwise(curves):
        s0, s1 = max(a0, b0, lo), min(a1, b1, hi)
        if not s1 > s0:
            continue
        grid = np.linspace(s0, s1, 201)
        diff = P.polyval(grid, cb) - P.polyval(grid, ca) + b * (lb - la)
        idx = np.flatnonzero(np.sign(diff[:-1]) * np.sign(diff[1:]) < 0)
        if idx.size == 0:
            continue
        slope = np.abs(np.diff(diff))[idx]
        i = idx[np.argmax(slope)]
        f = diff[i] / (diff[i] - diff[i + 1])
        out.append(float(grid[i] + f * (grid[i + 1] - grid[i])))
    return out


def crossing_start(d: FitData, L_min: float, bounds, n_b: int = 41) -> np.ndarray | None:
    """(Sigma_c, nu, beta/nu) from the crossings of ln(Y L^(beta/nu)); None when the curves never cross.

    Scans beta/nu over its box; for each value, the crossings of consecutive sizes whose Sigma lies inside the
    Sigma_c box; keeps the beta/nu whose crossings (at least half as many as pairs of sizes) have the smallest weighted
    spread.
    """
    use = d.valid & (L_min <= d.L)
    (slo, shi), (nlo, nhi), (blo, bhi) = bounds
    curves = _smooth_curves(d, use)
    n_pairs = len(curves) - 1
    if n_pairs < 2:
        return None
    best = None
    for b in np.linspace(blo, bhi, n_b):
        s = np.array(_crossings(curves, b, slo, shi))
        if s.size < max(2, (n_pairs + 1) // 2):
            continue
        # the right beta/nu makes the crossings of every pair agree (the most pairs first)
        key = (-s.size, float(np.std(s)))
        if best is None or key < best[0]:
            best = (key, float(np.mean(s)), b)
    if best is None:
        return None
    _, sc, b = best
    # nu from the slopes d ln Y / d Sigma of the smoothed curves at sc, which grow as L^(1/nu)
    P = np.polynomial.polynomial
    lnL = np.array([c[0] for c in curves])
    slope = np.array([P.polyval(sc, P.polyder(c[1])) for c in curves])
    ok = np.isfinite(slope) & (slope != 0)
    lnL, lnslope = lnL[ok], np.log(np.abs(slope[ok]))
    nu = 0.5 * (nlo + nhi)
    if len(lnL) >= 2:
        k = np.polyfit(lnL, lnslope, 1)[0]
        if k > 0:
            nu = 1.0 / k
    return np.array([_interior(sc, slo, shi), _interior(nu, nlo, nhi), _interior(b, blo, bhi)])


def collapse_start(d: FitData, L_min: float, bounds) -> tuple[np.ndarray, tuple]:
    """(Sigma_c, nu, beta/nu) from collapses on coarse grids, and the parameters whose minimum was on an edge.

    Two grid searches, each over one fixed set of points so that chi^2/n compares like with like: (1) every
    point with L >= L_min and a quintic ln g, flexible enough for the whole measured range of u; (2) the
    points with X < 0.3 about that Sigma_c and the paper's cubic. A minimum on the grid's edge is moved
    inside the box (and named), never used as it is.
    """
    axes = [np.linspace(lo, hi, k) for (lo, hi), k in zip(bounds, (21, 15, 15))]
    everything = d.window(1.0, np.inf, L_min)
    start = np.array([np.mean(bounds[0]), np.mean(bounds[1]), np.mean(bounds[2])])
    edge: tuple = ()
    chi, _ = chi2_grid(d, everything, axes[0], axes[1], axes[2], deg=5)
    if np.isfinite(chi).any():
        i = np.unravel_index(np.argmin(chi), chi.shape)
        start = np.array([ax[k] for ax, k in zip(axes, i)])
    near = d.window(start[0], 0.3, L_min)
    if near.sum() >= MIN_POINTS:
        chi, _ = chi2_grid(d, near, axes[0], axes[1], axes[2], deg=3)
        if np.isfinite(chi).any():
            i = np.unravel_index(np.argmin(chi), chi.shape)
            start = np.array([ax[k] for ax, k in zip(axes, i)])
            edge = tuple(
                name
                for name, ax, k in zip(("sigma_c", "nu", "beta_over_nu"), axes, i)
                if k in (0, len(ax) - 1)
            )
    return np.array([_interior(v, lo, hi) for v, (lo, hi) in zip(start, bounds)]), edge


def start_candidates(d: FitData, L_min: float, bounds) -> list[tuple[str, np.ndarray]]:
    """The starts to try, best guess first: the crossing estimate, the collapse, the centre of the box."""
    out = []
    cross = crossing_start(d, L_min, bounds)
    if cross is not None:
        out.append(("crossing", cross))
    coll, _ = collapse_start(d, L_min, bounds)
    out.append(("collapse", coll))
    out.append(("box_centre", np.array([0.5 * (lo + hi) for lo, hi in bounds])))
    return out
