"""Synthetic studies of a design, drawn from a scaling form and fitted as a real study would be.

Each draw is a run table of the design: at every (L, Sigma) the design's runs for that L, each value
exponential with mean 1/Y(Sigma, L) (the ensemble statistics the analysis assumes), censored at the point's
cap (the value cap, or the value reached at ``max_steps_shear`` when that binds first), and fitted by
:func:`~grainshear.analysis.fit_critical` with its default windows (bootstrap, grid search, profile
intervals and collapse cross-check off: they change the errors and checks it quotes, not its best values;
its selection of points stays on). Values are dimensionless (riverbed delta_ms in D).
"""

from __future__ import annotations

import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ...analysis import FitOptions, fit_critical
from ...errors import ParameterError
from .truth import PARAMS, primary_at_bound

__all__ = ["MIN_FITTED", "DrawSet", "draw_runs", "fit_draw", "simulate"]

#: fewest fitted draws from which a spread is quoted
MIN_FITTED = 5


def draw_runs(design, truth, capmap: dict, rng: np.random.Generator) -> pd.DataFrame:
    """One synthetic run table of ``design``: columns L, sigma, <observable>, censored.

    ``capmap`` maps (L, sigma) to the value at which that point's runs are censored.
    """
    L_col, s_col, v_col, c_col = [], [], [], []
    for L, n in zip(design.L, design.runs):
        for s in design.sigma:
            m = float(truth.mean(s, L))
            v = rng.exponential(m, size=int(n))
            cap = capmap[(int(L), float(s))]
            c = v >= cap
            v = np.where(c, cap, v)
            L_col.append(np.full(n, int(L)))
            s_col.append(np.full(n, float(s)))
            v_col.append(v)
            c_col.append(c)
    return pd.DataFrame(
        {
            "L": np.concatenate(L_col),
            "sigma": np.concatenate(s_col),
            design.observable: np.concatenate(v_col),
            "censored": np.concatenate(c_col),
        }
    )


#: fit_critical's options for the draws: the bootstrap, the grid search, the profile intervals and the
#: collapse cross-check change the errors and checks it reports, not its best values, and cost most of its time
FIT_OPTIONS = {"grid": False, "n_bootstrap": 0, "intervals": False, "collapse_check": False}


def fit_options(extra: dict | None = None) -> dict:
    """:data:`FIT_OPTIONS` (with ``extra``), restricted to the options this fit_critical takes."""
    names = {f.name for f in dataclasses.fields(FitOptions)}
    opts = {**FIT_OPTIONS, **(extra or {})}
    return {k: v for k, v in opts.items() if k in names}


def fit_draw(runs: pd.DataFrame, value: str, options: dict | None = None) -> tuple[np.ndarray, str, str]:
    """(sigma_c, nu, beta_over_nu), status ("ok", "bound" or "failed") and the reason of a failure."""
    try:
        fit = fit_critical(runs, value=value, **(options if options is not None else fit_options()))
    except (ParameterError, np.linalg.LinAlgError, FloatingPointError) as exc:
        return np.full(3, np.nan), "failed", str(exc).split(":")[0][:120]
    est = np.array([fit.sigma_c, fit.nu, fit.beta_over_nu], dtype=float)
    if not np.all(np.isfinite(est)):
        return np.full(3, np.nan), "failed", "non-finite fit"
    return est, ("bound" if primary_at_bound(fit) else "ok"), ""


def _one(args):
    design, truth, capmap, seq, options = args
    rng = np.random.default_rng(seq)
    runs = draw_runs(design, truth, capmap, rng)
    est, status, reason = fit_draw(runs, design.observable, options)
    return est, status, reason, float(runs["censored"].mean())


