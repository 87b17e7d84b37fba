"""Synthetic studies with a known answer for calibrating the critical fit, and how one fit is scored.

Each :class:`Case` is a design (sizes, Sigma grid, runs per point) and a truth (Sigma_c, nu, beta/nu, and a
correction to scaling b L^(-omega) or none); :func:`draw` makes one run table of it (:func:`.synthetic.
realistic_runs`: exponential runs, no over-dispersed points, no strain cap), :func:`score` says what the fit
of it got right: coverage of each 95 % interval, its width, the reliability flag, whether the correction was
kept, the warnings, and the one consistency rule against published values. ``benchmarks/fit_calibration.py``
runs many draws of each case; a fast test keeps a few honest. Dimensionless (L in D).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .agreement import agreement
from .synthetic import PAPER_2D, PAPER_2D_PUBLISHED, realistic_runs

__all__ = ["CASES", "PAPER_2D_PUBLISHED", "Case", "draw", "published_draw", "score"]

_NAMES = ("sigma_c", "nu", "beta_over_nu")


def _grid(lo: float, hi: float, step: float) -> tuple:
    return tuple(np.round(np.arange(lo, hi + step / 2, step), 5))


@dataclass(frozen=True)
class Case:
    """A synthetic design and its truth. ``sees`` says whether the design can see Sigma_c (then the fit should be
    reliable), ``n_runs`` is one count or one per L."""

    name: str
    what: str
    L: tuple
    sigma: tuple
    n_runs: object = 200
    truth: dict = field(default_factory=lambda: dict(PAPER_2D))
    correction_b: float = 0.0
    correction_omega: float = 1.0
    sees: bool = True


#: the cases of the calibration: several truths, with and without a correction, designs that can and cannot
#: see Sigma_c
CASES = {
    c.name: c
    for c in (
        Case(
            "paper2d",
            "the paper's 2D values, L = 10-40, Sigma = 0.09-0.13 (+-0.02 about Sigma_c), 200 runs",
            (10, 14, 20, 28, 40),
            _grid(0.09, 0.13, 0.005),
        ),
        Case(
            "paper2d_corr",
            "as paper2d with a correction to scaling Y (1 + 2/L)",
            (10, 14, 20, 28, 40),
            _grid(0.09, 0.13, 0.005),
            correction_b=2.0,
        ),
        Case(
            "paper2d_corr6",
            "as paper2d with a strong correction to scaling Y (1 + 6/L) (60 % at L = 10)",
            (10, 14, 20, 28, 40),
            _grid(0.09, 0.13, 0.005),
            correction_b=6.0,
        ),
        Case(
            "wide",
            "the paper's 2D values over a wider range of sizes, L = 5-80 (nine sizes), Sigma = 0.09-0.13, 200 runs",
            (5, 7, 10, 14, 20, 28, 40, 56, 80),
            _grid(0.09, 0.13, 0.005),
        ),
        Case(
            "wide_corr",
            "as wide with a correction to scaling Y (1 + 2/L) (40 % at L = 5)",
            (5, 7, 10, 14, 20, 28, 40, 56, 80),
            _grid(0.09, 0.13, 0.005),
            correction_b=2.0,
        ),
        Case(
            "other_truth",
            "Sigma_c = 0.2, nu = 1.3, beta/nu = 0.9, L = 8-32, Sigma = 0.19-0.21 (the same u range), 200 runs",
            (8, 12, 16, 24, 32),
            _grid(0.19, 0.21, 0.0025),
            truth={"sigma_c": 0.2, "nu": 1.3, "beta_over_nu": 0.9},
        ),
        Case(
            "medium",
            "the paper's 2D values on a medium-like design: L = 7-20, runs 150/100/70/50, Sigma = 0.088-0.132",
            (7, 10, 14, 20),
            _grid(0.088, 0.132, 0.0055),
            n_runs=(150, 100, 70, 50),
        ),
        Case(
            "one_side",
            "cannot see Sigma_c: the Sigma grid 0.12-0.16 lies entirely above it",
            (10, 14, 20, 28, 40),
            _grid(0.12, 0.16, 0.005),
            sees=False,
        ),
        Case(
            "small_L",
            "cannot see Sigma_c: L = 3-5 and Sigma within +-0.01 of it, every size far below the correlation length",
            (3, 4, 5),
            _grid(0.1, 0.12, 0.0025),
            sees=False,
        ),
        Case(
            "few_runs",
            "cannot see Sigma_c well: the paper2d design with 8 runs per point",
            (10, 14, 20, 28, 40),
            _grid(0.09, 0.13, 0.005),
            n_runs=8,
            sees=False,
        ),
        Case(
            "power_large",
            "Sigma_c = 0.12, one paper sigma above the paper's 0.11, on the paper2d design (L = 10-40)",
            (10, 14, 20, 28, 40),
            _grid(0.09, 0.14, 0.005),
            truth={**PAPER_2D, "sigma_c": 0.12},
        ),
        Case(
            "power_medium",
            "Sigma_c = 0.12, one paper sigma above the paper's 0.11, on the medium design",
            (7, 10, 14, 20),
            _grid(0.088, 0.143, 0.0055),
            n_runs=(150, 100, 70, 50),
            truth={**PAPER_2D, "sigma_c": 0.12},
        ),
    )
}


def draw(case: Case, seed: int) -> pd.DataFrame:
    """One run table of ``case`` (exponential runs about the case's Y, no cap, no over-dispersed point)."""
    t = case.truth
    return realistic_runs(
        sigma_c=t["sigma_c"],
        nu=t["nu"],
        beta_over_nu=t["beta_over_nu"],
        L=case.L,
        sigma=np.asarray(case.sigma, dtype=float),
        n_runs=case.n_runs,
        strain_cap=None,
        correction_b=case.correction_b,
        correction_omega=case.correction_omega,
        n_non_exponential=0,
        seed=seed,
    )


def published_draw(seed: int, published: dict = PAPER_2D_PUBLISHED, truth: dict | None = None) -> dict:
    """Published values as a study with the quoted errors would give them: the truth plus a normal draw of
    each error (the null of the consistency rule: both results scatter about one truth)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 29]))
    t = dict(PAPER_2D) if truth is None else truth
    return {n: (t[n] + rng.normal(0.0, published[n][1]), published[n][1]) for n in _NAMES}


def score(fit, case: Case, seed: int) -> dict:
    """What the fit of one draw of ``case`` got right (JSON-ready)."""
    out: dict = {
        "seed": int(seed),
        "reliable": bool(fit.reliable),
        "reliability": fit.reliability[:100],
        "n_warnings": len(fit.warnings),
        "warnings": [w[:60] for w in fit.warnings],
    }
    for n in _NAMES:
        lo, hi = fit.ci95[n]
        v = case.truth[n]
        out[n] = float(getattr(fit, n))
        out[f"{n}_covered"] = bool((lo is None or lo <= v) and (hi is None or v <= hi))
        out[f"{n}_width"] = None if lo is None or hi is None else float(hi - lo)
        op = fit.open_intervals.get(n, [False, False])
        out[f"{n}_open"] = bool(op[0] or op[1])
    c = fit.correction or {}
    out["correction_kept"] = bool(c.get("decision", {}).get("kept"))
    fixed = agreement(fit, PAPER_2D_PUBLISHED)
    scattered = agreement(fit, published_draw(seed))
    out["verdict_at_published"] = fixed.verdict
    out["p_at_published"] = None if fixed.consistent is None else float(fixed.p_value)
    out["verdict_scattered_published"] = scattered.verdict
    out["p_scattered_published"] = None if scattered.consistent is None else float(scattered.p_value)
    out["joint_only"] = bool(
        fixed.consistent is False and all(p["verdict"] != "outside" for p in fixed.parameters.values())
    )
    return out
