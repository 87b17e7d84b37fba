"""The paper's figures of the critical scaling of <gamma_ms>^-1, one function per panel, drawn from tables.

Each function takes tables (pandas DataFrames as :func:`grainshear.analysis.ensemble_stats`,
:func:`grainshear.analysis.fit_critical` and a sweep's run table give them) and the critical values, draws on
``ax`` (a new Agg figure when None; no pyplot state is touched) and returns the Axes (or the Figure, for the
multi-panel window scan). Nothing here runs a simulation or a fit. Figures 5 and 6 (microstructure) are in
:mod:`grainshear.plots.microstructure`.

Panels (Clark et al., PRE 97, 062901, 2018): Fig. 2(a, b) :func:`fig2ab_distribution`; Fig. 2(c), 3(a), 4(a)
:func:`fig2c_mean_strain`; Fig. 2(d), 3(b), 4(b) :func:`fig2d_collapse`; Fig. 7 :func:`fig7_single_branch`;
Figs. 8 and 9 :func:`fig8_window_scan`; Fig. 10 :func:`fig10_constant_ltilde`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..analysis.scaling import (
    constant_ltilde_curves,
    constant_ltilde_data,
    large_system_limit,
    plateau_amplitude,
    scale_single_branch,
    scale_two_branch,
    scaling_function_g,
)
from ..errors import ParameterError
from .style import MARKERS, figure_style, new_axes, new_figure, size_colours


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


def _need(table, columns, what):
    if not isinstance(table, pd.DataFrame):
        raise ParameterError(f"{what} must be a pandas DataFrame (got {type(table).__name__})")
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ParameterError(f"{what} lacks column(s) {missing}; it has {list(table.columns)}")
    if len(table) == 0:
        raise ParameterError(f"{what} is empty")


def _fmt(v: float, digits: int = 3) -> str:
    return f"{v:.{digits}g}"


def _ax(ax):
    return new_axes() if ax is None else ax


def tidy_log_axis(axis) -> None:
    """Plain-number labels on a log axis (0.01, 0.1, 1, 10 rather than 10^-2 ... or 2 x 10^1; powers of ten
    outside 0.001-10^4): the decades always, and the 2 and 5 of each decade too when the axis spans less than
    two decades."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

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


def _exponents_text(c: dict, lab: GeometryLabels) -> str:
    s = lab.sigma
    return (
        rf"${s}_c = {c['sigma_c']:.4g}$, $\nu = {c['nu']:.3g}$, "
        rf"${lab.beta}/\nu = {c['beta_over_nu']:.3g}$"
    )


# ----------------------------------------------------------------------------------------------------------
# Fig. 2(a, b): distributions


def nearest_sigma(values, target: float) -> float:
    """The value of ``values`` closest to ``target`` (ties: the smaller)."""
    v = np.unique(np.asarray(values, dtype=float))
    if v.size == 0:
        raise ParameterError("no Sigma values to choose from")
    return float(v[np.argmin(np.abs(v - target) + 1e-12 * v)])


