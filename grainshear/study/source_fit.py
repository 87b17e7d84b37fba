"""The critical fit of a source as ``grainshear fit`` makes it: :func:`fit_source` and its :class:`SourceFit`.

A source is a CSV of runs or points, a sweep results directory (its run table read with
:func:`grainshear.sweep.load_results`), or a ``grainshear reproduce`` output directory (``sweeps/<geometry>/``
or a committed results directory's ``runs/<geometry>.csv.gz``), each of whose geometries is fitted in turn
with the report's defaults (delta_ms for the riverbed). Published values, when given, are compared with the
fit by the one consistency rule (:func:`grainshear.analysis.agreement`) and tested at fixed values
(:func:`grainshear.analysis.consistency`); data that cannot be fitted are still tested at those values.

It sits in the study layer: it reads a sweep directory (the sweep layer) and the paper's values
(:mod:`.paper`). Every quantity is dimensionless (Sigma = tau/p, nu, beta/nu; L in D).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from ..analysis import FitOptions, FitResult, consistency, fit_critical
from ..analysis.agreement import Agreement, agreement
from ..analysis.consistency import PARAMETERS, Consistency, check_values, split_assignments
from ..errors import ParameterError
from .paper import PAPER_SECTIONS, paper_values
from .scales import GEOMETRIES

__all__ = [
    "SourceFit",
    "TableFit",
    "fit_source",
    "geometry_sources",
    "parse_published",
    "read_source",
]

#: the message of the fit that finds no window to fit (the one failure the comparison survives)
NO_WINDOW = "no window has enough points"


@dataclass(frozen=True)
class TableFit:
    """The fit of one table of a source, and its comparison with published values.

    Attributes
    ----------
    source : str
        The table's file or sweep directory.
    geometry : str or None
        Its geometry in a reproduce directory (shear3d, shear2d, riverbed); None for a source of one table.
    fit : FitResult or None
        The critical fit (None: it could not be made, see ``fit_error``).
    fit_error : str or None
        Why no window could be fitted (None when fitted).
    compare : Consistency or None
        The goodness of fit at the published values held fixed (None: no values given).
    agreement : Agreement or None
        The verdict of the one consistency rule on the fit and the published values (None: no values given,
        or no fit).
    """

    source: str
    geometry: str | None
    fit: FitResult | None
    fit_error: str | None = None
    compare: Consistency | None = None
    agreement: Agreement | None = None

    def to_dict(self) -> dict:
        """The JSON of ``grainshear fit``: the fit's, with ``agreement`` and ``compare`` when values were given;
        ``fit_error`` (and ``compare``) when the data could not be fitted."""
        if self.fit is None:
            out: dict = {"fit_error": self.fit_error}
            if self.compare is not None:
                out["compare"] = self.compare.to_dict()
            return out
        out = self.fit.to_dict()
        if self.agreement is not None:
            out["agreement"] = self.agreement.to_dict()
        if self.compare is not None:
            out["compare"] = self.compare.to_dict()
        return out


@dataclass(frozen=True)
class SourceFit:
    """The fits of a source: one table, or each geometry of a reproduce directory in the report's order.

    Attributes
    ----------
    source : str
        The source as given.
    tables : tuple of TableFit
        One per table fitted.
    per_geometry : bool
        Whether the source is a reproduce directory (its tables keyed by geometry in :meth:`to_dict`).
    """

    source: str
    tables: tuple[TableFit, ...]
    per_geometry: bool = False

    def __getitem__(self, geometry: str) -> TableFit:
        for t in self.tables:
            if t.geometry == geometry:
                return t
        raise KeyError(geometry)

    def to_dict(self) -> dict:
        """What ``grainshear fit --json`` prints: the one table's dict, or ``{geometry: dict}``."""
        if self.per_geometry:
            return {t.geometry: t.to_dict() for t in self.tables}
        return self.tables[0].to_dict()


def read_source(source: str):
    """The table to fit: a sweep results directory's run table (:func:`grainshear.sweep.load_results`), or the
    CSV path itself (read and checked by the analysis)."""
    if os.path.isdir(source):
        from ..sweep import load_results  # the sweep (and Dask) loaded only for a directory

        return load_results(source)
    return source


