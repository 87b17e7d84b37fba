"""The report's input: what one geometry's study gave (:class:`StudyAnalysis`), made from its run table.

:func:`analyse_table` is pure over a run table (the rows :func:`grainshear.sweep.load_results` gives): the
runs with a value of the observable, the per-point statistics (:func:`grainshear.analysis.ensemble_stats`),
the critical fit (:func:`grainshear.analysis.fit_critical`, with a wider window scan when the paper's windows
cannot be fitted), the microstructure fits of Sec. III B, and the counts of runs by status
(:mod:`grainshear.status`: ``prepare_cap`` is counted apart, never as censored).
:mod:`grainshear.study.sweep_input` reads the table and the costs from a sweep directory.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..analysis import DEFAULT_X_MAX
from ..errors import ParameterError
from ..status import CENSORED_STATUSES, VALUE_STATUSES, RunStatus
from .scales import check_geometries

logger = logging.getLogger(__name__)

#: the window scan tried when none of the paper's windows (:data:`DEFAULT_X_MAX`) holds enough points
EXTENDED_X_MAX = (*DEFAULT_X_MAX, 0.5, 1.0)
#: the status values as the run tables store them (plain strings, for ``Series.isin``)
_VALUE = tuple(sorted(str(s) for s in VALUE_STATUSES))
_CENSORED = tuple(sorted(str(s) for s in CENSORED_STATUSES))


@dataclass(frozen=True, eq=False)
class StudyAnalysis:
    """What one geometry's study gave: its runs, the per-point statistics, the critical fit and the
    microstructure fits, with every failure kept as a message.

    Attributes
    ----------
    geometry : "shear3d", "shear2d" or "riverbed".
    spec : SweepSpec, the study.
    table : DataFrame, the study's rows of the sweep's run table (:func:`grainshear.sweep.load_results`,
        pending runs included with status ``RunStatus.PENDING``).
    runs : DataFrame, the runs with a value: columns L, sigma, the observable (gamma_ms or delta_ms),
        censored (bool).
    value : str, the observable's column.
    points : DataFrame or None, :func:`~grainshear.analysis.ensemble_stats` of ``runs``.
    fit : FitResult or None; fit_error : str or None, why there is no fit.
    fit_note : str or None, set when the paper's windows could not be fitted and ``fit`` comes from the
        wider scan :data:`EXTENDED_X_MAX` (outside the paper's method).
    micro : dict name -> SlopeFit / JammingFit or str (the error): "stress_slope" (Eq. 8, grain-grain
        contacts), "stress_slope_boundary" (the boundary-included stress), "fabric_slope", "jamming" (simple
        shear only).
    counts : dict, runs named by the study, finished, ms, censored (:data:`~grainshear.status.CENSORED_STATUSES`:
        strain or step cap), prepare_cap (the Sigma = 0 preparation never reached MS: no value, counted apart,
        not censored), failed, pending, negative (a value below zero: kept in the statistics, see
        :func:`value_runs`).
    negative : DataFrame, those runs (L, sigma, seed, value, status).
    sessions : DataFrame or None, the sweep sessions on the study's directory
        (:func:`~grainshear.study.sweep_input.sweep_sessions`).
    run_core_seconds, prep_core_seconds : float, task time of the runs and of their preparations.
    sweep_wall_seconds : float, wall time of every sweep session on the study's directory.
    errors : tuple of str, the messages of failed runs (first few distinct ones).
    consistency : None, or the consistency of the data with the paper's (Sigma_c, nu, beta/nu) held fixed
        (an object or dict with chi2_per_dof, p_value, inside_joint_95, as the analysis's consistency test
        gives it); None means not computed, and the report says so.
    """

    geometry: str
    spec: object = field(repr=False)
    table: pd.DataFrame = field(repr=False)
    runs: pd.DataFrame = field(repr=False)
    value: str
    points: pd.DataFrame | None = field(repr=False)
    fit: object | None = field(repr=False)
    fit_error: str | None
    micro: dict = field(repr=False)
    counts: dict
    run_core_seconds: float
    prep_core_seconds: float
    sweep_wall_seconds: float
    errors: tuple = ()
    negative: pd.DataFrame = field(default=None, repr=False)
    fit_note: str | None = None
    sessions: pd.DataFrame = field(default=None, repr=False)
    consistency: object = field(default=None, repr=False)
    increments: object = field(default=None, repr=False)

    @property
    def complete(self) -> bool:
        """True when every run of the study has finished (ms, censored or failed)."""
        return self.counts["pending"] == 0

    @property
    def finite_points(self) -> pd.DataFrame | None:
        """``points`` without those whose Y or its error is not finite and positive (every run censored, or
        a single completed run): the points a fit or a collapse can use."""
        if self.points is None:
            return None
        p = self.points
        y, e = p["y"].astype(float), p["y_err"].astype(float)
        return p[np.isfinite(y) & (y > 0) & np.isfinite(e) & (e > 0)].reset_index(drop=True)

    @property
    def censored_fraction(self) -> float:
        """Censored runs over runs with a value (nan when none)."""
        n = self.counts["ms"] + self.counts["censored"]
        return self.counts["censored"] / n if n else math.nan

    @property
    def max_point_censored_fraction(self) -> float:
        """The largest censored fraction of one (Sigma, L) point (nan without points)."""
        if self.points is None or self.points.empty:
            return math.nan
        return float(self.points["censored_fraction"].max())


def value_runs(table: pd.DataFrame, value: str) -> pd.DataFrame:
    """The runs of a run table that carry a value of the observable, as the analysis takes them.

    Parameters
    ----------
    table : run table (:func:`grainshear.sweep.load_results`).
    value : "gamma_ms" or "delta_ms".

    Returns
    -------
    DataFrame with columns L (int), sigma (float), ``value`` (float), censored (bool): the runs whose status
    is one of :data:`VALUE_STATUSES` and whose value is finite (failed, pending and prepare_cap runs have
    none). A run can end with the plate behind where it started (gamma_ms < 0: the packing compacted under p
    and carried the plate back against tau); gamma_ms is the plate's signed displacement over its height, so
    such runs are kept, as the analysis keeps them (``grainshear fit`` on the same table gives the same
    numbers), and counted by :func:`negative_runs`.
    """
    if table.empty or value not in table.columns:
        return pd.DataFrame(
            {
                "L": pd.Series(dtype=int),
                "sigma": pd.Series(dtype=float),
                value: pd.Series(dtype=float),
                "censored": pd.Series(dtype=bool),
            }
        )
    t = table[table["status"].isin(_VALUE)]
    vals = pd.to_numeric(t[value], errors="coerce").to_numpy(dtype=float)
    t = t[np.isfinite(vals)]
    return pd.DataFrame(
        {
            "L": t["L"].astype(int).to_numpy(),
            "sigma": t["sigma"].astype(float).to_numpy(),
            value: t[value].astype(float).to_numpy(),
            "censored": t["censored"].astype(bool).to_numpy(),
        }
    )


def negative_runs(table: pd.DataFrame, value: str) -> pd.DataFrame:
    """The runs with a value below zero (kept in the statistics, see :func:`value_runs`): columns L, sigma,
    seed, ``value``, status."""
    if table.empty or value not in table.columns:
        return pd.DataFrame(columns=["L", "sigma", "seed", value, "status"])
    t = table[table["status"].isin(_VALUE)]
    vals = pd.to_numeric(t[value], errors="coerce").to_numpy(dtype=float)
    return t.loc[np.isfinite(vals) & (vals < 0), ["L", "sigma", "seed", value, "status"]].reset_index(
        drop=True
    )


def run_counts(table: pd.DataFrame, n_named: int) -> dict:
    """The runs of a run table by status (see :attr:`StudyAnalysis.counts`; ``negative`` is added by
    :func:`analyse_table`): prepare_cap is counted apart, never as censored."""
    status = table["status"] if "status" in table else pd.Series(dtype=str)
    ms, cap, failed = RunStatus.MS, RunStatus.PREPARE_CAP, RunStatus.FAILED
    c = {
        "named": int(n_named),
        str(ms): int((status == ms).sum()),
        "censored": int(status.isin(_CENSORED).sum()),
        str(cap): int((status == cap).sum()),
        str(failed): int((status == failed).sum()),
    }
    c["finished"] = c[ms] + c["censored"] + c[cap] + c[failed]
    c[str(RunStatus.PENDING)] = c["named"] - c["finished"]
    return c


def _micro(table: pd.DataFrame, dim: int) -> dict:
    """The microstructure fits of Sec. III B on the MS runs of a simple-shear table."""
    from ..analysis import jamming_fit, ratio_slope

    ms = table[table["status"] == RunStatus.MS]
    if {"sigma_bnd_yx", "sigma_bnd_yy"} <= set(ms.columns):
        # the boundary-included stress, which force balance fixes at -Sigma exactly (a check of the
        # grain-grain stress of Eq. 8, which leaves out the plate and floor contacts)
        ms = ms.assign(
            stress_bnd_ratio_xy=ms["sigma_bnd_yx"].astype(float) / ms["sigma_bnd_yy"].astype(float)
        )
    out: dict[str, object] = {}
    for name, call in (
        ("stress_slope", lambda: ratio_slope(ms, "stress_ratio_xy", dim=dim)),
        ("stress_slope_boundary", lambda: ratio_slope(ms, "stress_bnd_ratio_xy", dim=dim)),
        ("fabric_slope", lambda: ratio_slope(ms, "fabric_ratio_xy", dim=dim)),
        ("jamming", lambda: jamming_fit(ms, dim=dim)),
    ):
        try:
            if ms.empty:
                raise ParameterError("no run ended at an MS packing")
            out[name] = call()
        except (ParameterError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
            out[name] = f"{type(exc).__name__}: {exc}" if not isinstance(exc, ParameterError) else str(exc)
    return out


def _fit(runs, value, x_max, n_bootstrap, seed):
    """(FitResult, None) or (None, why)."""
    from ..analysis import fit_critical

    try:
        return fit_critical(runs, value=value, X_max=x_max, n_bootstrap=int(n_bootstrap), seed=seed), None
    except (ParameterError, ValueError, RuntimeError, np.linalg.LinAlgError, FloatingPointError) as exc:
        return None, str(exc) if isinstance(exc, ParameterError) else f"{type(exc).__name__}: {exc}"


def analyse_table(
    spec,
    table: pd.DataFrame,
    geometry: str,
    *,
    n_bootstrap: int = 200,
    seed: int = 0,
    prep_core_seconds: float = 0.0,
    sweep_wall_seconds: float = 0.0,
) -> StudyAnalysis:
    """Analyse one geometry's run table (pure over the table;
    :func:`~grainshear.study.sweep_input.analyse_study` reads it from a sweep).

    Parameters
    ----------
    spec : SweepSpec, the study (its n_runs counts the pending runs; its dim and geometry pick the views).
    table : run table with the columns of :func:`grainshear.sweep.load_results` that are used: L, sigma,
        seed, status, censored, the observable (gamma_ms or delta_ms), and for simple shear the microstructure
        columns (phi_ms, stress_ratio_xy, fabric_ratio_xy, ...); optionally task_seconds and error.
    geometry : "shear3d", "shear2d" or "riverbed".
    n_bootstrap : int >= 0, bootstrap resamplings of the critical fit.
    seed : int, seed of the bootstrap.
    prep_core_seconds, sweep_wall_seconds : costs to carry into the StudyAnalysis.

    Returns
    -------
    StudyAnalysis.
    """
    from ..analysis import ensemble_stats

    check_geometries([geometry])
    value = "delta_ms" if spec.geometry == "riverbed" else "gamma_ms"
    runs = value_runs(table, value)
    counts = run_counts(table, spec.n_runs)
    negative = negative_runs(table, value)
    counts["negative"] = len(negative)
    points = fit = None
    fit_error = None
    if runs.empty:
        fit_error = "no run has finished with a value yet"
    else:
        try:
            points = ensemble_stats(runs, value)
        except ParameterError as exc:
            fit_error = f"no ensemble statistics: {exc}"
    fit_note = None
    if points is not None:
        fit, fit_error = _fit(runs, value, DEFAULT_X_MAX, n_bootstrap, seed)
        if fit is None:
            # the paper's windows (X < 0.3 about Sigma_c) hold too few points, typically because Sigma_c
            # lands near the edge of a coarse Sigma grid: try wider windows, and say so wherever it is shown
            wide, wide_error = _fit(runs, value, EXTENDED_X_MAX, n_bootstrap, seed)
            if wide is not None:
                fit_note = (
                    f"the paper's windows (X_max = {', '.join(f'{x:g}' for x in DEFAULT_X_MAX)}) could "
                    f"not be fitted ({fit_error}); these values come from the wider scan X_max = "
                    f"{', '.join(f'{x:g}' for x in EXTENDED_X_MAX)}, outside the paper's method"
                )
                fit, fit_error = wide, None
            elif (
                wide_error and wide_error != fit_error
            ):  # the fit's own scan may already hold the wide windows
                fit_error = f"{fit_error}; with X_max up to {EXTENDED_X_MAX[-1]:g}: {wide_error}"
        if fit_error:
            logger.warning("%s: critical fit failed: %s", geometry, fit_error)
    verdict = _consistency(fit if fit is not None else runs, value, geometry) if points is not None else None
    micro = _micro(table, spec.dim) if spec.geometry == "shear" and not table.empty else {}
    errors = ()
    if "error" in table and counts["failed"]:
        msgs = table.loc[table["status"] == RunStatus.FAILED, "error"].dropna().astype(str)
        errors = tuple(dict.fromkeys(msgs))[:5]
    run_s = (
        float(pd.to_numeric(table["task_seconds"], errors="coerce").fillna(0.0).sum())
        if "task_seconds" in table
        else 0.0
    )
    return StudyAnalysis(
        geometry=geometry,
        spec=spec,
        table=table,
        runs=runs,
        value=value,
        points=points,
        fit=fit,
        fit_error=fit_error,
        micro=micro,
        counts=counts,
        run_core_seconds=run_s,
        prep_core_seconds=float(prep_core_seconds),
        sweep_wall_seconds=float(sweep_wall_seconds),
        errors=errors,
        negative=negative,
        fit_note=fit_note,
        consistency=verdict,
    )


def _consistency(fit_or_runs, value: str, geometry: str):
    """The consistency of the data with the paper's (Sigma_c, nu, beta/nu) of ``geometry`` held fixed
    (:func:`grainshear.analysis.consistency`), or None when the test cannot be made (said in the log)."""
    from ..analysis import consistency
    from ..analysis.result import FitResult
    from .paper import PAPER_SECTIONS, paper_values

    section = paper_values().get(PAPER_SECTIONS[geometry], {})
    values = {k: section[k]["value"] for k in ("sigma_c", "nu", "beta_over_nu") if k in section}
    if len(values) < 3:
        return None
    try:
        if isinstance(fit_or_runs, FitResult):
            return consistency(fit_or_runs, values)
        return consistency(fit_or_runs, values, value=value)
    except (ParameterError, ValueError, np.linalg.LinAlgError) as exc:
        logger.warning("%s: no consistency test against the paper: %s", geometry, exc)
        return None


__all__ = [
    "EXTENDED_X_MAX",
    "StudyAnalysis",
    "analyse_table",
    "negative_runs",
    "run_counts",
    "value_runs",
]