def fig2ab_distribution(
    runs: pd.DataFrame,
    sigma: float,
    ax: Axes | None = None,
    *,
    geometry: str = "shear3d",
    bins: int | str = "auto",
    min_completed: int = 3,
) -> Axes:
    """Fig. 2(a) or (b): P(gamma_ms) at one Sigma for several L, each with its exponential
    <gamma_ms>^-1 exp(-gamma_ms/<gamma_ms>) (dashed, same colour).

    Parameters
    ----------
    runs : run table with columns L, sigma, the observable (gamma_ms; riverbed delta_ms) and optionally
        censored (bool). Rows of other Sigma are ignored.
    sigma : float, the Sigma to show (the table's nearest value is used).
    ax : Axes or None.
    geometry : "shear3d", "shear2d" or "riverbed" (labels and the observable's column).
    bins : histogram bins per L (numpy's rule name or a count).
    min_completed : L with fewer completed runs than this are left out.

    Returns
    -------
    Axes, log-linear (an exponential is a straight line). Histograms are normalised by every run (censored
    ones included), the model by the censored-exponential mean (:func:`~grainshear.analysis.exponential_fit`).
    """
    from ..analysis.ensemble import exponential_fit

    lab = labels(geometry)
    _need(runs, ("L", "sigma", lab.value), "runs")
    s = nearest_sigma(runs["sigma"], sigma)
    t = runs[np.isclose(runs["sigma"].astype(float), s)]
    cens = t["censored"].astype(bool).to_numpy() if "censored" in t else np.zeros(len(t), bool)
    with figure_style():
        ax = _ax(ax)
        colours = size_colours(pd.unique(t["L"]))
        drawn = 0
        for L in sorted(pd.unique(t["L"])):
            sel = (t["L"] == L).to_numpy()
            vals = t.loc[sel, lab.value].to_numpy(dtype=float)
            c = cens[sel]
            if np.count_nonzero(~c) < min_completed:
                continue
            ef = exponential_fit(vals, c, bins=bins, n_mc=0)
            keep = ef.density > 0
            ax.plot(
                ef.centres[keep], ef.density[keep], marker="o", ls="-", color=colours[L], label=rf"$L = {L}$"
            )
            g = np.linspace(0.0, ef.edges[-1], 100)
            ax.plot(g, np.exp(-g / ef.mean) / ef.mean, ls="--", color=colours[L], lw=0.8)
            drawn += 1
        if not drawn:
            raise ParameterError(f"no L at Sigma = {s:g} has {min_completed} completed runs to histogram")
        ax.set_yscale("log")
        tidy_log_axis(ax.yaxis)
        ax.set_xlim(left=0.0)
        ax.set_xlabel(rf"${lab.obs}$")
        ax.set_ylabel(rf"$P({lab.obs})$")
        handles, names = ax.get_legend_handles_labels()
        handles.append(Line2D([], [], color="k", ls="--", lw=0.8))
        names.append(rf"$\langle {lab.obs}\rangle^{{-1}} e^{{-{lab.obs}/\langle {lab.obs}\rangle}}$")
        ax.legend(handles, names, title=rf"${lab.sigma} = {s:g}$", loc="upper right")
    return ax


# ----------------------------------------------------------------------------------------------------------
# Fig. 2(c), 3(a), 4(a): mean against N