@dataclass(frozen=True)
class DrawSet:
    """The fits of ``n`` synthetic studies of one design.

    Attributes
    ----------
    truth : dict, the values drawn from (sigma_c, nu, beta_over_nu)
    estimates : (n, 3) ndarray, each draw's fitted (sigma_c, nu, beta_over_nu); NaN where the fit failed
    status : (n,) ndarray of str, "ok", "bound" (the primary window's fit at a bound of the search box) or
        "failed" (no fit: e.g. no window with enough points)
    reasons : tuple of str, the failures' messages
    censored_fraction : float, mean fraction of runs censored
    """

    truth: dict
    estimates: np.ndarray = field(repr=False)
    status: np.ndarray = field(repr=False)
    reasons: tuple = ()
    censored_fraction: float = 0.0

    @property
    def n(self) -> int:
        return int(self.status.size)

    @property
    def n_failed(self) -> int:
        return int(np.sum(self.status == "failed"))

    @property
    def n_bound(self) -> int:
        return int(np.sum(self.status == "bound"))

    def deviations(self) -> np.ndarray:
        """(n, 3) estimate - truth (NaN where failed)."""
        return self.estimates - np.array([self.truth[k] for k in PARAMS])

    def summary(self, target: dict | None = None, scale: float = 1.0) -> dict:
        """Per parameter: sd, sd68, bias, and p_within_target; plus p_fitted and p_all_within.

        sd is the standard deviation of the fitted values over the draws that gave a fit (NaN with fewer
        than :data:`MIN_FITTED`), sd68 half their 16-84 % range, bias their median minus the truth;
        p_within_target counts failed fits as outside; p_fitted is the fraction of draws that gave a fit.

        ``scale`` multiplies each draw's deviation from the median (a design with k times the runs: scale
        1/sqrt(k)), keeping the median's offset from the truth (the bias) fixed.
        """
        dev = self.deviations()
        ok = np.all(np.isfinite(dev), axis=1)
        out = {}
        med = np.nanmedian(dev[ok], axis=0) if ok.any() else np.full(3, np.nan)
        d = med + (dev - med) * scale
        within_all = np.ones(self.n, dtype=bool) & ok
        enough = int(ok.sum()) >= MIN_FITTED
        for j, k in enumerate(PARAMS):
            x = d[ok, j]
            rec = {
                "sd": float(np.std(x, ddof=1)) if enough else float("nan"),
                "sd68": float(0.5 * np.subtract(*np.percentile(x, [84.135, 15.865])))
                if enough
                else float("nan"),
                "bias": float(np.median(x)) if enough else float("nan"),
            }
            if target is not None and k in target:
                inside = ok & (np.abs(np.nan_to_num(d[:, j], nan=np.inf)) <= target[k])
                rec["p_within_target"] = float(inside.mean())
                rec["target"] = float(target[k])
                within_all &= inside
            out[k] = rec
        out["p_fitted"] = float(ok.mean())
        if target is not None:
            out["p_all_within"] = float(within_all.mean())
        return out


def simulate(
    design, truth, capmap: dict, draws: int, seed: int = 0, workers: int = 1, fit: dict | None = None
) -> DrawSet:
    """Fit ``draws`` synthetic studies of ``design`` (independent streams of ``seed``; the same numbers for
    any ``workers``). ``workers`` > 1 fits them in that many processes; ``fit`` adds options of
    fit_critical to :data:`FIT_OPTIONS`."""
    if int(draws) < 2:
        raise ParameterError(f"draws must be >= 2 (got {draws})")
    seqs = np.random.SeedSequence(int(seed)).spawn(int(draws))
    options = fit_options(fit)
    tasks = [(design, truth, capmap, s, options) for s in seqs]
    workers = max(1, min(int(workers), os.cpu_count() or 1, len(tasks)))
    if workers == 1:
        res = [_one(t) for t in tasks]
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            res = list(ex.map(_one, tasks, chunksize=max(1, len(tasks) // (4 * workers))))
    est = np.array([r[0] for r in res])
    status = np.array([r[1] for r in res])
    reasons = tuple(sorted({r[2] for r in res if r[2]}))
    return DrawSet(
        truth=truth.values,
        estimates=est,
        status=status,
        reasons=reasons,
        censored_fraction=float(np.mean([r[3] for r in res])),
    )
