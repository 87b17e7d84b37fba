"""Ensemble statistics of the strain to the next mechanically stable packing, per (Sigma, L).

A run that reaches the strain cap before finding an MS packing is a *censored* observation of gamma_ms: its
recorded value is a lower bound. The tables here use every run, censored or not, and never drop them; the
estimators of one ensemble they call are :mod:`.censored`'s.

All quantities are dimensionless (strains; the riverbed's delta_ms is in units of D, and its inverse in 1/D).

References
----------
Clark, Thompson, Shattuck, Ouellette, O'Hern, "Critical scaling near the yielding transition in granular
media", Phys. Rev. E 97, 062901 (2018), Sec. III A (P(gamma_ms) ~ <gamma_ms>^-1 exp(-gamma_ms/<gamma_ms>)).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import ParameterError
from ..status import CENSORED_STATUSES, VALUE_STATUSES, RunStatus
from .censored import censored_mean, km_restricted_mean

__all__ = ["VALUE_COLUMNS", "check_numeric_columns", "clean_runs", "ensemble_stats"]

#: run-table columns recognised as the per-run observable, in the order they are looked for
VALUE_COLUMNS = ("gamma_ms", "delta_ms", "gamma")

#: fraction of censored runs above which a point is flagged (spec, Analysis section)
CENSORED_FLAG_FRACTION = 0.10


#: Statuses of runs that carry an observation of the order parameter (measured, or censored by a cap): the
#: values of :data:`grainshear.status.VALUE_STATUSES`, in the order of :class:`~grainshear.status.RunStatus`.
RESULT_STATUSES = tuple(str(s) for s in RunStatus if s in VALUE_STATUSES)


def _value_column(runs: pd.DataFrame, value: str | None) -> str:
    if value is not None:
        if value not in runs.columns:
            raise ParameterError(
                f"value column {value!r} is not in the run table "
                f"(columns: {', '.join(map(str, runs.columns))})"
            )
        return value
    for name in VALUE_COLUMNS:
        if name in runs.columns:
            return name
    raise ParameterError(
        "the run table has no observable column: expected one of "
        f"{', '.join(VALUE_COLUMNS)} (columns: {', '.join(map(str, runs.columns))}); pass value=NAME"
    )


def check_numeric_columns(table, columns, rows: str, kinds: str = "NaN, infinite or non-numeric") -> None:
    """Refuse a table whose ``columns`` hold anything but finite numbers: a ParameterError names the first
    such column, how many ``kinds`` values it has and the first one's row (``rows``: "runs", "points")."""
    for col in columns:
        bad = ~np.isfinite(pd.to_numeric(table[col], errors="coerce").to_numpy(dtype=float))
        if bad.any():
            raise ParameterError(
                f"column {col!r} has {int(bad.sum())} {kinds} value(s) (first at row "
                f"{table.index[np.argmax(bad)]!r}); remove or fix those {rows}"
            )


