"""The incremental protocol's observables, from a step table (one row per path and Sigma step).

A path (one packing, Sigma raised in steps of sigma_step) gives at each Sigma it reached the strain increment
of that step (``delta_gamma_ms``) and the cumulative strain from the Sigma = 0 packing (``gamma_ms``); it
ends at the first step that flows to its cap (censored), the flow onset Sigma_f of that packing. Three
candidates for the role that <gamma_ms> plays in Eq. 7 follow, each a table the finite-size-scaling fit
(:func:`~grainshear.analysis.fit_critical`) takes:

- :func:`path_observations`: per (path, Sigma) the cumulative strain and the step's increment, with the
  paths that flowed at a lower Sigma kept as censored observations (a packing that flowed at Sigma_f < Sigma
  flows at Sigma too: its strain exceeds the cap; it is never dropped);
- :func:`flow_onsets` and :func:`onset_stats`: the distribution of Sigma_f per L, its mean and width, and
  :func:`fit_onsets`, Sigma_c and nu from <Sigma_f>_L = Sigma_c + a L^(-1/nu), sd_L = b L^(-1/nu).

Pure functions over pandas tables (:func:`grainshear.sweep.load_increments` gives one). Sigma, strains
dimensionless; L in D.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..errors import ParameterError
from ..status import RunStatus

_NEEDED = ("L", "seed", "k", "sigma", "status")


def _check(steps: pd.DataFrame, value: str) -> pd.DataFrame:
    missing = [c for c in (*_NEEDED, value, f"delta_{value}") if c not in steps]
    if missing:
        raise ParameterError(f"steps: a step table needs the columns {', '.join(missing)}")
    return steps


def _path_key(steps: pd.DataFrame) -> list:
    return ["task_id"] if "task_id" in steps else ["L", "seed"]


def _observation(step, sigma: float, value: str, status: RunStatus, flowed_before: bool) -> dict:
    """The row of :func:`path_observations` that reads a path at ``sigma`` from its step ``step``."""
    dv = f"delta_{value}"
    return {
        "L": int(step["L"]),
        "seed": int(step["seed"]),
        "sigma": sigma,
        value: float(step[value]),
        dv: float(step[dv]),
        "censored": status.censored,
        "status": status.value,
        "flowed_before": flowed_before,
    }


def path_observations(steps: pd.DataFrame, sigma=None, value: str = "gamma_ms") -> pd.DataFrame:
    """Run-like rows (one per path and Sigma) of the cumulative strain and the step increment.

    Parameters
    ----------
    steps : DataFrame, one row per (path, step): L, seed, k, sigma, status, ``value`` (cumulative) and
        ``delta_<value>`` (the step's increment); ``task_id`` names the paths when present.
    sigma : the Sigma values to read each path at (default: every Sigma of the table).
    value : "gamma_ms" (simple shear) or "delta_ms" (riverbed).

    Returns
    -------
    DataFrame with L, seed, sigma, ``value``, ``delta_<value>``, censored, status, flowed_before (True on the
    rows of a path that had flowed at a lower Sigma: both values are then those of its flowing step, censored
    observations). A path that ended at a failed step gives that step's row (status failed, dropped by the
    ensemble statistics) and nothing above it; one that reached its largest Sigma nothing above that.
    """
    _check(steps, value)
    grid = sorted({float(s) for s in (steps["sigma"] if sigma is None else sigma)})
    dv = f"delta_{value}"
    out = []
    for _, path in steps.sort_values("k").groupby(_path_key(steps), sort=True):
        by_sigma = {round(float(s), 12): r for s, r in zip(path["sigma"], path.to_dict("records"))}
        last = path.iloc[-1]
        last_status = RunStatus(last["status"])
        for s in grid:
            r = by_sigma.get(round(s, 12))
            if r is not None:
                out.append(_observation(r, s, value, RunStatus(r["status"]), flowed_before=False))
            elif s > float(last["sigma"]) and last_status.censored:  # flowed below s: censored at s
                out.append(_observation(last, s, value, last_status, flowed_before=True))
    cols = ["L", "seed", "sigma", value, dv, "censored", "status", "flowed_before"]
    return pd.DataFrame(out, columns=cols)


def flow_onsets(steps: pd.DataFrame) -> pd.DataFrame:
    """Per path: L, seed, sigma_flow (the Sigma of its first censored step; NaN when it never flowed),
    flowed (bool), sigma_last (the Sigma of its last step), sigma_step (the Sigma grid's step), failed."""
    rows = []
    for _, path in steps.sort_values("k").groupby(_path_key(steps), sort=True):
        last = path.iloc[-1]
        st = RunStatus(last["status"])
        sig = np.sort(path["sigma"].to_numpy(float))
        dsig = float(np.diff(np.r_[0.0, sig]).min()) if len(sig) else math.nan
        rows.append(
            {
                "L": int(last["L"]),
                "seed": int(last["seed"]),
                "sigma_flow": float(last["sigma"]) if st.censored else math.nan,
                "flowed": st.censored,
                "sigma_last": float(last["sigma"]),
                "sigma_step": float(last["sigma_step"]) if "sigma_step" in path else dsig,
                "failed": st is RunStatus.FAILED,
            }
        )
    return pd.DataFrame(
        rows, columns=["L", "seed", "sigma_flow", "flowed", "sigma_last", "sigma_step", "failed"]
    )


def onset_stats(onsets: pd.DataFrame) -> pd.DataFrame:
    """Per L: the flow onset's mean and width over the paths that flowed, with errors.

    Sigma_f is known to a grid cell (Sigma_f - sigma_step, Sigma_f]: the mean is taken at the cells' centres
    (Sigma_f - sigma_step/2) and the variance of a uniform cell (sigma_step^2/12) is taken off the sample
    variance. Columns: L, n (paths, failed ones left out), n_flowed, mean, mean_err, sd, sd_err
    (sd / sqrt(2 (n_flowed - 1)), the normal-theory error), all_flowed (False: the paths that never flowed
    up to their last Sigma make mean and sd biased low; the row says so).
    """
    rows = []
    for L, g in onsets[~onsets["failed"].astype(bool)].groupby("L"):
        f = g[g["flowed"].astype(bool)]
        n, m = len(g), len(f)
        centre = f["sigma_flow"].to_numpy(float) - 0.5 * f["sigma_step"].to_numpy(float)
        step = float(f["sigma_step"].max()) if m else math.nan
        mean = float(centre.mean()) if m else math.nan
        var = float(centre.var(ddof=1)) - step**2 / 12 if m > 1 else math.nan
        sd = math.sqrt(max(var, 0.0)) if m > 1 else math.nan
        rows.append(
            {
                "L": int(L),
                "n": n,
                "n_flowed": m,
                "mean": mean,
                "mean_err": float(centre.std(ddof=1) / math.sqrt(m)) if m > 1 else math.nan,
                "sd": sd,
                "sd_err": sd / math.sqrt(2 * (m - 1)) if m > 1 else math.nan,
                "all_flowed": m == n,
            }
        )
    return pd.DataFrame(rows)


def fit_onsets(stats: pd.DataFrame) -> dict:
    """Sigma_c and nu from the onset statistics per L: <Sigma_f>_L = Sigma_c + a L^(-1/nu) and
    sd_L = b L^(-1/nu), one nu shared, weighted least squares (scipy ``curve_fit``, absolute sigma).

    Returns a dict: sigma_c, sigma_c_err, nu, nu_err, a, b, chi2, dof, n_L. Needs at least 3 sizes with
    finite mean and sd (ParameterError otherwise).
    """
    from scipy.optimize import curve_fit

    s = stats.dropna(subset=["mean", "mean_err", "sd", "sd_err"])
    s = s[(s["mean_err"] > 0) & (s["sd_err"] > 0)]
    if len(s) < 3:
        raise ParameterError(f"stats: fit_onsets needs >= 3 sizes with a mean and a width (got {len(s)})")
    L = s["L"].to_numpy(float)
    n = len(L)
    x = np.r_[L, L]
    y = np.r_[s["mean"].to_numpy(float), s["sd"].to_numpy(float)]
    e = np.r_[s["mean_err"].to_numpy(float), s["sd_err"].to_numpy(float)]
    is_mean = np.r_[np.ones(n, bool), np.zeros(n, bool)]

    def model(xx, sigma_c, a, b, inv_nu):
        p = xx ** (-inv_nu)
        return np.where(is_mean, sigma_c + a * p, b * p)

    p0 = (float(y[:n][-1]), 0.0, float(y[n:][0] * L[0] ** 0.5), 0.5)
    popt, pcov = curve_fit(model, x, y, p0=p0, sigma=e, absolute_sigma=True, maxfev=20000)
    resid = (y - model(x, *popt)) / e
    inv_nu, inv_nu_err = float(popt[3]), float(math.sqrt(max(pcov[3, 3], 0.0)))
    return {
        "sigma_c": float(popt[0]),
        "sigma_c_err": float(math.sqrt(max(pcov[0, 0], 0.0))),
        "nu": 1.0 / inv_nu if inv_nu else math.inf,
        "nu_err": inv_nu_err / inv_nu**2 if inv_nu else math.inf,
        "a": float(popt[1]),
        "b": float(popt[2]),
        "chi2": float((resid**2).sum()),
        "dof": int(2 * n - 4),
        "n_L": n,
    }