def geometry_sources(source: str) -> dict:
    """``{geometry: source}`` of a ``grainshear reproduce`` output directory (``sweeps/<geometry>/``) or a
    committed results directory (``runs/<geometry>.csv.gz`` or ``.csv``); empty for anything else."""
    if not os.path.isdir(source):
        return {}
    out = {}
    for g in GEOMETRIES:
        sweep = os.path.join(source, "sweeps", g)
        tables = [os.path.join(source, "runs", f"{g}.csv{ext}") for ext in (".gz", "")]
        if os.path.isdir(sweep):
            out[g] = sweep
        else:
            found = [t for t in tables if os.path.isfile(t)]
            if found:
                out[g] = found[0]
    return out


def parse_published(text: str, geometry: str | None = None) -> dict:
    """``"sigma_c=0.11+-0.01,..."`` (errors optional) or ``"paper"`` / ``"paper:GEOMETRY"`` (the paper's values
    of the one paper-values table) as ``{name: (value, err)}``; a ParameterError names what is wrong (in the
    words of ``grainshear fit --compare``)."""
    text = str(text).strip()
    if text == "paper" or text.startswith("paper:"):
        g = text.partition(":")[2] or geometry
        if g not in PAPER_SECTIONS:
            raise ParameterError(
                f"--compare {text}: name the geometry, one of {', '.join(PAPER_SECTIONS)} (e.g. paper:shear2d)"
            )
        sec = paper_values()[PAPER_SECTIONS[g]]
        return {n: (float(sec[n]["value"]), float(sec[n]["err"])) for n in PARAMETERS}
    out: dict = {}
    errs: dict = {}
    for item, name, val in split_assignments(text):
        if val is None:
            raise ParameterError(
                f"--compare: {item!r} is not NAME=VALUE (NAME one of {', '.join(PARAMETERS)})"
            )
        if name not in PARAMETERS:
            raise ParameterError(
                f"--compare: unknown parameter {name!r}; the names are {', '.join(PARAMETERS)}"
            )
        val, _, err = val.partition("+-")
        try:
            v = float(val)
            e = float(err) if err.strip() else 0.0
        except ValueError as exc:
            raise ParameterError(f"--compare: {name} must be a number (got {val.strip()!r})") from exc
        if not math.isfinite(v):
            raise ParameterError(f"--compare: {name} must be finite (got {val.strip()!r})")
        if not (math.isfinite(e) and e >= 0):
            raise ParameterError(f"--compare: the error of {name} must be >= 0 (got {err.strip()!r})")
        if name in out:
            raise ParameterError(f"--compare: {name} given twice")
        out[name] = v
        errs[name] = e
    missing = [p for p in PARAMETERS if p not in out]
    if missing:
        raise ParameterError(f"--compare: missing {', '.join(missing)} (give all of {', '.join(PARAMETERS)})")
    try:
        vals = check_values(out)
    except ParameterError as exc:
        raise ParameterError(f"--compare: {exc}") from None
    return {n: (vals[n], errs[n]) for n in PARAMETERS}


def _published(compare, geometry: str | None) -> dict:
    """``{name: (value, err)}`` from ``--compare``'s text or a mapping of values or (value, err) pairs."""
    if isinstance(compare, str):
        return parse_published(compare, geometry)
    try:
        pairs = {
            n: compare[n] if isinstance(compare[n], tuple | list) else (compare[n], 0.0) for n in PARAMETERS
        }
    except (KeyError, TypeError) as exc:
        raise ParameterError(f"compare needs {', '.join(PARAMETERS)} (got {compare!r})") from exc
    vals = check_values({n: v for n, (v, _) in pairs.items()})
    errs = {n: float(e) for n, (_, e) in pairs.items()}
    if not all(math.isfinite(e) and e >= 0 for e in errs.values()):
        raise ParameterError(f"compare: every error must be finite and >= 0 (got {errs})")
    return {n: (vals[n], errs[n]) for n in PARAMETERS}


def _has_geometry(table) -> bool:
    return hasattr(table, "columns") and "geometry" in table.columns and len(table) > 0


