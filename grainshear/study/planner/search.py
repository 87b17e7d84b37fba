"""The design search behind ``grainshear plan --target``: the cheapest design of a small family that lands
every targeted parameter within its band with a stated probability.

The family, around a base study (its geometry, caps and model parameters are kept):

- a Sigma grid of k values evenly spread over X = (Sigma - Sigma_c)/Sigma_c in [-x_below, +x_above] (default
  k = 9 or 13 over |X| <= 0.2, and 9 over -0.3 <= X <= 0.2), dense where the paper's fit windows
  (X_max <= 0.2) need points;
- runs per point n(L) = n0 (L/L_min)^(-a), a = 0, 1 or 2 (at least ``runs_min``);
- the set of L: contiguous runs of the base study's sizes with at least three sizes (dropping its smallest
  and/or largest).

Each shape (grid, a, L set) is simulated on a ladder of n0 (runs per point at its smallest L): from each
simulation the n0 that would meet the band is read off by assuming that the fits' deviations from the truth
shrink like 1/sqrt(n0) about their median, and the next simulation is run there (steps of 2x-16x), until
the band is met (then that last reading, no lower than the previous rung, is the shape's n0) or the spread
stops shrinking (with many runs per point the fit's own model error dominates: the spread of a 2D study at
L = 7-14 does not fall below ~0.01 in Sigma_c). The cheapest shape is then built at its n0 and checked on
fresh draws; if it falls short, n0 is raised by what those draws say and it is checked again (three checks
at most, and the output says if the target is still not met). Search by coordinates: the exponent a on the
first grid and every L, then the grids with the best a, then the sets of L with the best of those.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ...analysis.selection import DEFAULT_MIN_RUNS
from ...errors import ParameterError
from .cost import cost_table, effective_caps

__all__ = ["DEFAULT_FAMILY", "build_design", "propose", "raise_step_cap"]

DEFAULT_FAMILY = {
    "grids": ((9, 0.2, 0.2), (13, 0.2, 0.2), (9, 0.3, 0.2)),
    "a": (0.0, 1.0, 2.0),
    "L_sets": None,  # None: contiguous runs of the base study's L with >= 3 sizes, dropping an end or both
    "n0_ref": 200,
    "runs_min": DEFAULT_MIN_RUNS,  # the fewest runs a point needs to enter the fit
    "search_draws": None,  # None: max(8, draws // 4)
}
#: margin of max_steps_shear over the steps a run needs to reach the value cap at the largest L
STEP_CAP_MARGIN = 1.5
#: the ladder of n0 per shape: at most this many simulations, each step a factor in [MIN_STEP, MAX_STEP]
MAX_LADDER = 5
MIN_STEP, MAX_STEP = 2.0, 16.0
#: most runs per point at the smallest L the search goes to
MAX_N0 = 2e5
#: a spread that shrinks by less than this when the runs grow at least twofold has stopped shrinking (the
#: fit's own model error, not the data's noise, dominates it)
SATURATED = 0.85
#: checks of the chosen design on fresh draws
MAX_CHECKS = 3


def _L_sets(L, every_end: bool = False) -> list:
    """Contiguous runs of the sizes L with >= 3 sizes: starting at the first or second size, ending at the
    last or the one before (``every_end``: at any size)."""
    L = tuple(sorted(L))
    n = len(L)
    out = []
    for i in (0, 1):
        for j in range(n, 2, -1) if every_end else (n, n - 1):
            s = L[i:j]
            if len(s) >= 3 and s not in out:
                out.append(s)
    return out or [L]


def runs_for(L, n0: float, a: float, runs_min: int) -> tuple:
    """n(L) = n0 (L/L_min)^(-a), rounded, at least ``runs_min``."""
    L0 = min(L)
    return tuple(max(int(runs_min), round(n0 * (size / L0) ** (-a))) for size in L)


def sigma_grid(sigma_c: float, k: int, x_below: float, x_above: float) -> tuple:
    """k Sigma values evenly spread over X in [-x_below, x_above] about sigma_c, rounded to 4 decimals."""
    xs = np.linspace(-x_below, x_above, int(k))
    return tuple(sorted({round(float(sigma_c * (1 + x)), 4) for x in xs}))


def raise_step_cap(design, cost):
    """``design`` with ``max_steps_shear`` above what a run needs to reach the value cap at its largest L (with
    a margin of 1.5), when it is not already; unchanged otherwise."""
    Lmax = max(design.L)
    need = max(
        float(np.atleast_1d(cost.drive_steps(Lmax, s, np.array([design.cap]), True))[0]) for s in design.sigma
    )
    want = STEP_CAP_MARGIN * need
    if design.max_steps_shear >= want:
        return design
    digits = math.floor(math.log10(want)) - 1
    value = int(math.ceil(want / 10**digits) * 10**digits)
    return design.with_(params={**design.params, "max_steps_shear": value})


def build_design(base, L, sigma, runs):
    """A design of ``base``'s geometry, name and parameters with these L, Sigma and runs per L (and a
    description that states its runs)."""
    d = base.with_(L=tuple(L), sigma=tuple(sigma), runs=tuple(runs), description="")
    per_L = ", ".join(f"{n} at L = {size}" for size, n in zip(d.L, d.runs))
    desc = (
        f"{d.key}, L = {min(d.L)}-{max(d.L)}, {len(d.sigma)} Sigma in {min(d.sigma):g}-{max(d.sigma):g}, "
        f"runs per point {per_L}: {d.n_runs} runs"
    )
    return d.with_(description=desc)


def _needed_scale(ds, target, level) -> float:
    """The smallest factor k on the runs at which ds's scaled deviations meet the band with P >= level."""

    def p(k):
        return ds.summary(target, scale=1.0 / math.sqrt(k))["p_all_within"]

    lo, hi = math.log(1e-3), math.log(1e4)
    if p(math.exp(hi)) < level:
        return math.inf
    if p(math.exp(lo)) >= level:
        return math.exp(lo)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if p(math.exp(mid)) < level else (lo, mid)
    return math.exp(hi)


