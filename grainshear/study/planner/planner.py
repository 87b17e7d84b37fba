"""The study planner: what a design will measure, how precisely, and at what cost; and the cheapest design
that reaches a target precision.

:func:`plan_study` draws synthetic studies of the design from a scaling form (a pilot study's fit, else the
paper's values with a calibrated g: :mod:`.truth`), fits each as the real study would be fitted
(:mod:`.simulate`), and reports the spread of the fitted (Sigma_c, nu, beta/nu) and the core-hours the design
costs (:mod:`.cost`). With a target it searches a small family of designs (:mod:`.search`). Units: Sigma and
the critical values dimensionless, L in D, costs in core-hours (CPU hours of one single-threaded worker).
"""

from __future__ import annotations

import functools
import math
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ...analysis.consistency import split_assignments
from ...errors import ParameterError
from .cost import MeasuredRunCost, RunCost, cost_table, effective_caps, engine_run_cost
from .design import Design, design_from_dict, load_design
from .search import for_budget, propose
from .simulate import DrawSet, simulate
from .truth import PARAMS, ScalingTruth, paper_errors, paper_truth, pilot_truth

__all__ = ["DEFAULT_DRAWS", "DEFAULT_LEVEL", "Plan", "check_target", "parse_target", "plan_study"]

#: synthetic studies per prediction: the sd of a parameter is then known to about 11 % (1/sqrt(2 n))
DEFAULT_DRAWS = 40
#: the probability with which a proposed design must land every parameter within its target band
DEFAULT_LEVEL = 0.8


def check_target(target) -> dict | None:
    """``target`` as {parameter: half-width > 0}; ParameterError naming an unknown parameter or bad value."""
    if target is None:
        return None
    if not isinstance(target, dict) or not target:
        raise ParameterError(
            f"target must be a non-empty mapping of {', '.join(PARAMS)} to numbers (got {target!r})"
        )
    out = {}
    for k, v in target.items():
        if k not in PARAMS:
            raise ParameterError(f"target: unknown parameter {k!r} (allowed: {', '.join(PARAMS)})")
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ParameterError(f"target: {k} must be a number > 0 (got {v!r})") from None
        if isinstance(v, bool) or not (math.isfinite(x) and x > 0):
            raise ParameterError(f"target: {k} must be a finite number > 0 (got {v!r})")
        out[k] = x
    return out


def parse_target(text: str) -> dict:
    """``"sigma_c=0.01,nu=0.3"`` -> {"sigma_c": 0.01, "nu": 0.3}; ParameterError naming what is wrong."""
    out = {}
    for item, name, val in split_assignments(text):
        if val is None:
            raise ParameterError(f"--target: {item!r} is not NAME=VALUE (allowed names: {', '.join(PARAMS)})")
        if name not in PARAMS:
            raise ParameterError(f"--target: unknown parameter {name!r} (allowed: {', '.join(PARAMS)})")
        try:
            out[name] = float(val)
        except ValueError:
            raise ParameterError(f"--target: {name} must be a number > 0 (got {val.strip()!r})") from None
    if not out:
        raise ParameterError(f"--target: give at least one of {', '.join(PARAMS)} as NAME=VALUE")
    return check_target(out)


