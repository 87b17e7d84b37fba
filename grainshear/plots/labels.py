"""What the figures of :mod:`.figures` and :mod:`.fit_figures` share: each geometry's symbols, the critical
values read from a fit, the check of an input table, and tidy log axes.

Symbols are mathtext without the dollar signs (the paper's: gamma_ms, Sigma, beta; the riverbed's delta_ms,
Sigma', beta'); the critical values are dimensionless (Sigma_c = tau_c/p, nu, beta/nu).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from ..analysis.scaling import scale_two_branch
from ..errors import ParameterError
from .style import new_axes


@dataclass(frozen=True)
class GeometryLabels:
    """Symbols of one geometry for axis labels (mathtext, without the dollar signs).

    key : "shear3d", "shear2d" or "riverbed"; dim : 2 or 3; value : the run-table column (gamma_ms or
    delta_ms); obs : the observable's symbol; sigma : the control's symbol; beta : the exponent's symbol;
    n_label : N as a function of L (for the axis label); n_factor, n_power : N = n_factor L^n_power.
    """

    key: str
    dim: int
    value: str
    obs: str
    sigma: str
    beta: str
    n_label: str
    n_factor: float
    n_power: int
    title: str

    def N(self, L) -> np.ndarray:
        """Number of grains of box edge L."""
        return self.n_factor * np.asarray(L, dtype=float) ** self.n_power


#: the three geometries of the paper
GEOMETRY_LABELS = {
    "shear3d": GeometryLabels(
        "shear3d",
        3,
        "gamma_ms",
        r"\gamma_{\rm ms}",
        r"\Sigma",
        r"\beta",
        "N = L^3",
        1.0,
        3,
        "3D simple shear",
    ),
    "shear2d": GeometryLabels(
        "shear2d",
        2,
        "gamma_ms",
        r"\gamma_{\rm ms}",
        r"\Sigma",
        r"\beta",
        "N = L^2",
        1.0,
        2,
        "2D simple shear",
    ),
    "riverbed": GeometryLabels(
        "riverbed", 2, "delta_ms", r"\delta_{\rm ms}", r"\Sigma'", r"\beta'", "N = 5L", 5.0, 1, "2D riverbed"
    ),
}


def labels(geometry: str) -> GeometryLabels:
    """The :class:`GeometryLabels` of ``geometry`` ("shear3d", "shear2d" or "riverbed")."""
    try:
        return GEOMETRY_LABELS[geometry]
    except KeyError:
        raise ParameterError(
            f"geometry must be one of {', '.join(map(repr, GEOMETRY_LABELS))} (got {geometry!r})"
        ) from None


def critical_values(fit) -> dict:
    """sigma_c, nu, beta_over_nu (and coeffs, X_max when known) from a FitResult or a mapping.

    Raises
    ------
    ParameterError
        When one of the three critical values is missing or not finite.
    """
    if fit is None:
        raise ParameterError(
            "the critical values are needed (pass a FitResult or a dict with sigma_c, nu, beta_over_nu)"
        )
    get = fit.get if isinstance(fit, Mapping) else (lambda k, d=None: getattr(fit, k, d))
    out = {}
    for k in ("sigma_c", "nu", "beta_over_nu"):
        v = get(k)
        if v is None or not np.isfinite(float(v)):
            raise ParameterError(f"critical value {k} missing or not finite (got {v!r})")
        out[k] = float(v)
    if not out["nu"] > 0:
        raise ParameterError(f"nu must be > 0 (got {out['nu']})")
    out["beta"] = out["beta_over_nu"] * out["nu"]
    coeffs = get("coeffs")
    out["coeffs"] = None if coeffs is None else tuple(float(c) for c in coeffs)
    x_max = get("X_max")
    out["X_max"] = None if x_max is None else float(x_max)
    pts = get("points")
    out["points"] = pts if isinstance(pts, pd.DataFrame) else None
    return out


#: the columns of a table of points of the fit (Y = <value>^-1 and its error at each (Sigma, L))
POINT_COLUMNS = ("sigma", "L", "y", "y_err")


def points_and_fit(points, fit, geometry: str) -> tuple[GeometryLabels, dict]:
    """The labels of ``geometry`` and the critical values of ``fit`` (:func:`critical_values`), once
    ``points`` is checked to be a table with :data:`POINT_COLUMNS`; ParameterError otherwise."""
    lab = labels(geometry)
    need(points, POINT_COLUMNS, "points")
    return lab, critical_values(fit)


def need(table, columns, what):
    """ParameterError naming ``what`` unless ``table`` is a non-empty DataFrame with ``columns``."""
    if not isinstance(table, pd.DataFrame):
        raise ParameterError(f"{what} must be a pandas DataFrame (got {type(table).__name__})")
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ParameterError(f"{what} lacks column(s) {missing}; it has {list(table.columns)}")
    if len(table) == 0:
        raise ParameterError(f"{what} is empty")


def fmt(v: float, digits: int = 3) -> str:
    """``v`` to ``digits`` significant figures."""
    return f"{v:.{digits}g}"


def axes_or_new(ax):
    """``ax``, or new Axes on an Agg figure when it is None."""
    return new_axes() if ax is None else ax


def tidy_log_axis(axis) -> None:
    """Plain-number labels on a log axis (0.01, 0.1, 1, 10 rather than 10^-2 ... or 2 x 10^1; powers of ten
    outside 0.001-10^4): the decades always, and the 2 and 5 of each decade too when the axis spans less than
    two decades."""
    lo, hi = sorted(axis.get_view_interval())
    if not (lo > 0 and hi > 0):
        return

    def label(v, _):
        if v <= 0:
            return ""
        if 1e-3 <= v < 1e4:
            return f"{v:g}"
        k = np.log10(v)
        if abs(k - round(k)) < 1e-9:
            return rf"$10^{{{round(k)}}}$"
        m = v / 10.0 ** np.floor(k)
        return rf"${m:g}\times10^{{{int(np.floor(k))}}}$"

    fmt = FuncFormatter(label)
    axis.set_major_locator(LogLocator(base=10.0))
    axis.set_major_formatter(fmt)
    if np.log10(hi / lo) < 2.0:
        axis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0)))
        axis.set_minor_formatter(fmt)
    else:
        axis.set_minor_locator(LogLocator(base=10.0, subs=tuple(range(2, 10))))
        axis.set_minor_formatter(NullFormatter())


def exponents_text(c: dict, lab: GeometryLabels) -> str:
    """The critical values ``c`` as a title: Sigma_c, nu and beta/nu in ``lab``'s symbols."""
    s = lab.sigma
    return (
        rf"${s}_c = {c['sigma_c']:.4g}$, $\nu = {c['nu']:.3g}$, "
        rf"${lab.beta}/\nu = {c['beta_over_nu']:.3g}$"
    )


def default_x_cut(points: pd.DataFrame, fit) -> float:
    """The scaled inverse size below which the f- branch counts as on its plateau: the lower third of the
    f- points' x = L^-1/|Sigma - Sigma_c|^nu (used for the large-system limit of Fig. 2(d), inset)."""
    c = critical_values(fit)
    sd = scale_two_branch(points, c["sigma_c"], c["nu"], c["beta_over_nu"])
    x = np.sort(sd.x[sd.branch < 0])
    if x.size == 0:
        raise ParameterError("no point below Sigma_c: the f- branch is empty")
    return float(np.quantile(x, 1.0 / 3.0)) * (1.0 + 1e-9)