def _hours(table, runs_per_L) -> float:
    per = table.assign(runs=table["L"].map(runs_per_L))
    return float((per["runs"] * per["core_seconds_per_run"]).sum() / 3600.0)


def _family(family, draws: int, L, every_end: bool = False):
    """The search family (DEFAULT_FAMILY updated by ``family``, unknown keys refused) and its parts:
    (family, search draws, runs_min, the sets of L, the grids, the exponents)."""
    fam = dict(DEFAULT_FAMILY)
    if family:
        unknown = set(family) - set(fam)
        if unknown:
            raise ParameterError(f"family: unknown key(s) {sorted(unknown)} (allowed: {sorted(fam)})")
        fam.update(family)
    L_sets = [tuple(sorted(s)) for s in (fam["L_sets"] or _L_sets(L, every_end=every_end))]
    return (
        fam,
        int(fam["search_draws"] or max(8, draws // 4)),
        int(fam["runs_min"]),
        L_sets,
        [tuple(g) for g in fam["grids"]],
        [float(a) for a in fam["a"]],
    )


def _sd_vector(plan) -> np.ndarray:
    return np.array([plan.predicted[k]["sd"] for k in ("sigma_c", "nu", "beta_over_nu")])


def propose(base, truth, cost, target, level, draws, seed, workers, family, evaluate):
    """The cheapest design of the family meeting ``target`` with probability ``level`` (see the module
    docstring). Returns (Plan of the proposal, DataFrame of the shapes tried)."""
    fam, n_search, runs_min, L_sets, grids, exps = _family(family, draws, base.L)
    rows, cache = [], {}
    counter = iter(range(10**6))

    def make(Ls, grid, a, n0):
        sig = sigma_grid(truth.sigma_c, *grid)
        return raise_step_cap(build_design(base, Ls, sig, runs_for(Ls, n0, a, runs_min)), cost)

    def required_n0(Ls, grid, a):
        """The n0 at which the shape meets the band: simulations on a ladder of n0, each step sized by the
        1/sqrt(n) law read off the last one, interpolated by it once the level is passed."""
        n0, prev, sims = float(fam["n0_ref"]), None, 0
        last = None
        for _ in range(MAX_LADDER):
            d = make(Ls, grid, a, n0)
            ref = evaluate(d, truth, cost, n_search, seed + 1000 * next(counter), workers, target, level, [])
            sims += 1
            last = ref
            k = _needed_scale(ref.draws, target, level)
            if ref.predicted["p_all_within"] >= level:
                lo = prev[0] / n0 if prev is not None else 1.0 / MAX_STEP
                return n0 * min(1.0, max(k, lo)), ref, sims, "met"
            if prev is not None and np.all(_sd_vector(ref) > SATURATED * _sd_vector(prev[1])):
                return math.inf, ref, sims, "the spread stopped shrinking with more runs"
            prev = (n0, ref)
            # k is inf when the median's offset alone misses the band: with few runs that offset is the
            # fits' small-sample bias (fits at the box edges), which more runs remove, so step up anyway
            n0 *= min(max(k, MIN_STEP), MAX_STEP)
            if n0 > MAX_N0:
                break
        return math.inf, last, sims, f"not met below {MAX_N0:g} runs per point at the smallest L"

    def try_shape(Ls, grid, a):
        key = (Ls, grid, a)
        if key in cache:
            return cache[key]
        n0, ref, sims, why = required_n0(Ls, grid, a)
        if math.isfinite(n0):
            runs = runs_for(Ls, n0, a, runs_min)
            hours = _hours(ref.cost_table, dict(zip(Ls, runs)))
        else:
            runs, hours = None, math.inf
        rec = {
            "L": list(Ls),
            "grid": f"{grid[0]} Sigma over X in [-{grid[1]:g}, {grid[2]:g}]",
            "a": a,
            "simulations": sims,
            "n0": n0,
            "runs": None if runs is None else list(runs),
            "core_hours": hours,
            "outcome": why,
        }
        rows.append(rec)
        cache[key] = (rec, (Ls, grid, a))
        return cache[key]

    # coordinates: the runs' fall with L, then the grid, then the set of L
    full = max(L_sets, key=len)
    best = min((try_shape(full, grids[0], a) for a in exps), key=lambda r: r[0]["core_hours"])
    for g in grids[1:]:
        cand = try_shape(full, g, best[1][2])
        if cand[0]["core_hours"] < best[0]["core_hours"]:
            best = cand
    for Ls in L_sets:
        cand = try_shape(Ls, best[1][1], best[1][2])
        if cand[0]["core_hours"] < best[0]["core_hours"]:
            best = cand
    searched = pd.DataFrame(rows)
    rec, (Ls, grid, a) = best
    if not math.isfinite(rec["n0"]):
        raise ParameterError(
            f"no design of the family meets the target {target} with probability {level:g} "
            f"({'; '.join(sorted(set(searched['outcome'])))}); widen the target or add larger L"
        )
    notes = [
        (
            f"searched {len(rows)} designs ({n_search} draws per simulation); chosen: L = {list(Ls)}, "
            f"{grid[0]} Sigma over X in [-{grid[1]:g}, {grid[2]:g}] about Sigma_c = {truth.sigma_c:g}, runs "
            f"falling as L^-{a:g}"
        )
    ]
    n0 = float(rec["n0"])
    plan = None
    for attempt in range(MAX_CHECKS):
        cand = make(Ls, grid, a, n0)
        plan = evaluate(cand, truth, cost, draws, seed + 7919 + attempt, workers, target, level, notes)
        p = plan.predicted["p_all_within"]
        # the binomial error of p over the draws: accept what is within one standard error of the level
        se = math.sqrt(max(level * (1 - level), 1e-4) / plan.draws.n)
        if p >= level - se:
            break
        k = _needed_scale(plan.draws, target, level)
        if not math.isfinite(k) or attempt == MAX_CHECKS - 1:
            notes = [*notes, f"check {attempt + 1}: P = {p:.2f} < {level:g} on {plan.draws.n} fresh draws"]
            break
        n0 *= min(max(k, 1.25), MAX_STEP)
        notes = [
            *notes,
            f"check {attempt + 1}: P = {p:.2f} < {level:g} on {plan.draws.n} fresh draws; runs raised",
        ]
    met = plan.predicted["p_all_within"] >= level - math.sqrt(max(level * (1 - level), 1e-4) / plan.draws.n)
    checked = (
        f"checked on {plan.draws.n} fresh draws: every targeted parameter within its band in "
        f"{100 * plan.predicted['p_all_within']:.0f} % of them (level {100 * level:.0f} %)"
    )
    if not met:
        checked += "; THE TARGET IS NOT MET at this level: more runs did not get there"
    final_notes = [*plan.notes, checked]
    return type(plan)(**{**plan.__dict__, "notes": tuple(final_notes)}), searched


def _n0_for_budget(table, Ls, a, runs_min, budget) -> float:
    """The n0 whose design costs ``budget`` core-hours (cost is linear in the runs between the clamps)."""
    lo, hi = 1.0, 1e7
    if _hours(table, dict(zip(Ls, runs_for(Ls, lo, a, runs_min)))) > budget:
        return math.nan
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (
            (mid, hi) if _hours(table, dict(zip(Ls, runs_for(Ls, mid, a, runs_min)))) <= budget else (lo, mid)
        )
    return lo


def score(predicted: dict, reference: dict) -> float:
    """How far a design is from the reference precision: the largest sd68/reference over the parameters,
    divided by the fraction of draws that gave a fit (smaller is better; 1 = the reference reached)."""
    worst = max(predicted[k]["sd68"] / reference[k] for k in reference)
    return worst / max(predicted["p_fitted"], 1e-3) if math.isfinite(worst) else math.inf


def for_budget(base, truth, cost, budget, reference, draws, seed, workers, family, evaluate):
    """The most informative design of the family that costs at most ``budget`` core-hours.

    Every shape of the family (as in :func:`propose`, but the sets of L may end at any size) is built with
    the n0 that spends the budget and simulated once; the shape whose worst parameter is closest to the
    ``reference`` precision (the smallest :func:`score`) is then simulated on ``draws`` fresh draws. Search
    by coordinates: the set of L first (runs falling as L^-1, the first grid), then the exponent, then the
    grid. Returns (Plan, DataFrame of the shapes tried).
    """
    if not (isinstance(budget, (int, float)) and math.isfinite(budget) and budget > 0):
        raise ParameterError(f"budget must be a number of core-hours > 0 (got {budget!r})")
    fam, n_search, runs_min, L_sets, grids, exps = _family(family, draws, base.L, every_end=True)
    rows, cache = [], {}
    counter = iter(range(10**6))

    def try_shape(Ls, grid, a):
        key = (Ls, grid, a)
        if key in cache:
            return cache[key]
        sig = sigma_grid(truth.sigma_c, *grid)
        d = raise_step_cap(build_design(base, Ls, sig, runs_for(Ls, fam["n0_ref"], a, runs_min)), cost)
        n0 = _n0_for_budget(cost_table(d, truth, cost, effective_caps(d, cost)), Ls, a, runs_min, budget)
        rec = {"L": list(Ls), "grid": f"{grid[0]} Sigma over X in [-{grid[1]:g}, {grid[2]:g}]", "a": a}
        if not math.isfinite(n0):
            rec.update({"n0": n0, "runs": None, "core_hours": math.inf, "score": math.inf})
            rows.append(rec)
            cache[key] = (rec, key, None)
            return cache[key]
        d = raise_step_cap(build_design(base, Ls, sig, runs_for(Ls, n0, a, runs_min)), cost)
        ref = evaluate(d, truth, cost, n_search, seed + 1000 * next(counter), workers, None, 0.5, [])
        rec.update(
            {
                "n0": n0,
                "runs": list(d.runs),
                "core_hours": ref.core_hours,
                "score": score(ref.predicted, reference),
                **{f"sd68_{k}": ref.predicted[k]["sd68"] for k in reference},
                "p_fitted": ref.predicted["p_fitted"],
            }
        )
        rows.append(rec)
        cache[key] = (rec, key, d)
        return cache[key]

    # coordinates: the set of L (runs falling as L^-1 on the first grid), then the exponent, then the grid
    a0 = 1.0 if 1.0 in exps else exps[0]
    best = min((try_shape(Ls, grids[0], a0) for Ls in L_sets), key=lambda r: r[0]["score"])
    for a in exps:
        cand = try_shape(best[1][0], grids[0], a)
        if cand[0]["score"] < best[0]["score"]:
            best = cand
    for g in grids[1:]:
        cand = try_shape(best[1][0], g, best[1][2])
        if cand[0]["score"] < best[0]["score"]:
            best = cand
    searched = pd.DataFrame(rows)
    rec, (Ls, grid, a), d = best
    if d is None:
        raise ParameterError(
            f"no design of the family fits in {budget:g} core-hours with {runs_min} runs per point"
        )
    chosen = (
        f"searched {len(rows)} designs within {budget:g} core-hours ({n_search} draws each); chosen: L = "
        f"{list(Ls)}, {grid[0]} Sigma over X in [-{grid[1]:g}, {grid[2]:g}] about Sigma_c = {truth.sigma_c:g}, "
        f"runs falling as L^-{a:g} (the smallest worst sd68/reference, {rec['score']:.2g} in the search)"
    )
    notes = [chosen]
    plan = evaluate(d, truth, cost, draws, seed + 7919, workers, None, 0.5, notes)
    return plan, searched