def fig2c_mean_strain(
    points: pd.DataFrame,
    ax: Axes | None = None,
    *,
    geometry: str = "shear3d",
    sigma_c: float | None = None,
    sigmas=None,
    x_split: float = 0.5,
) -> Axes:
    """Fig. 2(c) / 3(a) / 4(a): <gamma_ms> (riverbed <delta_ms>) against N on log axes, one line per Sigma,
    error bars the standard error of the mean; solid where |Sigma - Sigma_c|/Sigma_c < ``x_split``, dashed
    above.

    Parameters
    ----------
    points : per-(Sigma, L) table with columns sigma, L, mean, mean_err (:func:`ensemble_stats`).
    ax : Axes or None.
    geometry : "shear3d", "shear2d" or "riverbed".
    sigma_c : float or None, the critical value that splits solid from dashed (None: every line solid).
    sigmas : sequence of float or None, the Sigma values to show (default every one).
    x_split : float, the X = |Sigma - Sigma_c|/Sigma_c of the switch (the paper: 0.5).

    Returns
    -------
    Axes. Points whose mean is infinite (every run censored) are left out.
    """
    lab = labels(geometry)
    _need(points, ("sigma", "L", "mean", "mean_err"), "points")
    p = points[np.isfinite(points["mean"].astype(float)) & (points["mean"].astype(float) > 0)]
    values = sorted(pd.unique(p["sigma"])) if sigmas is None else sorted(float(s) for s in sigmas)
    with figure_style():
        ax = new_axes(width=4.6) if ax is None else ax
        colours = size_colours(values, cmap="plasma")
        for k, s in enumerate(values):
            g = p[np.isclose(p["sigma"].astype(float), s)].sort_values("L")
            if g.empty:
                continue
            ls = "-"
            if sigma_c is not None and abs(s - sigma_c) / abs(sigma_c) >= x_split:
                ls = "--"
            err = g["mean_err"].astype(float).fillna(0.0).to_numpy()
            ax.errorbar(
                lab.N(g["L"]),
                g["mean"].astype(float),
                yerr=np.where(np.isfinite(err), err, 0.0),
                color=colours[s],
                ls=ls,
                marker=MARKERS[k % len(MARKERS)],
                ms=3.5,
                label=rf"${lab.sigma} = {s:g}$",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        tidy_log_axis(ax.yaxis)
        Ns = np.unique(lab.N(p["L"]))
        if len(Ns) <= 8:  # label every measured N: a few sizes rarely fall on the decades
            from matplotlib.ticker import NullLocator

            ax.set_xticks(Ns, [f"{v:g}" for v in Ns])
            ax.xaxis.set_minor_locator(NullLocator())
        else:
            tidy_log_axis(ax.xaxis)
        ax.set_xlabel(rf"${lab.n_label}$")
        ax.set_ylabel(rf"$\langle {lab.obs} \rangle$")
        title = None
        if sigma_c is not None:
            title = rf"solid: $|{lab.sigma}-{lab.sigma}_c|/{lab.sigma}_c < {x_split:g}$"
        ax.legend(
            ncols=2 if len(values) > 12 else 1,
            title=title,
            title_fontsize=6.0,
            fontsize=6.0,
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            borderaxespad=0.0,
        )
    return ax


# ----------------------------------------------------------------------------------------------------------
# Fig. 2(d), 3(b), 4(b): the two-branch collapse


def default_x_cut(points: pd.DataFrame, fit) -> float:
    """The scaled inverse size below which the f- branch counts as on its plateau: the lower third of the
    f- points' x = L^-1/|Sigma - Sigma_c|^nu (used for the large-system limit of Fig. 2(d), inset)."""
    c = critical_values(fit)
    sd = scale_two_branch(points, c["sigma_c"], c["nu"], c["beta_over_nu"])
    x = np.sort(sd.x[sd.branch < 0])
    if x.size == 0:
        raise ParameterError("no point below Sigma_c: the f- branch is empty")
    return float(np.quantile(x, 1.0 / 3.0)) * (1.0 + 1e-9)


def fig2d_collapse(
    points: pd.DataFrame,
    fit,
    ax: Axes | None = None,
    *,
    geometry: str = "shear3d",
    inset: bool = True,
    x_cut: float | None = None,
    min_X: float = 1e-3,
) -> Axes:
    """Fig. 2(d) / 3(b) / 4(b): Y/|Sigma - Sigma_c|^beta against L^-1/|Sigma - Sigma_c|^nu on log axes, one
    colour per L, filled markers for Sigma < Sigma_c (f-), open for Sigma > Sigma_c (f+); the inset shows Y
    against Sigma per L with the large-system limit A |Sigma - Sigma_c|^beta (dashed) implied by the collapse.

    Parameters
    ----------
    points : table with columns sigma, L, y, y_err (Y = <gamma_ms>^-1 and its error).
    fit : FitResult, or a mapping with sigma_c, nu, beta_over_nu: the exponents of the collapse.
    ax : Axes or None.
    geometry : "shear3d", "shear2d" or "riverbed".
    inset : draw the inset.
    x_cut : float or None, the plateau's extent for the limit's amplitude A (:func:`plateau_amplitude`);
        default :func:`default_x_cut`.
    min_X : float, points with |Sigma - Sigma_c|/Sigma_c below this are left out of the main panel (their
        scaled coordinates diverge; they stay in the inset).

    Returns
    -------
    Axes; its ``amplitude`` attribute holds (A, A_err, n) or None when no plateau point exists; its
    ``n_left_out`` attribute the number of points left out by ``min_X``.
    """
    lab = labels(geometry)
    _need(points, ("sigma", "L", "y", "y_err"), "points")
    c = critical_values(fit)
    sd = scale_two_branch(points, c["sigma_c"], c["nu"], c["beta_over_nu"])
    far = np.abs(sd.sigma - c["sigma_c"]) >= min_X * abs(c["sigma_c"])
    with figure_style():
        ax = _ax(ax)
        colours = size_colours(pd.unique(sd.L))
        for L in sorted(pd.unique(sd.L)):
            for br, filled in ((-1, True), (1, False)):
                m = (sd.L == L) & (sd.branch == br) & far
                if not m.any():
                    continue
                order = np.argsort(sd.x[m])
                ax.errorbar(
                    sd.x[m][order],
                    sd.y[m][order],
                    yerr=sd.y_err[m][order],
                    ls="none",
                    marker="o" if br < 0 else "s",
                    ms=3.5,
                    color=colours[L],
                    mfc=colours[L] if filled else "none",
                    label=rf"$L = {L:g}$"
                    if br == -1 or not ((sd.L == L) & (sd.branch < 0) & far).any()
                    else None,
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        tidy_log_axis(ax.xaxis)
        tidy_log_axis(ax.yaxis)
        d = rf"|{lab.sigma}-{lab.sigma}_c|"
        ax.set_xlabel(rf"$L^{{-1}}/{d}^{{\nu}}$")
        ax.set_ylabel(rf"$\langle {lab.obs}\rangle^{{-1}}/{d}^{{{lab.beta}}}$")
        handles, names = ax.get_legend_handles_labels()
        handles += [
            Line2D([], [], color="0.3", marker="o", ls="none"),
            Line2D([], [], color="0.3", marker="s", mfc="none", ls="none"),
        ]
        names += [rf"$f_-$ (${lab.sigma}<{lab.sigma}_c$)", rf"$f_+$ (${lab.sigma}>{lab.sigma}_c$)"]
        ax.legend(handles, names, fontsize=6.0, loc="best")
        ax.set_title(_exponents_text(c, lab), fontsize=7.5)
        ax.n_left_out = int((~far).sum())
        ax.amplitude = None
        with contextlib.suppress(ParameterError):
            ax.amplitude = plateau_amplitude(
                points,
                c["sigma_c"],
                c["nu"],
                c["beta_over_nu"],
                x_cut if x_cut is not None else default_x_cut(points, c),
            )
        if inset:
            ins = ax.inset_axes([0.63, 0.60, 0.35, 0.37])
            _y_vs_sigma(ins, points, c, lab, ax.amplitude, small=True)
    return ax


def _y_vs_sigma(ax: Axes, points: pd.DataFrame, c: dict, lab: GeometryLabels, amplitude, small: bool) -> None:
    colours = size_colours(pd.unique(points["L"]))
    for L, g in points.sort_values("sigma").groupby("L", sort=True):
        ax.errorbar(
            g["sigma"].astype(float),
            g["y"].astype(float),
            yerr=g["y_err"].astype(float),
            color=colours[L],
            marker="o",
            ms=2 if small else 3.5,
            lw=0.7,
            elinewidth=0.6,
            capsize=1 if small else 1.8,
            label=rf"$L = {L:g}$",
        )
    if amplitude is not None:
        s = np.linspace(float(points["sigma"].min()), float(points["sigma"].max()), 200)
        ax.plot(
            s,
            large_system_limit(s, c["sigma_c"], c["beta"], amplitude[0]),
            "k--",
            lw=1,
            label=r"$L \to \infty$",
        )
    ax.axvline(c["sigma_c"], color="0.6", lw=0.6, ls=":")
    size = 6.0 if small else None
    ax.set_xlabel(rf"${lab.sigma}$", fontsize=size, labelpad=1 if small else None)
    ax.set_ylabel(rf"$\langle {lab.obs}\rangle^{{-1}}$", fontsize=size, labelpad=1 if small else None)
    ax.set_ylim(bottom=0.0)
    if small:
        ax.tick_params(labelsize=5.5, length=1.5, pad=1)
    else:
        ax.legend()


# ----------------------------------------------------------------------------------------------------------
# Fig. 7: the single-branch collapse


def fig7_single_branch(
    points: pd.DataFrame, fit, ax: Axes | None = None, *, geometry: str = "shear3d", window_only: bool = False
) -> Axes:
    """Fig. 7: Y L^(beta/nu) against u = (Sigma - Sigma_c) L^(1/nu) (Eq. B1 with +1/nu), log y, one colour
    per L, with the fitted g(u) = exp(a0 + a1 u + a2 u^2 + a3 u^3) over the fitted window's range of u.

    Parameters
    ----------
    points : table with columns sigma, L, y, y_err.
    fit : FitResult (or mapping with sigma_c, nu, beta_over_nu and optionally coeffs and points with an
        in_window column): the curve is drawn when coeffs are given; points in the fitted window are drawn
        filled, the others open.
    ax : Axes or None; geometry : "shear3d", "shear2d" or "riverbed".
    window_only : draw only the points of the fitted window.

    Returns
    -------
    Axes.
    """
    lab = labels(geometry)
    _need(points, ("sigma", "L", "y", "y_err"), "points")
    c = critical_values(fit)
    sd = scale_single_branch(points, c["sigma_c"], c["nu"], c["beta_over_nu"])
    inwin = np.ones(sd.x.shape, dtype=bool)
    fp = c["points"]
    if fp is not None and "in_window" in fp.columns:
        key = {
            (round(float(s), 12), float(L)): bool(w)
            for s, L, w in fp[["sigma", "L", "in_window"]].itertuples(index=False)
        }
        inwin = np.array([key.get((round(float(s), 12), float(L)), False) for s, L in zip(sd.sigma, sd.L)])
    with figure_style():
        ax = _ax(ax)
        colours = size_colours(pd.unique(sd.L))
        for L in sorted(pd.unique(sd.L)):
            for w in (True, False):
                m = (sd.L == L) & (inwin == w)
                if not m.any() or (window_only and not w):
                    continue
                ax.errorbar(
                    sd.x[m],
                    sd.y[m],
                    yerr=sd.y_err[m],
                    ls="none",
                    marker="o",
                    ms=3.5,
                    color=colours[L],
                    mfc=colours[L] if w else "none",
                    label=rf"$L = {L:g}$" if w or not ((sd.L == L) & inwin).any() else None,
                )
        if c["coeffs"] is not None and inwin.any():
            u = np.linspace(sd.x[inwin].min(), sd.x[inwin].max(), 200)
            ax.plot(u, scaling_function_g(u, c["coeffs"]), "k-", lw=1, label=r"fit $g(u)$")
        ax.axvline(0.0, color="0.6", lw=0.6, ls=":")
        ax.set_yscale("log")
        tidy_log_axis(ax.yaxis)
        ax.set_xlabel(rf"$u = ({lab.sigma}-{lab.sigma}_c)\,L^{{1/\nu}}$")
        ax.set_ylabel(rf"$\langle {lab.obs}\rangle^{{-1}} L^{{{lab.beta}/\nu}}$")
        ax.legend(
            fontsize=6.5,
            title="open: outside the fitted window" if not inwin.all() else None,
            title_fontsize=6.0,
        )
        ax.set_title(_exponents_text(c, lab), fontsize=7.5)
    return ax


# ----------------------------------------------------------------------------------------------------------
# Figs. 8 and 9: the window scan


_SCAN_PANELS = (("nu", r"$\nu$"), ("sigma_c", None), ("beta_over_nu", None), ("chi2_per_dof", r"$\chi^2/n$"))


def fig8_window_scan(
    windows: pd.DataFrame,
    fig: Figure | None = None,
    *,
    geometry: str = "shear3d",
    primary: tuple | None = None,
) -> Figure:
    """Figs. 8 and 9: the critical values from the LM fit of each window against L_min, one line per X_max:
    (a) nu, (b) Sigma_c, (c) beta/nu with their one-standard-deviation error bars, (d) chi^2/n.

    Parameters
    ----------
    windows : the ``FitResult.windows`` table: columns X_max, L_min, status, nu, nu_err, sigma_c,
        sigma_c_err, beta_over_nu, beta_over_nu_err, chi2_per_dof. Only rows with status "ok" are drawn.
    fig : Figure or None (a new 2 x 2 figure).
    geometry : "shear3d", "shear2d" or "riverbed" (symbols).
    primary : (X_max, L_min) or None, the window of the reported values, marked with a star.

    Returns
    -------
    Figure with four Axes.
    """
    lab = labels(geometry)
    _need(windows, ("X_max", "L_min", "status", "nu", "sigma_c", "beta_over_nu", "chi2_per_dof"), "windows")
    ok = windows[windows["status"] == "ok"]
    if ok.empty:
        raise ParameterError("no window of the scan was fitted (every status is not 'ok')")
    with figure_style():
        if fig is None:
            fig = new_figure(ncols=2, nrows=2, height=5.0)
        axes = fig.subplots(2, 2, sharex=True).ravel()
        xs = sorted(pd.unique(ok["X_max"]))
        colours = size_colours(xs, cmap="cividis")
        names = {"sigma_c": rf"${lab.sigma}_c$", "beta_over_nu": rf"${lab.beta}/\nu$"}
        for k, (col, name) in enumerate(_SCAN_PANELS):
            a = axes[k]
            for j, X in enumerate(xs):
                g = ok[ok["X_max"] == X].sort_values("L_min")
                err = g[f"{col}_err"].astype(float).to_numpy() if f"{col}_err" in g else None
                a.errorbar(
                    g["L_min"].astype(float),
                    g[col].astype(float),
                    yerr=err,
                    color=colours[X],
                    marker=MARKERS[j % len(MARKERS)],
                    ms=3.5,
                    label=rf"$X_{{\max}} = {X:g}$",
                )
                if primary is not None and abs(X - primary[0]) < 1e-12:
                    p = g[np.isclose(g["L_min"].astype(float), primary[1])]
                    if len(p):
                        a.plot(
                            p["L_min"].astype(float),
                            p[col].astype(float),
                            marker="*",
                            ms=10,
                            mfc="none",
                            mec="C3",
                            ls="none",
                            zorder=5,
                        )
            a.set_ylabel(name or names[col])
            a.set_title(f"({'abcd'[k]})", loc="left")
            if col == "chi2_per_dof":
                a.axhline(1.0, color="0.5", lw=0.6, ls=":")
                chi = ok["chi2_per_dof"].astype(float)
                chi = chi[np.isfinite(chi) & (chi > 0)]
                if len(chi) and chi.max() / chi.min() > 20:
                    a.set_yscale("log")
                    tidy_log_axis(a.yaxis)
        for a in axes[2:]:
            a.set_xlabel(r"$L_{\min}$")
        Lmins = sorted(pd.unique(ok["L_min"].astype(float)))
        if len(Lmins) <= 12:
            axes[0].set_xticks(Lmins, [f"{v:g}" for v in Lmins])
        handles, names_ = axes[0].get_legend_handles_labels()
        if primary is not None:
            handles.append(Line2D([], [], marker="*", ms=8, mfc="none", mec="C3", ls="none"))
            names_.append("reported window")
        axes[0].legend(handles, names_, fontsize=6.0)
    return fig


# ----------------------------------------------------------------------------------------------------------
# Fig. 10: constant scaled size


def default_ltilde(points: pd.DataFrame, fit, n: int = 3) -> list[float]:
    """``n`` values of L~^-1 = L^-1/|Sigma - Sigma_c|^nu spread (log-evenly, between the 20th and 80th
    percentiles) over the points, to 2 significant figures."""
    c = critical_values(fit)
    sd = scale_two_branch(points, c["sigma_c"], c["nu"], c["beta_over_nu"])
    x = sd.x[np.isfinite(sd.x) & (sd.x > 0)]
    if x.size == 0:
        raise ParameterError("no point off Sigma_c to take L~^-1 values from")
    lo, hi = np.quantile(np.log(x), [0.2, 0.8])
    vals = np.exp(np.linspace(lo, hi, n)) if n > 1 else np.exp([0.5 * (lo + hi)])
    return sorted({float(f"{v:.2g}") for v in vals})


def fig10_constant_ltilde(
    points: pd.DataFrame,
    fit,
    ax: Axes | None = None,
    *,
    geometry: str = "shear3d",
    ltilde_inv=None,
    n_sigma: int = 200,
) -> Axes:
    """Fig. 10: Y against Sigma at constant L~^-1 = L^-1/|Sigma - Sigma_c|^nu: the data interpolated in L to
    the size with that L~ at each Sigma (:func:`constant_ltilde_data`), and the curves Y = A |Sigma -
    Sigma_c|^beta with A = f_pm(L~^-1) from the fitted g (:func:`constant_ltilde_curves`), solid where the
    fitted g is interpolated, absent where it would be extrapolated. The large-system limit is dashed when
    the f- branch has a plateau (:func:`plateau_amplitude`).

    Parameters
    ----------
    points : table with columns sigma, L, y, y_err.
    fit : FitResult or mapping with sigma_c, nu, beta_over_nu, coeffs (and optionally points with u and
        in_window, for the fitted range of u).
    ax : Axes or None; geometry : "shear3d", "shear2d" or "riverbed".
    ltilde_inv : sequence of float or None (default :func:`default_ltilde`).
    n_sigma : points of each curve.

    Returns
    -------
    Axes.
    """
    lab = labels(geometry)
    _need(points, ("sigma", "L", "y", "y_err"), "points")
    c = critical_values(fit)
    if c["coeffs"] is None:
        raise ParameterError("Fig. 10 needs the fitted g (the FitResult's coeffs)")
    lts = default_ltilde(points, c) if ltilde_inv is None else [float(v) for v in ltilde_inv]
    data = constant_ltilde_data(points, c["sigma_c"], c["nu"], lts)
    s_grid = np.linspace(float(points["sigma"].min()), float(points["sigma"].max()), n_sigma)
    curves = constant_ltilde_curves(s_grid, lts, c["sigma_c"], c["nu"], c["beta_over_nu"], c["coeffs"])
    fp = c["points"]
    if fp is not None and {"u", "in_window"} <= set(fp.columns) and fp["in_window"].any():
        u_in = fp.loc[fp["in_window"].astype(bool), "u"].astype(float)
        urange = (float(u_in.min()), float(u_in.max()))
    else:
        sd = scale_single_branch(points, c["sigma_c"], c["nu"], c["beta_over_nu"])
        urange = (float(sd.x.min()), float(sd.x.max()))
    with figure_style():
        ax = _ax(ax)
        colours = size_colours(lts, cmap="plasma")
        for k, lt in enumerate(lts):
            for br in (-1, 1):
                cv = curves[(curves["ltilde_inv"] == lt) & (curves["branch"] == br)]
                cv = cv[(cv["u"] >= urange[0]) & (cv["u"] <= urange[1])]
                if len(cv):
                    ax.plot(cv["sigma"], cv["y"], color=colours[lt], lw=1)
            d = data[data["ltilde_inv"] == lt]
            ax.errorbar(
                d["sigma"],
                d["y"],
                yerr=d["y_err"],
                ls="none",
                color=colours[lt],
                marker=MARKERS[k % len(MARKERS)],
                ms=3.5,
                label=rf"$\tilde L^{{-1}} = {lt:g}$",
            )
        try:
            A = plateau_amplitude(points, c["sigma_c"], c["nu"], c["beta_over_nu"], default_x_cut(points, c))
            ax.plot(
                s_grid,
                large_system_limit(s_grid, c["sigma_c"], c["beta"], A[0]),
                "k--",
                lw=1,
                label=r"$L\to\infty$",
            )
        except ParameterError:
            pass
        ax.axvline(c["sigma_c"], color="0.6", lw=0.6, ls=":")
        ax.set_xlabel(rf"${lab.sigma}$")
        ax.set_ylabel(rf"$\langle {lab.obs}\rangle^{{-1}}$")
        ax.set_ylim(bottom=0.0)
        ax.legend(title=rf"$\tilde L^{{-1}} = L^{{-1}}/|{lab.sigma}-{lab.sigma}_c|^\nu$", title_fontsize=6.5)
        ax.set_title(_exponents_text(c, lab), fontsize=7.5)
    return ax


def fig_y_vs_sigma(
    points: pd.DataFrame, fit=None, ax: Axes | None = None, *, geometry: str = "shear3d"
) -> Axes:
    """The inset of Fig. 2(d) as a panel of its own: Y = <gamma_ms>^-1 against Sigma, one colour per L, with
    the large-system limit (dashed) when ``fit`` is given and the f- branch has a plateau.

    Parameters
    ----------
    points : table with columns sigma, L, y, y_err.
    fit : FitResult, mapping, or None (then no limit and no Sigma_c line).
    ax : Axes or None; geometry : as above.
    """
    lab = labels(geometry)
    _need(points, ("sigma", "L", "y", "y_err"), "points")
    with figure_style():
        ax = _ax(ax)
        if fit is None:
            colours = size_colours(pd.unique(points["L"]))
            for L, g in points.sort_values("sigma").groupby("L", sort=True):
                ax.errorbar(
                    g["sigma"].astype(float),
                    g["y"].astype(float),
                    yerr=g["y_err"].astype(float),
                    color=colours[L],
                    marker="o",
                    ms=3.5,
                    label=rf"$L = {L:g}$",
                )
            ax.set_xlabel(rf"${lab.sigma}$")
            ax.set_ylabel(rf"$\langle {lab.obs}\rangle^{{-1}}$")
            ax.set_ylim(bottom=0.0)
            ax.legend()
            return ax
        c = critical_values(fit)
        try:
            A = plateau_amplitude(points, c["sigma_c"], c["nu"], c["beta_over_nu"], default_x_cut(points, c))
        except ParameterError:
            A = None
        _y_vs_sigma(ax, points, c, lab, A, small=False)
    return ax


__all__ = [
    "GEOMETRY_LABELS",
    "GeometryLabels",
    "critical_values",
    "default_ltilde",
    "default_x_cut",
    "fig2ab_distribution",
    "fig2c_mean_strain",
    "fig2d_collapse",
    "fig7_single_branch",
    "fig8_window_scan",
    "fig10_constant_ltilde",
    "fig_y_vs_sigma",
    "labels",
    "nearest_sigma",
    "tidy_log_axis",
]