def _value_of(table, geometry: str | None, value: str | None) -> str | None:
    """The observable the report fits: delta_ms for the riverbed, gamma_ms for simple shear."""
    if value is not None:
        return value
    g = geometry
    if g is None and _has_geometry(table):
        g = "riverbed" if str(table["geometry"].iloc[0]) == "riverbed" else None
    return "delta_ms" if g == "riverbed" else None


def _published_geometry(table, geometry: str | None) -> str | None:
    """The geometry whose paper values ``--compare paper`` means: the directory's, or the run table's."""
    if geometry is None and _has_geometry(table):
        first = table.iloc[0]
        return "riverbed" if first["geometry"] == "riverbed" else f"shear{int(first.get('dim', 2))}d"
    return geometry


def _fit_table(source: str, geometry: str | None, options: FitOptions, compare) -> TableFit:
    """Fit one table (see :func:`fit_source`)."""
    table = read_source(source)
    o = options.replace(value=_value_of(table, geometry, options.value))
    published = None if compare is None else _published(compare, _published_geometry(table, geometry))
    values = None if published is None else {k: v for k, (v, _) in published.items()}
    try:
        result = fit_critical(table, o)
    except ParameterError as exc:
        if NO_WINDOW not in str(exc) or (values is None and geometry is None):
            raise
        if values is None:  # one geometry of a directory that cannot be fitted: the others go on
            return TableFit(source, geometry, None, fit_error=str(exc))
        # the data cannot be fitted, but the values can still be tested against them (no joint region)
        verdict = consistency(
            table,
            values,
            L_min=None if o.L_min is None else min(o.L_min),
            value=o.value,
            select=o.select,
            min_runs=o.min_runs,
        )
        return TableFit(source, geometry, None, fit_error=str(exc), compare=verdict)
    verdict = None if values is None else consistency(result, values)
    agree = None if published is None else agreement(result, published)
    return TableFit(source, geometry, result, compare=verdict, agreement=agree)


def fit_source(source, options: FitOptions | None = None, compare=None, **changes) -> SourceFit:
    """Fit Sigma_c, nu and beta/nu to <gamma_ms>^-1 (App. B) of a source, as ``grainshear fit`` does.

    Parameters
    ----------
    source : str or os.PathLike
        A CSV of runs (L, sigma, gamma_ms or delta_ms, censored) or of points (L, sigma, y, y_err), a sweep
        results directory, or a ``grainshear reproduce`` output directory (each geometry fitted in turn).
    options : FitOptions, optional
        The fit's options (default ``FitOptions()``, the report's). ``value`` None fits delta_ms of a
        riverbed table and gamma_ms otherwise.
    compare : str or dict, optional
        Published values of the dimensionless Sigma_c, nu and beta/nu: ``--compare``'s text
        (``"sigma_c=0.11+-0.01,nu=1.84+-0.3,beta_over_nu=0.57+-0.06"``, ``"paper"``: the paper's values of the
        table's geometry, or ``"paper:shear2d"``), or ``{name: value}`` / ``{name: (value, err)}``.
    **changes
        Options by name, applied to ``options`` (e.g. ``n_bootstrap=0, grid=False``).

    Returns
    -------
    SourceFit
        One :class:`TableFit` per table: the fit (or, where no window can be fitted and values were given, or
        for one geometry of a directory, the error), the test at fixed values and the agreement;
        ``to_dict()`` is ``grainshear fit --json``.

    Raises
    ------
    ParameterError
        Input that cannot be fitted (a table that cannot be fitted is an error unless values were given or
        it is one geometry of a reproduce directory), or bad ``compare``.

    Examples
    --------
    >>> fits = fit_source("runs/tiny-2d", compare="paper", n_bootstrap=0)  # doctest: +SKIP
    """
    source = os.fspath(source)
    o = options if options is not None else FitOptions()
    if changes:
        o = o.replace(**changes)
    many = geometry_sources(source)
    if not many:
        return SourceFit(source, (_fit_table(source, None, o, compare),))
    tables = tuple(_fit_table(src, g, o, compare) for g, src in many.items())
    return SourceFit(source, tables, per_geometry=True)
