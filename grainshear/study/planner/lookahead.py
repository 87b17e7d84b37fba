"""The next batch of a growing study: which sizes to add runs at, and how many, given the runs already there.

``grainshear plan STUDY.toml --from DIR --budget H`` (:func:`next_batch`). The study's run table (DIR) gives
the scaling form (:func:`~grainshear.study.planner.truth.pilot_truth`, with a correction to scaling where the
data ask for one) and the runs already made at each (L, Sigma); the cost of a run comes from the runs' own
recorded CPU time where the study has them, else from the engine's cost model. The batch is built greedily:
in steps of a tenth of a size's runs (at least ``step_min`` seeds), the step that removes the most predicted
variance of (Sigma_c, nu, beta/nu) per core-hour, each variance in units of the paper's quoted error, until
the budget is spent.

The predicted variance is the linearised (Fisher) covariance of the fit's own least-squares fit of ln Y,
Y = <value>^-1, at the points of the fit's window (|Sigma - Sigma_c| / Sigma_c <= X_max, L >= L_min) to the
scaling form Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) with g a cubic in ln (its four coefficients and b fitted
beside (Sigma_c, nu, beta/nu), as ``grainshear fit`` does): each point's Y has the relative error 1 / sqrt(n p) of an exponential mean from n runs
of which a fraction p is uncensored. It is fast (no synthetic fit) and first-order: a design's final
precision is checked by synthetic studies (``--draws``), as the planner does for any design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ...analysis.correction import B_PRIOR_SD
from ...errors import ParameterError
from .cost import RunCost, expected_drive_seconds
from .planner import as_design, checked_pilot, run_cost_for
from .truth import PARAMS, ScalingTruth, paper_errors, pilot_truth

__all__ = ["MAX_GROWTH", "Batch", "fisher_covariance", "next_batch"]

#: the most one batch multiplies a size's seeds by. The linearised covariance assumes the scaling form (with
#: at most a leading correction) holds to the data's new precision at every point; a batch that multiplies a
#: point's runs by 100 asks the form to hold to a tenth of the error it was tested at. Four-fold halves the
#: statistical error, where the next batch's fit tests the form again.
MAX_GROWTH = 4.0


def fisher_covariance(
    truth: ScalingTruth,
    points: pd.DataFrame,
    X_max: float = 0.2,
    L_min: float = 0.0,
    b_sd: float = B_PRIOR_SD,
) -> np.ndarray:
    """The linearised covariance of (Sigma_c, nu, beta/nu) from the points of a design, for the fit's model.

    The model is the one ``grainshear fit`` fits (:func:`~grainshear.analysis.fit_critical`): ln Y =
    -(beta/nu) ln L + ln(1 + b L^(-omega)) + a0 + a1 u + a2 u^2 + a3 u^3, u = (Sigma - Sigma_c) L^(1/nu), on
    the window's points, with the cubic's four coefficients free beside (Sigma_c, nu, beta/nu) and b. The
    cubic at the truth is the least-squares cubic through ln(Y L^(beta/nu) / (1 + b L^(-omega))) of the
    window's points. (A g with fewer free parameters than the fit's would credit points far from Sigma_c
    with information the fit's cubic does not draw from them: the planner then bought runs at the smallest
    sizes that the real fit cannot use.)

    Parameters
    ----------
    truth : ScalingTruth, the scaling form.
    points : DataFrame with columns L, sigma, n (runs) and p (the uncensored fraction, 0-1).
    X_max, L_min : the fit's window (|Sigma - Sigma_c| / Sigma_c <= X_max, L >= L_min; dimensionless, L in D).
    b_sd : float >= 0, how little is known of a leading correction Y (1 + b L^(-omega)): its amplitude b is
        a parameter beside the others, around ``truth.b`` with this prior standard deviation (0: no
        correction possible, the pure scaling form). Small sizes then buy less: their points cannot tell a
        correction from beta/nu.

    Returns
    -------
    3x3 ndarray (Sigma_c, nu, beta/nu), the other parameters marginalised; inf on the diagonal where the
    points cannot constrain the fit.
    """
    X = (points["sigma"] - truth.sigma_c).abs() / truth.sigma_c
    use = points[(X <= X_max) & (points["L"] >= L_min) & (points["n"] * points["p"] > 0)]
    n_par = 8  # Sigma_c, nu, beta/nu, a0..a3, b
    if len(use) < n_par or use["L"].nunique() < 2:
        return np.full((3, 3), np.inf)
    s, L = use["sigma"].to_numpy(float), use["L"].to_numpy(float)
    w = use["n"].to_numpy(float) * use["p"].to_numpy(float)  # 1 / var(ln Y)
    sc, nu, bn, b, om = truth.sigma_c, truth.nu, truth.beta_over_nu, truth.b, truth.omega
    Lnu = L ** (1.0 / nu)
    u = (s - sc) * Lnu
    corr = 1.0 + b * L ** (-om)
    ln_g = np.log(truth.y(s, L)) + bn * np.log(L) - np.log(corr)
    V = np.vander(u, 4, increasing=True)
    a = np.linalg.lstsq(V * np.sqrt(w)[:, None], ln_g * np.sqrt(w), rcond=None)[0]
    g1 = a[1] + 2 * a[2] * u + 3 * a[3] * u**2  # d ln g / du of the cubic
    J = np.empty((len(use), n_par))
    J[:, 0] = -g1 * Lnu
    J[:, 1] = -g1 * u * np.log(L) / nu**2
    J[:, 2] = -np.log(L)
    J[:, 3:7] = V
    J[:, 7] = L ** (-om) / corr
    F = J.T @ (J * w[:, None])
    F[7, 7] += 1.0 / b_sd**2 if b_sd > 0 else 1e12  # the prior on b (b_sd = 0: b held at truth.b)
    try:
        cov = np.linalg.inv(F)
    except np.linalg.LinAlgError:
        return np.full((3, 3), np.inf)
    cov = cov[:3, :3]
    if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) <= 0):
        return np.full((3, 3), np.inf)
    return cov


@dataclass
class Batch:
    """A proposed next batch.

    Attributes
    ----------
    runs_per_L : dict L -> seeds per Sigma after the batch (the study file's ``[runs]`` table).
    sigma : tuple of float, the Sigma the batch runs at (the study file's ``sigma``): the study's grid inside
        the fit's window about Sigma_c, widened by two standard deviations of Sigma_c.
    added : DataFrame L, sigma, runs_before, runs_added, censored_fraction, core_seconds_per_run, core_hours.
    core_hours : float, the batch's predicted cost (CPU core-hours: drive and preparations).
    sd_before, sd_after : dict parameter -> linearised standard deviation before and after the batch.
    reference : dict parameter -> the paper's quoted error (the unit of the objective).
    steps : list of str, the greedy steps in order ("L = 40: +6 seeds, 0.31 core-h, ...").
    notes : list of str.
    """

    runs_per_L: dict
    sigma: tuple
    added: pd.DataFrame
    core_hours: float
    sd_before: dict
    sd_after: dict
    reference: dict
    steps: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "runs_per_L": {str(k): int(v) for k, v in self.runs_per_L.items()},
            "sigma": [float(v) for v in self.sigma],
            "added": self.added.to_dict(orient="records"),
            "core_hours": self.core_hours,
            "sd_before": self.sd_before,
            "sd_after": self.sd_after,
            "reference": self.reference,
            "steps": list(self.steps),
            "notes": list(self.notes),
        }


def _objective(cov: np.ndarray, reference: dict) -> float:
    d = np.diag(cov)
    if not np.all(np.isfinite(d)):
        return math.inf
    return float(sum(d[i] / reference[k] ** 2 for i, k in enumerate(PARAMS)))


def _sd(cov: np.ndarray) -> dict:
    return {
        k: float(math.sqrt(cov[i, i])) if math.isfinite(cov[i, i]) else math.inf for i, k in enumerate(PARAMS)
    }


def next_batch(
    existing: pd.DataFrame,
    truth: ScalingTruth,
    cost: RunCost,
    budget: float,
    sizes,
    sigma,
    cap: float,
    reference: dict,
    *,
    X_max: float = 0.2,
    L_min: float = 0.0,
    step_min: int = 5,
    fraction: float = 0.1,
    value: str = "gamma_ms",
    b_sd: float = B_PRIOR_SD,
    max_growth: float = MAX_GROWTH,
) -> Batch:
    """The batch that buys the most precision per core-hour within ``budget`` (see the module docstring).

    Parameters
    ----------
    existing : DataFrame, the run table already there (columns L, sigma, ``value``, censored): counted per
        (L, Sigma) point; points of the grid it lacks count 0.
    truth : ScalingTruth; cost : RunCost (core-seconds per run); budget : float > 0, core-hours.
    sizes : iterable of int, the L values the batch may add runs at (new sizes included).
    sigma : iterable of float, the study's Sigma grid. The batch runs the part of it inside the fit's window
        about Sigma_c, widened by two standard deviations of Sigma_c (the Batch's ``sigma``), every size over
        all of that part (a study file's seeds run at every Sigma).
    cap : float, the value cap (strain_cap) of the batch's runs.
    reference : dict parameter -> error (the paper's), the unit of each parameter's variance.
    X_max, L_min : the fit's window; step_min : int, fewest seeds a step adds; fraction : a step's size as a
        fraction of the size's seeds; value : the observable's column; b_sd : the prior sd of a correction's
        amplitude (:func:`fisher_covariance`); max_growth : float >= 1, the most one batch multiplies a
        size's seeds by (a size with fewer than ``step_min`` seeds may reach ``max_growth * step_min``):
        the linearised prediction is an extrapolation from the data there, trusted only near them.
    """
    if not (isinstance(budget, (int, float)) and math.isfinite(budget) and budget > 0):
        raise ParameterError(f"budget must be a number of core-hours > 0 (got {budget!r})")
    if not (isinstance(max_growth, (int, float)) and math.isfinite(max_growth) and max_growth >= 1):
        raise ParameterError(f"max_growth must be a number >= 1 (got {max_growth!r})")
    sizes = sorted({int(v) for v in sizes})
    grid = sorted({round(float(s), 10) for s in sigma})
    if not sizes or not grid:
        raise ParameterError("the batch needs at least one size and one Sigma")
    have = existing.groupby(["L", "sigma"]).size() if len(existing) else pd.Series(dtype=float)
    counts: dict = {}
    for L in sorted(set(sizes) | {int(v) for v in existing["L"].unique()} if len(existing) else sizes):
        for s in grid:
            counts[(L, s)] = int(have.get((L, s), 0)) if len(have) else 0
    for (L, s), n in have.items() if len(have) else []:
        counts.setdefault((int(L), round(float(s), 10)), int(n))
    per_run: dict = {}
    cens: dict = {}
    for L in sizes:
        for s in grid:
            sec, c = expected_drive_seconds(cost, L, s, float(truth.mean(s, L)), cap)
            per_run[(L, s)], cens[(L, s)] = sec, c
    prep = {L: float(cost.prepare_seconds(L)) for L in sizes}
    p_unc = {k: 1.0 - cens.get(k, 0.0) for k in counts}
    for L, s in counts:
        if (L, s) not in cens:
            m = float(truth.mean(s, L))
            p_unc[(L, s)] = -math.expm1(-cap / m) if math.isfinite(cap) else 1.0

    def table(c: dict) -> pd.DataFrame:
        return pd.DataFrame([{"L": L, "sigma": s, "n": n, "p": p_unc[(L, s)]} for (L, s), n in c.items()])

    def cov_of(c: dict) -> np.ndarray:
        return fisher_covariance(truth, table(c), X_max=X_max, L_min=L_min, b_sd=b_sd)

    cov0 = cov_of(counts)
    # the batch's Sigma: the fit's window about Sigma_c, widened by two of its standard deviations (the window
    # moves with the fitted Sigma_c); runs outside it cost and add nothing to the fit
    sd_sc = math.sqrt(cov0[0, 0]) if math.isfinite(cov0[0, 0]) else math.inf
    reach = X_max * truth.sigma_c + 2.0 * sd_sc
    batch_sigma = [s for s in grid if abs(s - truth.sigma_c) <= reach] or grid
    seeds = {L: max((counts.get((L, s), 0) for s in batch_sigma), default=0) for L in sizes}
    ceiling = {L: max_growth * max(seeds[L], int(step_min)) for L in sizes}
    start_seeds = dict(seeds)
    start = dict(counts)
    obj = _objective(cov0, reference)
    spent = 0.0
    steps: list = []
    while True:
        best = None
        for L in sizes:
            dn = max(int(step_min), int(math.ceil(fraction * seeds[L])))
            dn = min(dn, int(ceiling[L]) - seeds[L])
            if dn <= 0:
                continue
            trial = dict(counts)
            for s in batch_sigma:
                trial[(L, s)] = max(trial.get((L, s), 0), seeds[L]) + dn
            # the seeds of L run at every Sigma: a point with fewer runs than the size's seeds catches up
            hours = (
                sum((trial[(L, s)] - counts.get((L, s), 0)) * per_run[(L, s)] for s in batch_sigma) / 3600.0
            )
            hours += dn * prep[L] / 3600.0
            if spent + hours > budget:
                continue
            new_obj = _objective(cov_of(trial), reference)
            gain = (
                (obj - new_obj) / hours
                if math.isfinite(obj)
                else (math.inf if math.isfinite(new_obj) else 0.0)
            )
            if best is None or gain > best[0]:
                best = (gain, L, dn, trial, hours, new_obj)
        if best is None or not best[0] > 0:
            break
        gain, L, dn, trial, hours, new_obj = best
        counts, spent, obj = trial, spent + hours, new_obj
        seeds[L] += dn
        steps.append(f"L = {L}: +{dn} seeds ({hours:.3g} core-h; objective {new_obj:.3g})")
    rows = []
    for L in sizes:
        for s in grid:
            added = counts.get((L, s), 0) - start.get((L, s), 0)
            if added > 0:
                rows.append(
                    {
                        "L": L,
                        "sigma": s,
                        "runs_before": start.get((L, s), 0),
                        "runs_added": added,
                        "censored_fraction": cens[(L, s)],
                        "core_seconds_per_run": per_run[(L, s)],
                        "core_hours": added * per_run[(L, s)] / 3600.0,
                    }
                )
    added = pd.DataFrame(rows, columns=["L", "sigma", "runs_before", "runs_added", "censored_fraction",
                                        "core_seconds_per_run", "core_hours"])  # fmt: skip
    notes = []
    if not steps:
        notes.append("no step fits the budget or improves the prediction: the budget buys nothing here")
    full = [L for L in sizes if seeds[L] >= ceiling[L] and seeds[L] > start_seeds[L]]
    if full:
        notes.append(
            f"L = {', '.join(str(L) for L in full)}: grown {max_growth:g}-fold, the most one batch does (the "
            "linearised prediction is trusted only near the data; the next batch decides again on the new runs)"
        )
    runs_per_L = {L: seeds[L] for L in sizes if seeds[L] > 0}
    if len(batch_sigma) < len(grid):
        notes.append(
            f"Sigma = {batch_sigma[0]:g}-{batch_sigma[-1]:g} ({len(batch_sigma)} of the grid's {len(grid)}): the "
            f"fit's window X_max = {X_max:g} about Sigma_c = {truth.sigma_c:.4g}, widened by two of its standard "
            "deviations; runs outside it add nothing to the fit"
        )
    return Batch(
        runs_per_L=runs_per_L,
        sigma=tuple(batch_sigma),
        added=added,
        core_hours=spent,
        sd_before=_sd(cov0),
        sd_after=_sd(cov_of(counts)),
        reference=dict(reference),
        steps=steps,
        notes=notes,
    )


def plan_batch(design, runs: pd.DataFrame, budget: float, *, cost: RunCost | None = None) -> Batch:
    """The next batch of ``design`` (a study file, SweepSpec or Design) given its run table ``runs``.

    The scaling form is the runs' own (:func:`~grainshear.study.planner.truth.pilot_truth`, the paper's
    values when the runs cannot be fitted, a correction to scaling where the data ask for one); the cost of a
    run is measured on the runs (their CPU time where recorded) unless ``cost`` is given; the sizes a batch may
    grow are the study's L, the Sigma grid the study's. Returns a :class:`Batch` whose ``runs_per_L`` is the
    study file's new ``[runs]`` table.
    """
    design = as_design(design)
    runs = checked_pilot(runs, design)
    truth, notes = pilot_truth(runs, design.geometry, design.dim)
    cost, cost_notes = run_cost_for(design, runs, cost)
    assert cost is not None
    ok = (
        runs[runs["status"].isin(["ms", "strain_cap", "step_cap", "delta_cap"])] if "status" in runs else runs
    )
    # the size of correction expected (B_PRIOR_SD), or the data's own b when it is larger; not the data's
    # error of b, which on sizes that cannot tell b from beta/nu is in the hundreds and would make every
    # design's beta/nu unmeasurable
    b_sd = max(B_PRIOR_SD, abs(truth.b))
    batch = next_batch(
        ok,
        truth,
        cost,
        budget,
        design.L,
        design.sigma,
        design.cap,
        paper_errors(design.geometry, design.dim),
        L_min=truth.L_min,
        value=design.observable,
        b_sd=b_sd,
    )
    batch.notes.insert(0, f"a correction to scaling b L^-1 allowed with prior sd {b_sd:.3g} (the data's: "
                          f"b = {truth.b:.3g} +- {truth.b_err:.2g}; at least {B_PRIOR_SD:g}, the size expected)")  # fmt: skip
    batch.notes[:0] = [f"truth: {truth.source}", *notes, f"cost: {cost.source}", *cost_notes]
    return batch


def more_data_line(design, runs: pd.DataFrame, budget: float | None = None) -> str:
    """One sentence of what more data would buy a study: the next batch (:func:`plan_batch`) for ``budget``
    CPU core-hours (default: as many as the study's runs have cost, at least 0.1), or why it cannot be said.

    Used by the report's first screen ("What more data would buy") for every geometry."""
    runs = runs[runs["status"] != "failed"] if "status" in runs else runs
    if budget is None:
        spent = 0.0
        for col in ("cpu_seconds", "task_seconds"):
            if col in runs:
                spent = max(spent, float(pd.to_numeric(runs[col], errors="coerce").fillna(0).sum()) / 3600.0)
        budget = max(spent, 0.1)
    try:
        b = plan_batch(design, runs, budget)
    except (ParameterError, ValueError, np.linalg.LinAlgError) as exc:
        return f"not computed ({str(exc).split(':')[0][:120]})"
    if not len(b.added):
        why = next((n for n in b.notes if n.startswith("no step")), b.notes[-1])
        return f"a batch of {budget:.2g} CPU core-hours buys nothing the linearised fit can see ({why})"
    per_L = b.added.groupby("L").runs_added.sum()
    where = ", ".join(f"L = {L}: +{int(n)} runs" for L, n in per_L.items())
    sds = ", ".join(
        f"{label} {_fmt_sd(b.sd_before[k])} -> {_fmt_sd(b.sd_after[k])}"
        for k, label in (("sigma_c", "Sigma_c"), ("nu", "nu"), ("beta_over_nu", "beta/nu"))
    )
    return (
        f"a next batch of {b.core_hours:.2g} CPU core-hours ({where}; `grainshear plan STUDY --from DIR "
        f"--budget {budget:.2g}`) would take the linearised sd of {sds}"
    )


def _fmt_sd(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.2g}"
