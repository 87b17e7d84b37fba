"""Input tables of the critical fit: a table of points (L, sigma, y, y_err) or of runs, checked, with Y per point.

Pure: a pandas DataFrame in (or a CSV file of one), a checked point table out. A sweep results directory is read
by :func:`grainshear.sweep.load_results`, whose table is passed here; the analysis never opens a sweep.
Y = <gamma_ms>^-1 is dimensionless; L is in grain diameters D.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .ensemble import VALUE_COLUMNS, check_numeric_columns, clean_runs, ensemble_stats

__all__ = ["load_points"]


def _read_source(source):
    """A DataFrame from a DataFrame or a CSV path (a sweep directory is the caller's to load)."""
    if isinstance(source, pd.DataFrame):
        return source.copy()
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        if os.path.isdir(path):
            raise ParameterError(
                f"{path!r} is a directory: the analysis takes tables, so load a sweep's runs with "
                "grainshear.sweep.load_results(path) and pass that table (the grainshear fit command does this)"
            )
        if os.path.isfile(path):
            try:
                return pd.read_csv(path)
            except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
                raise ParameterError(f"cannot read {path!r} as CSV: {exc}") from exc
        raise ParameterError(f"source {path!r} is neither a file nor a directory")
    raise ParameterError(
        f"source must be a pandas DataFrame or a CSV path (got {type(source).__name__}); for a sweep results "
        "directory pass grainshear.sweep.load_results(path)"
    )


def _list_points(rows, fmt: str, most: int = 8) -> str:
    rows = list(rows)
    text = ", ".join(fmt.format(*r) for r in rows[:most])
    return text + (f", and {len(rows) - most} more" if len(rows) > most else "")


def load_points(
    source, value: str | None = None, min_runs: int | None = None
) -> tuple[pd.DataFrame, pd.DataFrame | None, list[str]]:
    """Read a table of points (L, sigma, y, y_err) or of raw runs, checked, with Y and e_Y per point.

    Parameters
    ----------
    source : pandas.DataFrame, str or os.PathLike
        A table of points with columns ``L``, ``sigma``, ``y`` (= Y, > 0) and ``y_err`` (> 0); or a table of
        runs with columns ``L``, ``sigma``, the observable (``gamma_ms``, ``delta_ms`` or ``gamma``) and
        optionally ``censored``/``status``, reduced by :func:`~grainshear.analysis.ensemble_stats` (a sweep's
        run table: ``grainshear.sweep.load_results(path)``); or a path to a CSV file holding either.
    value : str, optional
        Observable column of a run table.
    min_runs : int, optional
        Points of fewer runs, which the fit's selection leaves out, are not named in the censoring note.

    Returns
    -------
    points : pandas.DataFrame
        Columns ``sigma``, ``L``, ``y``, ``y_err`` (and, for runs, the other :func:`ensemble_stats` columns),
        sorted by (sigma, L).
    runs : pandas.DataFrame or None
        The cleaned runs (columns L, sigma, value, censored) when the source held runs, else None.
    notes : list of str
        Warnings about the input (points dropped because every run was censored, points > 10 % censored).

    Raises
    ------
    ParameterError
        A missing column, NaN, non-positive Y, negative or zero errors, L < 1, fewer than two distinct L or
        Sigma.
    """
    df = _read_source(source)
    notes: list[str] = []
    runs = None
    cols = set(map(str, df.columns))
    if {"y", "y_err"} & cols or not (set(VALUE_COLUMNS) & cols or value in cols):
        missing = [c for c in ("L", "sigma", "y", "y_err") if c not in cols]
        if missing:
            raise ParameterError(
                f"the table is missing column(s) {', '.join(map(repr, missing))}: a table of points needs L, "
                "sigma, y, y_err, and a table of runs needs L, sigma, gamma_ms (or delta_ms) and censored"
            )
        pts = df
        if {"n", "n_censored"} <= cols:
            # a point table written by ensemble_stats: a point whose every run was censored has y = 0 and
            # y_err = inf; drop it with the note a run table gets
            y = pd.to_numeric(pts["y"], errors="coerce")
            e = pd.to_numeric(pts["y_err"], errors="coerce")
            dead = (pts["n_censored"] == pts["n"]) & (y == 0) & np.isinf(e)
            if dead.any():
                where = _list_points(
                    pts.loc[dead, ["sigma", "L"]].itertuples(index=False), "(sigma={:g}, L={})"
                )
                notes.append(
                    f"{int(dead.sum())} point(s) with every run censored dropped: {where}; raise the strain "
                    "cap there"
                )
                pts = pts[~dead]
    else:
        runs, used = clean_runs(df, value)
        pts = ensemble_stats(runs.rename(columns={"value": used}), used)
        dead = ~(pts["y"] > 0) | ~np.isfinite(pts["y_err"])
        if dead.any():
            where = _list_points(pts.loc[dead, ["sigma", "L"]].itertuples(index=False), "(sigma={:g}, L={})")
            notes.append(
                f"{int(dead.sum())} point(s) with every run censored (or every value 0) dropped: "
                f"{where}; raise the strain cap there"
            )
            pts = pts[~dead]
        flag = pts["flag_censored"] & (pts["n"] >= (min_runs or 0))
        if flag.any():
            flagged = pts[flag]
            where = _list_points(
                flagged[["sigma", "L", "censored_fraction"]].itertuples(index=False),
                "(sigma={:g}, L={}: {:.0%})",
            )
            notes.append(f"{len(flagged)} point(s) more than 10% censored (exponential MLE used): {where}")
    check_numeric_columns(pts, ("L", "sigma", "y", "y_err"), "points")
    out = pts.copy()
    for col in ("L", "sigma", "y", "y_err"):
        out[col] = pd.to_numeric(out[col]).astype(float)
    if (out["y_err"] < 0).any():
        raise ParameterError(
            f"column 'y_err' has {int((out['y_err'] < 0).sum())} negative error(s) "
            f"(min {out['y_err'].min():.6g}); errors must be > 0 standard errors of Y"
        )
    if (out["y_err"] == 0).any():
        raise ParameterError(
            f"column 'y_err' has {int((out['y_err'] == 0).sum())} zero error(s); a weighted fit needs "
            "y_err > 0"
        )
    if (out["y"] <= 0).any():
        raise ParameterError(
            f"column 'y' must be > 0 (Y = 1/<gamma_ms>; got min {out['y'].min():.6g}); the fit works in log Y"
        )
    if (out["L"] < 1).any():
        raise ParameterError(f"column 'L' must be >= 1 (got min {out['L'].min():g})")
    if out["L"].nunique() < 2:
        raise ParameterError(
            f"finite-size scaling needs at least two distinct L (got only L = {out['L'].iloc[0]:g})"
        )
    if out["sigma"].nunique() < 2:
        raise ParameterError(
            f"the fit needs at least two distinct sigma (got only sigma = {out['sigma'].iloc[0]:g})"
        )
    out = out.sort_values(["sigma", "L"], kind="stable").reset_index(drop=True)
    return out, runs, notes
