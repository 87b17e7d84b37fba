"""The shape of P(value) at each (L, Sigma): how far an ensemble is from exponential.

The paper (Sec. III, Fig. 2(a)) describes P(gamma_ms) as exponential while L < xi and, below Sigma_c once
L > xi, as peaked at gamma_ms > 0: the packing then acts as a composition of uncorrelated regions, each of which
must be stable, so small strains become rare. The crossover of the shape with L is a second measure of xi(Sigma),
independent of the scaling fit of the mean. This module measures the shape per point, model-free:

- ``q10_over_median``: the 10th percentile over the median, ln(0.9) / ln(0.5) = 0.152 for an exponential, larger
  where small values are rarer than an exponential's (a peak at value > 0); it reads only the lower half of the
  distribution, so the few runs that flow far (to the cap) do not move it;
- ``cv``: the coefficient of variation (sd / mean) of the uncensored values, 1 for an exponential (the long
  tail of runs that flowed far moves it a lot: read it beside the quantile);
- ``ks_exp``: the Kolmogorov-Smirnov distance from the exponential of the same mean (its p-value ``ks_p``, with
  the mean estimated, is only a guide).

Only points whose runs are nearly all uncensored (``max_censored``) are measured: censoring at the cap cuts the
upper tail and lowers the CV whatever the shape. Values are dimensionless strains (riverbed: delta_ms in D);
a signed value below zero (the plate behind its start) is kept as it is.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

__all__ = ["EXPONENTIAL_Q10", "shape_table", "shape_crossover"]

#: the 10th percentile over the median of an exponential distribution
EXPONENTIAL_Q10 = math.log(0.9) / math.log(0.5)


def shape_table(runs: pd.DataFrame, value: str = "gamma_ms", max_censored: float = 0.02, min_runs: int = 20):
    """One row per (L, Sigma): n, censored_fraction, mean, q10_over_median, q10_err, cv, ks_exp, ks_p.

    Parameters
    ----------
    runs : DataFrame with L, sigma, ``value`` and censored (a run table).
    value : the observable's column; max_censored : points with a larger censored fraction get NaN shapes;
    min_runs : fewer runs than this: NaN shapes.
    """
    rows = []
    for (L, s), g in runs.groupby(["L", "sigma"]):
        v = pd.to_numeric(g[value], errors="coerce").dropna().to_numpy(float)
        cens = (
            g["censored"].astype("boolean").fillna(False).to_numpy(bool)
            if "censored" in g
            else np.zeros(len(g), bool)
        )
        c = float(cens.mean()) if len(cens) else math.nan
        row = {"L": int(L), "sigma": float(s), "n": int(v.size), "censored_fraction": c}
        ok = v.size >= min_runs and c <= max_censored
        if ok:
            u = v[~cens[: v.size]] if cens.size == v.size else v
            m, sd = float(u.mean()), float(u.std(ddof=1))
            med = float(np.median(v))
            boot = np.random.default_rng(0).choice(v, size=(200, v.size))
            q = np.quantile(boot, 0.1, axis=1) / np.median(boot, axis=1)
            ks = stats.kstest(v, "expon", args=(0.0, float(v.mean()))) if v.mean() > 0 else None
            row.update(
                mean=float(v.mean()),
                q10_over_median=float(np.quantile(v, 0.1) / med) if med > 0 else math.nan,
                q10_err=float(np.std(q)),
                cv=sd / m if m > 0 else math.nan,
                ks_exp=float(ks.statistic) if ks is not None else math.nan,
                ks_p=float(ks.pvalue) if ks is not None else math.nan,
            )
        else:
            row.update(mean=float(v.mean()) if v.size else math.nan, q10_over_median=math.nan,
                       q10_err=math.nan, cv=math.nan, ks_exp=math.nan, ks_p=math.nan)  # fmt: skip
        rows.append(row)
    return pd.DataFrame(rows)


def shape_crossover(table: pd.DataFrame, threshold: float = 1.5 * EXPONENTIAL_Q10) -> pd.DataFrame:
    """Per Sigma, the size L* at which q10 / median rises through ``threshold`` (default 1.5 times the
    exponential's: small values clearly rarer than an exponential's), interpolated in ln L between the
    measured sizes; NaN where it does not cross within them. Columns sigma, L_star, sizes (the L measured)."""
    rows = []
    for s, g in table.dropna(subset=["q10_over_median"]).groupby("sigma"):
        g = g.sort_values("L")
        L, q = g["L"].to_numpy(float), g["q10_over_median"].to_numpy(float)
        L_star = math.nan
        for k in range(1, len(L)):
            if q[k - 1] < threshold <= q[k]:
                f = (threshold - q[k - 1]) / (q[k] - q[k - 1])
                L_star = float(math.exp(math.log(L[k - 1]) + f * (math.log(L[k]) - math.log(L[k - 1]))))
                break
        rows.append({"sigma": float(s), "L_star": L_star, "sizes": ",".join(str(int(v)) for v in L)})
    return pd.DataFrame(rows, columns=["sigma", "L_star", "sizes"])