@dataclass(frozen=True)
class Plan:
    """A design's predicted precision and cost.

    Attributes
    ----------
    design : Design
        What the study runs.
    truth : ScalingTruth
        The scaling form the synthetic studies were drawn from.
    draws : DrawSet
        The fits of the synthetic studies.
    predicted : dict
        Per parameter (sigma_c, nu, beta_over_nu): ``sd`` (standard deviation of the fitted value over the
        draws), ``sd68`` (half the 16-84 % range), ``bias`` (median minus truth) and, with a target,
        ``p_within_target`` (the fraction of draws within +-target of the truth, failed fits counting as
        outside) and ``target``; with a target also ``p_all_within`` (every targeted parameter at once).
    core_hours : float or None
        Expected core-hours of the whole study (None when no cost source is available).
    cost_table : pandas.DataFrame or None
        Where the cost goes (:func:`~grainshear.study.planner.cost.cost_table`).
    caps : pandas.DataFrame
        Each point's censoring value and which cap binds (:func:`~.cost.effective_caps`).
    cost_source : str
        Where the costs come from, or why there are none.
    target : dict or None; level : float
    notes : tuple of str
        Everything a reader should know (the truth's source, caps that bind, failed fits...).
    proposal : Plan or None
        With a target: the cheapest design of the searched family that meets it (its own Plan).
    searched : pandas.DataFrame or None
        The candidate designs tried, with their estimated cost at the target.
    """

    design: Design
    truth: ScalingTruth
    draws: DrawSet = field(repr=False)
    predicted: dict
    core_hours: float | None
    cost_table: pd.DataFrame | None = field(repr=False)
    caps: pd.DataFrame = field(repr=False)
    cost_source: str = ""
    target: dict | None = None
    level: float = DEFAULT_LEVEL
    notes: tuple = ()
    proposal: Plan | None = None
    searched: pd.DataFrame | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """JSON-ready: core_hours, predicted, cost_table, design, truth, notes, and the proposal (when any)."""

        def clean(v):
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            if isinstance(v, (float, np.floating)):
                return float(v) if math.isfinite(v) else None
            if isinstance(v, np.integer):
                return int(v)
            if isinstance(v, np.bool_):
                return bool(v)
            return v

        out = {
            "core_hours": self.core_hours,
            "predicted": self.predicted,
            "cost_table": None if self.cost_table is None else self.cost_table.to_dict("records"),
            "cost_source": self.cost_source,
            "study": self.design.to_dict(),
            "truth": self.truth.to_dict(),
            "draws": {
                "n": self.draws.n,
                "failed": self.draws.n_failed,
                "at_bound": self.draws.n_bound,
                "censored_fraction": self.draws.censored_fraction,
            },
            "caps": self.caps.to_dict("records"),
            "notes": list(self.notes),
        }
        if self.target is not None:
            out["target"] = dict(self.target)
            out["level"] = self.level
        if self.proposal is not None:
            p = self.proposal
            out["design"] = {
                **p.design.to_dict(),
                "core_hours": p.core_hours,
                "predicted": p.predicted,
                "meets_target": (
                    bool(p.predicted["p_all_within"] >= self.level) if "p_all_within" in p.predicted else None
                ),
                "cost_table": None if p.cost_table is None else p.cost_table.to_dict("records"),
                "notes": list(p.notes),
            }
        return clean(out)


def as_design(spec) -> Design:
    """A :class:`Design` from a Design, a study file's path, a dict of a study file or a SweepSpec; ParameterError
    otherwise."""
    if isinstance(spec, Design):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        return load_design(spec)
    if isinstance(spec, dict):
        return design_from_dict(spec)
    text = getattr(spec, "text", "")
    if text:  # a SweepSpec read from a file
        return design_from_dict(tomllib.loads(text), source=getattr(spec, "source", ""))
    if hasattr(spec, "statepoints"):
        d = {
            "name": spec.name,
            "geometry": spec.geometry,
            "dim": spec.dim,
            "L": list(spec.L),
            "sigma": list(spec.sigma),
            "runs": spec.runs,
            "base_seed": spec.base_seed,
            "params": dict(spec.params),
        }
        return design_from_dict(d)
    raise ParameterError(
        f"spec must be a study file, a SweepSpec, a dict or a Design (got {type(spec).__name__})"
    )


def checked_pilot(pilot, design: Design) -> pd.DataFrame:
    """The pilot run table (a DataFrame of :func:`grainshear.sweep.load_results`) narrowed to the design's
    geometry and dimension; ParameterError when it is not a DataFrame or holds no such runs."""
    if not isinstance(pilot, pd.DataFrame):
        raise ParameterError(
            f"pilot must be a run table (pandas DataFrame from grainshear.sweep.load_results), got "
            f"{type(pilot).__name__}"
        )
    r = pilot
    for col, want in (("geometry", design.geometry), ("dim", design.dim)):
        if col in r.columns:
            r = r[r[col] == want]
    if r.empty or design.observable not in r.columns:
        raise ParameterError(
            f"the pilot holds no {design.geometry} {design.dim}D runs with {design.observable} to plan from"
        )
    return r