def clean_runs(
    runs: pd.DataFrame,
    value: str | None = None,
    *,
    censored: str = "censored",
    status_ok: tuple[str, ...] = RESULT_STATUSES,
) -> tuple[pd.DataFrame, str]:
    """Check a run table and return it with the columns L, sigma, the value column and a bool censored column.

    Parameters
    ----------
    runs : pandas.DataFrame
        One row per run with columns ``L``, ``sigma``, the observable (``value``, or the first of
        :data:`VALUE_COLUMNS` present) and optionally ``censored`` and ``status``.
    value : str, optional
        Name of the observable column (``"gamma_ms"``, ``"delta_ms"``, ...).
    censored : str, optional
        Name of the censoring-flag column. A missing column means no run was censored.
    status_ok : tuple of str, optional
        When a ``status`` column exists (sweep tables, :class:`grainshear.status.RunStatus` values), only rows
        with one of these statuses (default :data:`RESULT_STATUSES`: "ms", "strain_cap", "step_cap") are runs
        with a result; a "prepare_cap" row never reached the driven stage and is no observation of the strain;
        "failed" and "pending" rows carry no value; all of these are removed. A row whose status is censored
        (:data:`grainshear.status.CENSORED_STATUSES`: "strain_cap", "step_cap") counts as censored whatever its
        ``censored`` column says. A table without a ``status`` column is taken as it is.

    Returns
    -------
    runs : pandas.DataFrame
        Columns ``L`` (int), ``sigma`` (float), ``value`` (float), ``censored`` (bool), in input order.
    value : str
        The observable column that was used.

    Raises
    ------
    ParameterError
        A missing column, NaN in L/sigma/value, L < 1, a status outside
        :class:`~grainshear.status.RunStatus`, or no runs left.
    """
    if not isinstance(runs, pd.DataFrame):
        raise ParameterError(f"runs must be a pandas DataFrame (got {type(runs).__name__})")
    value = _value_column(runs, value)
    missing = [col for col in ("L", "sigma") if col not in runs.columns]
    if missing:
        raise ParameterError(
            f"the run table is missing column(s) {', '.join(map(repr, missing))}; it needs L, sigma, {value}"
            " and optionally censored"
        )
    df = runs
    if "status" in df.columns:
        status = df["status"].astype(str)
        known = {str(s) for s in RunStatus}
        unknown = sorted(set(status) - known)
        if unknown:
            raise ParameterError(
                f"column 'status' has unknown value(s) {', '.join(map(repr, unknown[:5]))}; run statuses are "
                f"{', '.join(sorted(known))} (grainshear.status.RunStatus)"
            )
        df = df[status.isin(status_ok)]
    if len(df) == 0:
        raise ParameterError(
            f"the run table has no runs with a result (statuses accepted: {', '.join(status_ok)})"
        )
    check_numeric_columns(df, ("L", "sigma", value), "runs", kinds="NaN or non-numeric")
    if censored in df.columns:
        cflag = df[censored]
        if cflag.isna().any():
            raise ParameterError(f"column {censored!r} has {int(cflag.isna().sum())} missing value(s)")
        cflag = cflag.to_numpy()
        if cflag.dtype != bool:
            ok = np.isin(cflag, (0, 1, True, False))
            if not np.all(ok):
                raise ParameterError(f"column {censored!r} must be boolean (got e.g. {cflag[~ok][0]!r})")
        cflag = cflag.astype(bool)
    else:
        cflag = np.zeros(len(df), dtype=bool)
    if "status" in df.columns:
        cflag = cflag | df["status"].astype(str).isin({str(s) for s in CENSORED_STATUSES}).to_numpy()
    L = df["L"].to_numpy(dtype=float)
    if np.any(L < 1) or np.any(np.round(L) != L):
        bad = L[(L < 1) | (np.round(L) != L)][0]
        raise ParameterError(f"L must be a positive integer box edge (got {bad})")
    # a value may be below zero: gamma_ms is the plate's signed displacement over its height (the paper's
    # definition), and a run can end behind its start (see docs/model.md); it is kept, as every layer keeps it
    vals = df[value].to_numpy(dtype=float)
    out = pd.DataFrame(
        {"L": L.astype(int), "sigma": df["sigma"].to_numpy(dtype=float), "value": vals, "censored": cflag}
    )
    return out, value


