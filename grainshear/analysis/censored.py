"""Estimators of one ensemble's gamma_ms when some runs are censored: the mean (sample mean, or the
exponential maximum-likelihood estimate with censoring), the Kaplan-Meier survival curve and its restricted
mean, and the fit of an exponential P(gamma_ms) with its goodness-of-fit test.

A run that reaches the strain cap before finding an MS packing is a *censored* observation of gamma_ms: its
recorded value is a lower bound. Every estimator here takes one ensemble's values and censoring flags as
plain arrays and uses every run, censored or not. All quantities are dimensionless (strains; the riverbed's
delta_ms is in units of D). The per-(Sigma, L) tables built on them are :mod:`.ensemble`'s.

References
----------
Clark, Thompson, Shattuck, Ouellette, O'Hern, "Critical scaling near the yielding transition in granular
media", Phys. Rev. E 97, 062901 (2018), Sec. III A (P(gamma_ms) ~ <gamma_ms>^-1 exp(-gamma_ms/<gamma_ms>)).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError

__all__ = ["ExponentialFit", "censored_mean", "exponential_fit", "kaplan_meier", "km_restricted_mean"]


def _as_runs(values, censored, signed: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Check one ensemble's arrays: finite values (non-negative unless ``signed``) and a boolean censoring flag
    per run."""
    t = np.asarray(values, dtype=float).ravel()
    if censored is None:
        c = np.zeros(t.shape, dtype=bool)
    else:
        c_raw = np.asarray(censored).ravel()
        if c_raw.shape != t.shape:
            raise ParameterError(
                f"censored must have one flag per run ({t.size} values, got {c_raw.size} flags)"
            )
        if c_raw.dtype != bool:
            ok = np.isin(c_raw, (0, 1, True, False))
            if not np.all(ok):
                raise ParameterError(
                    f"censored must be boolean (True/False or 0/1), got e.g. {c_raw[~ok][0]!r}"
                )
        c = c_raw.astype(bool)
    if t.size == 0:
        raise ParameterError("an ensemble needs at least one run (got 0)")
    if not np.all(np.isfinite(t)):
        raise ParameterError(
            f"run values must be finite (got {np.count_nonzero(~np.isfinite(t))} NaN/inf of {t.size})"
        )
    if not signed and np.any(t < 0):
        raise ParameterError(
            f"run values (strains) must be >= 0 (got min {t.min():.6g} in {np.count_nonzero(t < 0)} runs); "
            "an exponential ensemble needs non-negative values"
        )
    return t, c


def censored_mean(values, censored=None) -> tuple[float, float, str]:
    """Mean of an exponential ensemble with right-censored runs, and its standard error.

    Parameters
    ----------
    values : (n,) array_like of float, dimensionless
        gamma_ms of each run; for a censored run, the strain reached when it was stopped.
    censored : (n,) array_like of bool, optional
        True where the run was cut off before reaching an MS packing. None means no run was censored.

    Returns
    -------
    mean : float, dimensionless
        <gamma_ms>. ``inf`` when every run is censored (the likelihood then has no maximum).
    mean_err : float, dimensionless
        Its standard error (``inf`` when every run is censored; ``nan`` for one uncensored run).
    method : str
        ``"sample"`` (no censoring: the sample mean, as in the paper) or ``"exponential_mle"``.

    Notes
    -----
    Without censoring this is the paper's estimator: the sample mean and the standard error of the mean,
    std(ddof=1)/sqrt(n) (Sec. III A, App. B).

    With censoring the exponential maximum-likelihood estimate is used. For P(gamma) = theta^-1
    exp(-gamma/theta), the log-likelihood of d completed runs and n - d censored ones is
    -d log(theta) - sum_i gamma_i / theta, maximal at

        theta_hat = (sum of all n recorded values) / d,

    with Fisher-information standard error theta_hat / sqrt(d). Averaging only the completed runs is biased
    low (it estimates the mean conditioned on gamma < cap); treating censored runs as completed is biased low
    too.

    Examples
    --------
    >>> censored_mean([0.5, 1.0, 2.0, 2.0], [False, False, True, True])[:2]
    (2.75, 1.9445436482630056)
    """
    t, c = _as_runs(values, censored, signed=True)
    d = int(np.count_nonzero(~c))
    if d == t.size:
        mean = float(t.mean())
        err = float(t.std(ddof=1) / np.sqrt(t.size)) if t.size > 1 else float("nan")
        return mean, err, "sample"
    if d == 0:
        return float("inf"), float("inf"), "exponential_mle"
    mean = float(t.sum() / d)
    return mean, float(mean / np.sqrt(d)), "exponential_mle"


