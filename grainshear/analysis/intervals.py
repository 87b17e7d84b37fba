"""Confidence intervals of the critical values: the profile of chi^2, and percentile intervals of a bootstrap.

Profile: for each parameter theta of (Sigma_c, nu, beta/nu), chi^2 minimised over the other two and the
cubic's coefficients (exact: they enter linearly) on the primary window's fixed points; the interval is where
Delta chi^2 / s stays below the chi^2 quantile of one degree of freedom (1.00 for 68.27 %, 3.84 for 95 %), with
s = max(1, chi^2_min/n) the same inflation the LM covariance gets. The joint region of two or three
parameters uses the quantile of two or three degrees of freedom. An interval that reaches the search box
before the threshold is open there (reported at the bound, and flagged).

Bootstrap: percentile intervals over every resampling, a refit that failed counted as lying beyond either
end (so that k failures of n widen both ends by k/n in probability), a refit at a bound at the bound. Too
many failures leave an end unbounded (None).

Dimensionless throughout (L in D).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .window_fit import FitData, chi2_profiled

__all__ = [
    "LEVELS",
    "Interval",
    "bootstrap_intervals",
    "chi2_threshold",
    "correction_profile_intervals",
    "profile_chi2",
    "profile_intervals",
]

#: the two confidence levels reported: one and two standard deviations' worth (68.27 %, 95 %)
LEVELS = {"68": 0.6827, "95": 0.95}
_CRIT = ("sigma_c", "nu", "beta_over_nu")


def chi2_threshold(level: float, k: int = 1) -> float:
    """Delta chi^2 of a ``level`` region of ``k`` parameters (1.00 and 3.84 for k = 1)."""
    from scipy import stats  # here: scipy.stats costs 0.7 s to import

    return float(stats.chi2.ppf(level, k))


@dataclass(frozen=True)
class Interval:
    """A confidence interval [low, high] of one parameter; ``open_low``/``open_high``: cut by the search box
    (or, for a bootstrap, unbounded: then the end is None)."""

    low: float | None
    high: float | None
    open_low: bool = False
    open_high: bool = False

    def as_list(self) -> list:
        """[low, high], None for an unbounded end (JSON-ready)."""

        def f(v):
            return None if v is None or not math.isfinite(v) else float(v)

        return [f(self.low), f(self.high)]

    def contains(self, v: float) -> bool:
        """True when ``v`` lies inside (an unbounded end contains everything on its side)."""
        lo = -math.inf if self.low is None else self.low
        hi = math.inf if self.high is None else self.high
        return lo <= v <= hi


def profile_chi2(
    d: FitData, mask: np.ndarray, fixed: dict, start: np.ndarray, bounds, steps=None
) -> tuple[float, np.ndarray]:
    """chi^2 minimised over the critical values not in ``fixed`` (and the cubic), on the points ``mask``.

    ``fixed`` maps names of (sigma_c, nu, beta_over_nu) to values; ``start`` is the full (3,) start and
    ``steps`` (3,) the initial search scale (default 2 % of the box). The search is a shrinking 9 x 9 grid (+-4 steps, zoomed 4x when the minimum is inside)
    about the running minimum (vectorised: chi^2 is exact in the cubic at each node), inside the box.
    Returns the minimum and the (3,) critical values there.
    """
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    x = np.asarray(start, dtype=float).copy()
    for i, n in enumerate(_CRIT):
        if n in fixed:
            x[i] = float(fixed[n])
    free = [i for i, n in enumerate(_CRIT) if n not in fixed]
    h = (0.02 * (hi - lo)) if steps is None else np.asarray(steps, dtype=float).copy()
    h = np.where(np.isfinite(h) & (h > 0), h, 0.02 * (hi - lo))

    def chi(sc_vals, nu_vals, b_vals):
        """chi^2 on the outer product of sc x (nu, b) pairs; returns (n_sc, n_pairs)."""
        out = np.empty((len(sc_vals), len(nu_vals)))
        for k, sc in enumerate(sc_vals):
            out[k] = chi2_profiled(d, mask, float(sc), nu_vals, b_vals)[0] if sc > 0 else np.inf
        return out

    if not free:
        c = chi([x[0]], np.array([x[1]]), np.array([x[2]]))
        return float(c[0, 0]), x
    best = float(chi([x[0]], np.array([x[1]]), np.array([x[2]]))[0, 0])
    offs = np.linspace(-1.0, 1.0, 9)
    h_stop = h / 300  # the minimum to a few thousandths of the starting scale: Delta chi^2 to ~1e-5
    for _ in range(12):
        axes = []
        for i in range(3):
            if i in free:
                axes.append(np.clip(x[i] + offs * h[i] * 4, lo[i], hi[i]))
            else:
                axes.append(np.array([x[i]]))
        NU, B = np.meshgrid(axes[1], axes[2], indexing="ij")
        c = chi(axes[0], NU.ravel(), B.ravel())
        k = np.unravel_index(np.argmin(c), c.shape)
        if c[k] <= best:
            best = float(c[k])
            x = np.array([axes[0][k[0]], NU.ravel()[k[1]], B.ravel()[k[1]]])
            # a minimum on the grid's edge: move there and keep the scale, else zoom in
            on_edge = any(
                i in free
                and (abs(x[i] - axes[i][0]) < 1e-15 or abs(x[i] - axes[i][-1]) < 1e-15)
                and not (abs(x[i] - lo[i]) < 1e-15 or abs(x[i] - hi[i]) < 1e-15)
                for i in range(3)
            )
            if not on_edge:
                h = h / 4
        else:
            h = h / 4
        if np.all(h[free] < h_stop[free]):
            break
    return best, x


def profile_intervals(
    d: FitData,
    mask: np.ndarray,
    best: np.ndarray,
    errors: np.ndarray,
    chi2_min: float,
    dof: int,
    bounds,
    *,
    scale: float | None = None,
    thresholds: dict | None = None,
) -> tuple[dict, dict]:
    """68 % and 95 % profile intervals of (Sigma_c, nu, beta/nu) about the fit ``best`` (3,).

    ``errors`` (3,) are the LM standard deviations, which set the step of the walk outwards (an eighth of one).
    ``scale`` (default max(1, chi2_min / dof)) divides Delta chi^2; ``thresholds`` ({"68": t, "95": t}, default
    the chi^2 quantiles of one degree of freedom) are where the intervals end.
    Returns ``{level: {name: Interval}}`` for levels "68" and "95", and ``{name: [(value, delta_chi2/s)]}``,
    the profile as walked.
    """
    if scale is None:
        scale = max(1.0, chi2_min / dof) if dof > 0 else 1.0
    t68, t95 = chi2_threshold(LEVELS["68"]), chi2_threshold(LEVELS["95"])
    if thresholds is not None:
        t68, t95 = float(thresholds["68"]), float(thresholds["95"])
    out: dict = {"68": {}, "95": {}}
    curves: dict = {}
    for k, name in enumerate(_CRIT):
        lo_b, hi_b = bounds[k]
        h = errors[k] / 8 if np.isfinite(errors[k]) and errors[k] > 0 else 0.01 * (hi_b - lo_b)
        h = min(max(h, 1e-4 * (hi_b - lo_b)), 0.05 * (hi_b - lo_b))
        walk = [(float(best[k]), 0.0)]
        ends = {}
        for sign in (-1, 1):
            start = best.copy()
            v, prev = float(best[k]), (float(best[k]), 0.0)
            edge = hi_b if sign > 0 else lo_b
            found68 = found95 = None
            step = h
            for _ in range(400):
                v_new = v + sign * step
                at_edge = (v_new - edge) * sign >= 0
                if at_edge:
                    v_new = edge
                c, x = profile_chi2(d, mask, {name: v_new}, start, bounds, steps=errors / 4)
                dchi = max(c - chi2_min, 0.0) / scale
                walk.append((v_new, dchi))
                for thr, which in ((t68, "68"), (t95, "95")):
                    if (found68 if which == "68" else found95) is None and dchi >= thr:
                        # linear interpolation between the last two points of the walk
                        f = (thr - prev[1]) / max(dchi - prev[1], 1e-300)
                        val = prev[0] + f * (v_new - prev[0])
                        if which == "68":
                            found68 = val
                        else:
                            found95 = val
                if found95 is not None or at_edge:
                    break
                prev, v, start = (v_new, dchi), v_new, x
                step *= 1.25  # the profile steepens away from the minimum slowly: widen the step
            ends[sign] = (found68, found95, edge)
        for which, idx in (("68", 0), ("95", 1)):
            lo_v, hi_v = ends[-1][idx], ends[1][idx]
            out[which][name] = Interval(
                low=lo_b if lo_v is None else lo_v,
                high=hi_b if hi_v is None else hi_v,
                open_low=lo_v is None,
                open_high=hi_v is None,
            )
        curves[name] = sorted(walk)
    return out, curves


def bootstrap_intervals(samples: np.ndarray, n_total: int, names=_CRIT) -> dict:
    """Percentile intervals from bootstrap refits, failures counted beyond both ends.

    ``samples`` is (n_total, len(names)) with NaN rows for refits that failed. Returns
    ``{level: {name: Interval}}``; an end is None when the failures alone exceed its tail probability.
    """
    out: dict = {"68": {}, "95": {}}
    for which, level in LEVELS.items():
        a = (1.0 - level) / 2
        for j, name in enumerate(names):
            v = np.sort(samples[:, j][np.isfinite(samples[:, j])])
            f = n_total - v.size
            ends = []
            for q in (a, 1.0 - a):
                # rank (1-based) of the quantile among all n_total, failures placed at -inf (low) / +inf (high)
                if q < 0.5:
                    r = math.ceil(q * n_total - 1e-9) - f
                    ends.append(None if r < 1 or v.size == 0 else float(v[min(r, v.size) - 1]))
                else:
                    r = math.ceil(q * n_total - 1e-9)
                    ends.append(None if r > v.size or v.size == 0 else float(v[max(r, 1) - 1]))
            out[which][name] = Interval(ends[0], ends[1], ends[0] is None, ends[1] is None)
    return out


def bootstrap_refits(
    runs, pts, mask: np.ndarray, best: np.ndarray, bounds, n_boot: int, seed: int
) -> tuple[np.ndarray, int, int]:
    """Refit the primary window's points on resamplings of the runs within each (sigma, L) point.

    The window is held at the primary fit's points (what a percentile interval of that fit means), so each
    refit is one LM fit from the best values. Returns ``samples`` (n_boot, 4: sigma_c, nu, beta/nu, beta)
    with NaN rows for failed refits, the number failed and the number at a bound.
    """
    from .window_fit import PARAM_NAMES, lm_fit, values_errors

    rng = np.random.default_rng(np.random.SeedSequence(seed))
    n_pts = len(pts)
    lny = np.full((n_boot, n_pts), np.nan)
    s = np.full((n_boot, n_pts), np.nan)
    groups = {k: g for k, g in runs.groupby(["sigma", "L"], sort=False)}  # noqa: C416
    for j, (sigma, L) in enumerate(pts[["sigma", "L"]].itertuples(index=False)):
        if not mask[j]:
            continue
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
    base = FitData.from_points(pts)
    out = np.full((n_boot, len(PARAM_NAMES)), np.nan)
    failed = at_bound = 0
    for k in range(n_boot):
        valid = np.isfinite(lny[k]) & np.isfinite(s[k]) & (s[k] > 0)
        d = FitData(
            sigma=base.sigma,
            L=base.L,
            lnL=base.lnL,
            lny=np.where(valid, lny[k], 0.0),
            s=np.where(valid, s[k], 1.0),
            valid=valid,
        )
        m = mask & valid
        f = lm_fit(d, m, best[:3], best[3:], bounds) if m.sum() > 7 else None
        if f is None or not f.ok:
            failed += 1
            continue
        if f.at_bound:
            at_bound += 1
        vals, _ = values_errors(f)
        out[k] = [vals[name] for name in PARAM_NAMES]
    return out, failed, at_bound


def _union(a: Interval, b: Interval) -> Interval:
    """The union of two profile intervals (their ends are numbers: an open end sits at the box)."""
    lo = (
        a if (a.low if a.low is not None else -math.inf) <= (b.low if b.low is not None else -math.inf) else b
    )
    top = (
        a
        if (a.high if a.high is not None else math.inf) >= (b.high if b.high is not None else math.inf)
        else b
    )
    return Interval(low=lo.low, high=top.high, open_low=lo.open_low, open_high=top.open_high)


def correction_profile_intervals(
    d: FitData,
    mask: np.ndarray,
    best: np.ndarray,
    errors: np.ndarray,
    chi2_min: float,
    dof: int,
    bounds,
    omega: float,
    b_sd: float,
    b_steps: tuple = (-2.0, -1.5, -1.0, -0.5, 0.5, 1.0, 1.5, 2.0),
) -> tuple[dict, dict]:
    """68 % and 95 % profile intervals that count a correction to scaling of the expected size.

    The profile is minimised over a correction Y (1 + b L^(-omega)) too, with a Gaussian prior b ~ N(0,
    b_sd^2): f(theta) = min_b [chi^2_b(theta) / s + (b / b_sd)^2], where chi^2_b is the fit without a
    correction on the data divided by (1 + b L^(-omega)) and s = max(1, chi2_min / dof) the uncorrected fit's
    inflation. The set {f - min f < t} is the union over b of {chi^2_b / s - min chi^2_b / s < t - delta_b},
    delta_b = min chi^2_b / s + (b / b_sd)^2 - min f, so each b on the grid ``b_steps`` (in units of b_sd;
    |b| beyond 2 b_sd costs more than the 95 % threshold) gives an ordinary profile interval at a lower
    threshold, and the result is their union with the uncorrected profile's (b = 0). It widens the intervals
    by what a correction these sizes cannot tell from a shift of beta/nu would move them.

    Returns ``{level: {name: Interval}}`` and ``{"b": [...], "delta": [...]}`` (the grid and each delta_b).
    """
    scale = max(1.0, chi2_min / dof) if dof > 0 else 1.0
    t = {k: chi2_threshold(v) for k, v in LEVELS.items()}
    base, _ = profile_intervals(d, mask, best, errors, chi2_min, dof, bounds, scale=scale)
    Lw = np.power(d.L, -float(omega))
    members = [(0.0, float(chi2_min), np.asarray(best, dtype=float)[:3], d)]
    for k in b_steps:
        b = float(k) * float(b_sd)
        if not np.all(1.0 + b * Lw[mask] > 0):
            continue
        lny = d.lny.copy()
        lny[mask] -= np.log1p(b * Lw[mask])  # only the window's points enter the profile
        shifted = FitData(sigma=d.sigma, L=d.L, lnL=d.lnL, lny=lny, s=d.s, valid=d.valid, u_max=d.u_max)
        c, x = profile_chi2(shifted, mask, {}, np.asarray(best, dtype=float)[:3], bounds, steps=errors / 4)
        members.append((b, float(c), x, shifted))
    f_min = min(c / scale + (b / b_sd) ** 2 for b, c, _, _ in members)
    out = {lvl: dict(v) for lvl, v in base.items()}
    record: dict = {"b": [], "delta": []}
    for b, c, x, dd in members:
        delta = c / scale + (b / b_sd) ** 2 - f_min
        record["b"].append(b)
        record["delta"].append(float(delta))
        if b == 0.0:
            continue  # the uncorrected profile: ``base`` holds it at the full thresholds, a superset
        if t["95"] - delta <= 0:
            continue
        thr = {lvl: max(t[lvl] - delta, 1e-9) for lvl in t}
        ivs, _ = profile_intervals(dd, mask, x, errors, c, dof, bounds, scale=scale, thresholds=thr)
        for lvl in out:
            if t[lvl] - delta <= 0:
                continue
            for name in _CRIT:
                out[lvl][name] = _union(out[lvl][name], ivs[lvl][name])
    return out, record