def run_cost_for(design: Design, pilot_runs, cost) -> tuple[RunCost | None, list[str]]:
    """The run-cost model of a plan and its notes: ``cost`` if given, else the pilot's measured costs, else the
    engine's model of the design's parameters (CPU seconds a run)."""
    notes = []
    if cost is not None:
        return cost, notes
    if pilot_runs is not None:
        c = MeasuredRunCost(
            pilot_runs, design.observable, design.dim, prepare_fallback=engine_run_cost(design)
        )
        if not c.prepares_measured:
            notes.append(
                "the pilot's runs record no preparation time (merged from run tables): the preparations' cost "
                "is the engine's model's"
            )
        lo, hi = c.L_range
        out = [L for L in design.L if lo > L or hi < L]
        if out:
            notes.append(f"costs at L = {out} are extrapolated from the pilot's L = {lo}-{hi}")
        for col, mine in (("param_finish", design.finish), ("param_dt_factor", design.dt_factor)):
            if col in pilot_runs.columns:
                theirs = set(pilot_runs[col].dropna().unique())
                if theirs and theirs != {mine}:
                    notes.append(
                        f"the pilot ran with {col[6:]} = {sorted(map(str, theirs))}, the design with {mine!r}: "
                        "its measured costs are those of the pilot's settings"
                    )
        return c, notes
    return engine_run_cost(design), notes


def _evaluate(design, truth, cost, draws, seed, workers, target, level, notes, fit=None) -> Plan:
    caps = effective_caps(design, cost)
    notes = list(notes)
    binds = caps[caps["binding"] == "max_steps_shear"]
    if not binds.empty:
        worst = binds.loc[binds["cap"].idxmin()]
        notes.append(
            f"max_steps_shear = {design.max_steps_shear} binds before {design.cap_name} = {design.cap:g} at "
            f"{binds['L'].nunique()} size(s) (L = {sorted(binds['L'].unique())}): runs there are censored at "
            f"{design.observable} ~ {worst['cap']:.3g} (L = {int(worst['L'])}); raise max_steps_shear"
        )
    capmap = {(int(r.L), float(r.sigma)): float(r.cap) for r in caps.itertuples()}
    ds = simulate(design, truth, capmap, draws, seed=seed, workers=workers, fit=fit)
    predicted = ds.summary(target)
    if ds.n_failed:
        notes.append(
            f"{ds.n_failed} of {ds.n} synthetic studies could not be fitted ({'; '.join(ds.reasons[:3])}); "
            "they count as outside any target"
        )
    if ds.n_bound:
        notes.append(f"{ds.n_bound} of {ds.n} fits ended at a bound of fit_critical's search box (kept)")
    table, hours = None, None
    if cost is not None:
        table = cost_table(design, truth, cost, caps)
        hours = float(table["core_hours"].sum())
        far = table[(table["stage"] == "drive") & ((table["sigma"] - truth.sigma_c) / truth.sigma_c > 0.3)]
        if not far.empty:
            notes.append(
                f"{far['sigma'].nunique()} Sigma value(s) lie more than 30 % above Sigma_c, where flowing runs "
                "are longer than the calibrated g says (the small study's censored points): their cost "
                f"({far['core_hours'].sum():.3g} core-hours here) is a lower bound"
            )
    return Plan(
        design=design,
        truth=truth,
        draws=ds,
        predicted=predicted,
        core_hours=hours,
        cost_table=table,
        caps=caps,
        cost_source=getattr(cost, "source", "") if cost is not None else "none",
        target=target,
        level=level,
        notes=tuple(notes),
    )