def kaplan_meier(values, censored=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kaplan-Meier estimate of the survival function S(gamma) = P(gamma_ms > gamma).

    Parameters
    ----------
    values : (n,) array_like of float, dimensionless
        Recorded strain of each run.
    censored : (n,) array_like of bool, optional
        True for runs cut off before an MS packing.

    Returns
    -------
    times : (k,) ndarray
        The distinct strains at which at least one run completed, increasing.
    survival : (k,) ndarray
        S just after each of ``times``.
    n_at_risk : (k,) ndarray of int
        Runs with recorded value >= each time.
    n_events : (k,) ndarray of int
        Runs completing at each time.

    Notes
    -----
    S(t) = prod_{t_j <= t} (1 - d_j / n_j). At a tie between a completion and a censoring the completion is
    counted first (the censored run was still at risk), the usual convention.
    """
    t, c = _as_runs(values, censored)
    times = np.unique(t[~c])
    if times.size == 0:
        empty = np.zeros(0)
        return empty, empty, empty.astype(int), empty.astype(int)
    t_sorted = np.sort(t)
    n_at_risk = t.size - np.searchsorted(t_sorted, times, side="left")
    ev_sorted = np.sort(t[~c])
    n_events = np.searchsorted(ev_sorted, times, side="right") - np.searchsorted(
        ev_sorted, times, side="left"
    )
    survival = np.cumprod(1.0 - n_events / n_at_risk)
    return times, survival, n_at_risk.astype(int), n_events.astype(int)


def km_restricted_mean(values, censored=None, tau: float | None = None) -> tuple[float, float, float]:
    """Kaplan-Meier restricted mean: the model-free mean of min(gamma_ms, tau), with its Greenwood error.

    Parameters
    ----------
    values : (n,) array_like of float, dimensionless
        Recorded strain of each run.
    censored : (n,) array_like of bool, optional
        True for runs cut off before an MS packing.
    tau : float, optional, dimensionless
        Restriction point. Default: the largest recorded value (the strain cap when runs were censored there).

    Returns
    -------
    rmst : float, dimensionless
        integral_0^tau S(t) dt. Without censoring and with the default tau it equals the sample mean.
    rmst_err : float, dimensionless
        Standard error from Greenwood's formula, sum_j A_j^2 d_j / (n_j (n_j - d_j)), A_j = int_{t_j}^tau S.
    tau : float, dimensionless
        The restriction point used.

    Notes
    -----
    This needs no model of P(gamma_ms). For an exponential with mean theta it is theta (1 - exp(-tau/theta)),
    which :func:`ensemble_stats` reports beside it (``exp_restricted_mean``) as the check of the exponential
    model behind the maximum-likelihood mean.
    """
    t, c = _as_runs(values, censored)
    tau = float(t.max()) if tau is None else float(tau)
    if not tau > 0:
        raise ParameterError(f"tau must be > 0 (got {tau})")
    times, surv, n_risk, n_ev = kaplan_meier(t, c)
    keep = times <= tau
    times, surv, n_risk, n_ev = times[keep], surv[keep], n_risk[keep], n_ev[keep]
    # S is a step function: 1 on [0, t_1), surv[j] on [t_j, t_{j+1}), the last value up to tau
    knots = np.concatenate(([0.0], times, [tau]))
    levels = np.concatenate(([1.0], surv))
    pieces = levels * np.diff(knots)
    rmst = float(pieces.sum())
    # A_j = area under S from t_j to tau = sum of the pieces after the j-th step
    tail = np.cumsum(pieces[::-1])[::-1][1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(n_risk > n_ev, tail**2 * n_ev / (n_risk * (n_risk - n_ev)), 0.0)
    return rmst, float(np.sqrt(terms.sum())), tau


@dataclass(frozen=True, eq=False)
class ExponentialFit:
    """P(gamma_ms) of one ensemble beside the exponential <gamma>^-1 exp(-gamma/<gamma>).

    Attributes
    ----------
    mean, mean_err : float, dimensionless
        <gamma_ms> and its standard error (:func:`censored_mean`).
    method : str
        ``"sample"`` or ``"exponential_mle"``.
    n, n_censored : int
        Runs in the ensemble, and how many were censored.
    edges : (n_bins + 1,) ndarray
        Histogram bin edges, dimensionless.
    density : (n_bins,) ndarray
        Histogram of the completed runs normalised by *all* n runs and the bin width, so that it integrates to
        the completed fraction and is directly comparable with the model density.
    model_density : (n_bins,) ndarray
        <gamma>^-1 exp(-gamma/<gamma>) at the bin centres.
    ks_statistic : float
        sup_gamma |F_KM(gamma) - F_exp(gamma)| over gamma up to the largest completed value (F_KM is the
        empirical CDF when nothing is censored).
    ks_pvalue : float
        Parametric-bootstrap p-value of ``ks_statistic``: the fraction of ``n_mc`` exponential samples of the
        same size, with the fitted mean re-estimated on each (Lilliefors' correction) and censored at the same
        cap, whose statistic is at least as large. ``nan`` when ``n_mc == 0``.
    n_mc : int
        Number of Monte Carlo samples behind ``ks_pvalue``.
    """

    mean: float
    mean_err: float
    method: str
    n: int
    n_censored: int
    edges: np.ndarray = field(repr=False)
    density: np.ndarray = field(repr=False)
    model_density: np.ndarray = field(repr=False)
    ks_statistic: float
    ks_pvalue: float
    n_mc: int

    @property
    def centres(self) -> np.ndarray:
        """(n_bins,) ndarray: bin centres, dimensionless."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])


def _ks_exponential(
    sorted_t: np.ndarray, n_completed: np.ndarray, n_total: int, theta: np.ndarray, cap: float
) -> np.ndarray:
    """KS distance between the empirical CDF (normalised by all n runs) and an exponential CDF, batched.

    ``sorted_t`` is (B, n) with every completed value (sorted, first ``n_completed`` entries) below ``cap``;
    entries past ``n_completed`` are ignored. Valid for censoring at one common cap, where the Kaplan-Meier
    CDF below the cap is the plain empirical CDF of completed runs over n.
    """
    _B, n = sorted_t.shape
    i = np.arange(n)[None, :]
    live = i < n_completed[:, None]
    F = -np.expm1(-sorted_t / theta[:, None])
    upper = np.where(live, (i + 1) / n_total - F, -np.inf)
    lower = np.where(live, F - i / n_total, -np.inf)
    D = np.maximum(upper.max(axis=1), lower.max(axis=1))
    if np.isfinite(cap):
        # between the last completion and the cap the empirical CDF stays at d/n while F keeps rising
        D = np.maximum(D, -np.expm1(-cap / theta) - n_completed / n_total)
    return D


def exponential_fit(values, censored=None, *, bins="auto", n_mc: int = 500, seed: int = 0) -> ExponentialFit:
    """Histogram of gamma_ms and its exponential fit, with a Kolmogorov-Smirnov goodness-of-fit number.

    Parameters
    ----------
    values : (n,) array_like of float, dimensionless
        gamma_ms (or delta_ms) of each run; censored runs carry the strain reached so far.
    censored : (n,) array_like of bool, optional
        True for runs cut off before an MS packing.
    bins : int or str or sequence, optional
        Passed to :func:`numpy.histogram_bin_edges` on the completed values.
    n_mc : int, optional
        Monte Carlo samples for the p-value (0 skips it). The default 500 gives the p-value to about +-0.02.
    seed : int, optional
        Seed of the Monte Carlo samples, so that the result is reproducible.

    Returns
    -------
    ExponentialFit

    Raises
    ------
    ParameterError
        NaN or negative values, mismatched ``censored``, ``n_mc < 0``, or no completed run.

    Notes
    -----
    Sec. III A: for small L, P(gamma_ms) ~ <gamma_ms>^-1 exp(-gamma_ms/<gamma_ms>). The KS statistic against
    an exponential whose mean was fitted to the same data is not Kolmogorov-distributed; the p-value is
    therefore computed by parametric bootstrap. Censored runs are simulated as censored at the smallest
    recorded censored value (one common strain cap is assumed, as when runs stop at gamma_cap).
    """
    t, c = _as_runs(values, censored)
    if int(n_mc) < 0:
        raise ParameterError(f"n_mc must be >= 0 (got {n_mc})")
    n_mc = int(n_mc)
    mean, mean_err, method = censored_mean(t, c)
    d = int(np.count_nonzero(~c))
    if d == 0:
        raise ParameterError("exponential_fit needs at least one completed (uncensored) run (got none)")
    done = t[~c]
    edges = np.histogram_bin_edges(done, bins=bins)
    counts, _ = np.histogram(done, bins=edges)
    widths = np.diff(edges)
    with np.errstate(divide="ignore", invalid="ignore"):
        density = np.where(widths > 0, counts / (t.size * widths), 0.0)
    centres = 0.5 * (edges[1:] + edges[:-1])
    model = np.exp(-centres / mean) / mean

    cap = float(t[c].min()) if c.any() else np.inf
    if c.any() and np.any(done > cap):
        # censoring at several strains: use the Kaplan-Meier CDF
        times, surv, _, _ = kaplan_meier(t, c)
        F_km_after = 1.0 - surv
        F_km_before = np.concatenate(([0.0], F_km_after[:-1]))
        F_exp = -np.expm1(-times / mean)
        D = float(max(np.max(np.abs(F_km_after - F_exp)), np.max(np.abs(F_exp - F_km_before))))
    else:
        D = float(_ks_exponential(np.sort(done)[None, :], np.array([d]), t.size, np.array([mean]), cap)[0])

    pvalue = float("nan")
    if n_mc > 0:
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        sim = rng.exponential(mean, size=(n_mc, t.size))
        sim_c = sim >= cap
        sim_t = np.where(sim_c, cap, sim)
        sim_d = np.count_nonzero(~sim_c, axis=1)
        ok = sim_d > 0
        theta = np.where(ok, sim_t.sum(axis=1) / np.maximum(sim_d, 1), np.inf)
        # censored entries sort to the end (they equal the cap, above every completed value)
        D_sim = _ks_exponential(np.sort(sim_t, axis=1)[ok], sim_d[ok], t.size, theta[ok], cap)
        pvalue = float((np.count_nonzero(D_sim >= D) + 1) / (D_sim.size + 1))
    return ExponentialFit(
        mean=mean,
        mean_err=mean_err,
        method=method,
        n=int(t.size),
        n_censored=int(c.sum()),
        edges=edges,
        density=density,
        model_density=model,
        ks_statistic=D,
        ks_pvalue=pvalue,
        n_mc=n_mc,
    )