def ensemble_stats(
    runs: pd.DataFrame,
    value: str | None = None,
    *,
    censored: str = "censored",
    status_ok: tuple[str, ...] = RESULT_STATUSES,
    flag_fraction: float = CENSORED_FLAG_FRACTION,
) -> pd.DataFrame:
    """Per-(Sigma, L) ensemble statistics of gamma_ms (or delta_ms) from a table of runs.

    Parameters
    ----------
    runs : pandas.DataFrame
        One row per run: ``L`` (int box edge, in D), ``sigma`` (Sigma = tau/p, dimensionless), the observable
        (``value``; by default the first of ``gamma_ms``, ``delta_ms``, ``gamma`` present) and optionally
        ``censored`` (bool) and ``status`` (see :func:`clean_runs`).
    value : str, optional
        Name of the observable column.
    censored : str, optional
        Name of the censoring-flag column.
    status_ok : tuple of str, optional
        Statuses of rows that carry a result, when a ``status`` column exists.
    flag_fraction : float, optional
        Points with a censored fraction above this are flagged (default 0.10, the spec's threshold).

    Returns
    -------
    pandas.DataFrame
        One row per (sigma, L), sorted, with columns

        - ``sigma``, ``L``
        - ``n``, ``n_completed``, ``n_censored``, ``censored_fraction``, ``flag_censored`` (bool)
        - ``method``: ``"sample"`` or ``"exponential_mle"`` (see :func:`censored_mean`)
        - ``mean``, ``mean_err``: <gamma_ms> and its standard error
        - ``y``, ``y_err``: Y = 1/<gamma_ms> and e_Y = mean_err / mean^2 (0 and inf if every run is censored)
        - ``km_mean``, ``km_mean_err``, ``km_tau``: Kaplan-Meier restricted mean up to ``km_tau``
        - ``exp_restricted_mean``: mean (1 - exp(-km_tau/mean)), what the exponential model predicts for
          ``km_mean``; the two agree within ``km_mean_err`` when the exponential model holds.

    Raises
    ------
    ParameterError
        See :func:`clean_runs`; also ``flag_fraction`` outside [0, 1].

    Notes
    -----
    Y = <gamma_ms>^-1 is the paper's measure of the number density of MS packings (Sec. III A).

    Examples
    --------
    >>> runs = pd.DataFrame({"L": [10, 10, 10], "sigma": 0.1, "gamma_ms": [0.2, 0.4, 0.6]})
    >>> ensemble_stats(runs)[["n", "mean", "y"]].round(3).to_dict("records")
    [{'n': 3, 'mean': 0.4, 'y': 2.5}]
    """
    if not 0.0 <= float(flag_fraction) <= 1.0:
        raise ParameterError(f"flag_fraction must be in [0, 1] (got {flag_fraction})")
    df, _ = clean_runs(runs, value, censored=censored, status_ok=status_ok)
    rows = []
    for (sigma, L), grp in df.groupby(["sigma", "L"], sort=True):
        t = grp["value"].to_numpy()
        c = grp["censored"].to_numpy()
        mean, mean_err, method = censored_mean(t, c)
        n_c = int(c.sum())
        if np.isfinite(mean) and mean > 0:
            y, y_err = 1.0 / mean, mean_err / mean**2
        elif np.isinf(mean):
            y, y_err = 0.0, float("inf")
        else:  # every value 0: Y is infinite, nothing to fit
            y, y_err = float("inf"), float("nan")
        # the Kaplan-Meier diagnostic of the exponential model lives on gamma_ms >= 0: it sees max(value, 0)
        t_pos = np.maximum(t, 0.0)
        rmst, rmst_err, tau = km_restricted_mean(t_pos, c) if t_pos.max() > 0 else (0.0, 0.0, 0.0)
        exp_rmst = mean * -np.expm1(-tau / mean) if np.isfinite(mean) and mean > 0 else tau
        rows.append(
            {
                "sigma": float(sigma),
                "L": int(L),
                "n": int(t.size),
                "n_completed": int(t.size - n_c),
                "n_censored": n_c,
                "censored_fraction": n_c / t.size,
                "flag_censored": bool(n_c / t.size > flag_fraction),
                "method": method,
                "mean": mean,
                "mean_err": mean_err,
                "y": y,
                "y_err": y_err,
                "km_mean": rmst,
                "km_mean_err": rmst_err,
                "km_tau": tau,
                "exp_restricted_mean": float(exp_rmst),
            }
        )
    return pd.DataFrame(rows)