def plan_study(
    spec,
    target: dict | None = None,
    pilot: pd.DataFrame | None = None,
    draws: int = DEFAULT_DRAWS,
    seed: int = 0,
    *,
    level: float = DEFAULT_LEVEL,
    workers: int = 1,
    cost: RunCost | None = None,
    truth: ScalingTruth | None = None,
    family: dict | None = None,
    budget: float | None = None,
    reference: dict | None = None,
    fit: dict | None = None,
) -> Plan:
    """Predict a study's precision and cost; with ``target``, propose the cheapest design that meets it.

    Parameters
    ----------
    spec : str, os.PathLike, SweepSpec, dict or Design
        The study (a study file; ``runs`` may be a table keyed by L, see :mod:`.design`).
    target : dict, optional
        Half-widths of the bands the fitted values must land in, e.g. ``{"sigma_c": 0.01, "nu": 0.3,
        "beta_over_nu": 0.06}`` (dimensionless, > 0).
    pilot : pandas.DataFrame, optional
        A pilot study's run table (:func:`grainshear.sweep.load_results`): its fit gives the truth and its
        store the per-run costs.
    draws : int, optional
        Synthetic studies per prediction (default 40; each is one ``fit_critical``, 1-4 s).
    seed : int, optional
        Seed of the draws (the prediction is reproducible for a seed).
    level : float, optional
        Probability in (0, 1) with which a proposed design must land every targeted parameter in its band.
    workers : int, optional
        Processes fitting the draws (the numbers do not depend on it).
    cost : RunCost, optional
        A cost source to use instead of the pilot's or the engine's.
    truth : ScalingTruth, optional
        The scaling form to draw from instead of the pilot's or the paper's.
    family : dict, optional
        Restricts the design search (see :func:`.search.propose`).
    budget : float, optional, core-hours
        Instead of a target: propose the most informative design of the family that costs at most this
        (:func:`.search.for_budget`), judged against ``reference``.
    reference : dict, optional
        The precision a budgeted design is judged against (default: the paper's quoted errors of the
        geometry, ``paper-values.toml``).
    fit : dict, optional
        Options of fit_critical for the draws, added to :data:`.simulate.FIT_OPTIONS`.

    Returns
    -------
    Plan

    Raises
    ------
    ParameterError, SweepSpecError
        Bad input, named.
    """
    target = check_target(target)
    if budget is not None:
        if target is not None:
            raise ParameterError("give a target or a budget, not both")
        if isinstance(budget, bool) or not (
            isinstance(budget, (int, float)) and math.isfinite(budget) and budget > 0
        ):
            raise ParameterError(f"budget must be a number of core-hours > 0 (got {budget!r})")
    if not (isinstance(draws, (int, np.integer)) and not isinstance(draws, bool) and draws >= 2):
        raise ParameterError(f"draws must be an integer >= 2 (got {draws!r})")
    if not (0.0 < float(level) < 1.0):
        raise ParameterError(f"level must be in (0, 1) (got {level!r})")
    design = as_design(spec)
    notes = []
    runs = checked_pilot(pilot, design) if pilot is not None else None
    if truth is None:
        if runs is not None:
            truth, n = pilot_truth(runs, design.geometry, design.dim)
            notes += n
        else:
            truth = paper_truth(design.geometry, design.dim)
    notes.insert(0, f"truth: {truth.source}")
    cost, n = run_cost_for(design, runs, cost)
    notes += n
    evaluate = functools.partial(_evaluate, fit=fit)
    plan = evaluate(design, truth, cost, int(draws), int(seed), workers, target, float(level), notes)
    if target is None and budget is None:
        return plan
    if cost is None:
        raise ParameterError(
            f"--{'target' if target is not None else 'budget'} needs costs to compare designs: give a pilot "
            "study (--from DIR) or install a grainshear with the engine's cost model (grainshear.engine.cost)"
        )
    if budget is not None:
        ref = check_target(reference) if reference is not None else paper_errors(design.geometry, design.dim)
        proposal, searched = for_budget(
            design, truth, cost, float(budget), ref, int(draws), int(seed), workers, family, evaluate
        )
        return Plan(**{**plan.__dict__, "proposal": proposal, "searched": searched})

    proposal, searched = propose(
        design, truth, cost, target, float(level), int(draws), int(seed), workers, family, evaluate
    )
    return Plan(**{**plan.__dict__, "proposal": proposal, "searched": searched})
