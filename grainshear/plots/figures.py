"""The paper's figures of the critical scaling of <gamma_ms>^-1, one function per panel, drawn from tables.

Each function takes tables (pandas DataFrames as :func:`grainshear.analysis.ensemble_stats`,
:func:`grainshear.analysis.fit_critical` and a sweep's run table give them) and the critical values, draws on
``ax`` (a new Agg figure when None; no pyplot state is touched) and returns the Axes (or the Figure, for the
multi-panel window scan). Nothing here runs a simulation or a fit. Figures 5 and 6 (microstructure) are in
:mod:`grainshear.plots.microstructure`.

Panels (Clark et al., PRE 97, 062901, 2018): Fig. 2(a, b) :func:`fig2ab_distribution`; Fig. 2(c), 3(a), 4(a)
:func:`fig2c_mean_strain`; Fig. 2(d), 3(b), 4(b) :func:`fig2d_collapse` (its inset as a panel:
:func:`fig_y_vs_sigma`). The figures of the fit (Figs. 7-10) are in :mod:`.fit_figures`, and what the
figures share (symbols, critical values, checks, log axes) in :mod:`.labels`; their names are given here
too.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from ..analysis.censored import exponential_fit
from ..analysis.scaling import large_system_limit, plateau_amplitude, scale_two_branch
from ..errors import ParameterError
from .fit_figures import default_ltilde, fig7_single_branch, fig8_window_scan, fig10_constant_ltilde
from .labels import (
    GEOMETRY_LABELS,
    GeometryLabels,
    axes_or_new,
    critical_values,
    default_x_cut,
    exponents_text,
    labels,
    need,
    points_and_fit,
    tidy_log_axis,
)
from .style import MARKERS, figure_style, new_axes, size_colours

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
    A run with gamma_ms < 0 (the plate slid back; docs/model.md) is counted at 0, where the exponential starts.
    """
    lab = labels(geometry)
    need(runs, ("L", "sigma", lab.value), "runs")
    s = nearest_sigma(runs["sigma"], sigma)
    t = runs[np.isclose(runs["sigma"].astype(float), s)]
    cens = t["censored"].astype(bool).to_numpy() if "censored" in t else np.zeros(len(t), bool)
    with figure_style():
        ax = axes_or_new(ax)
        colours = size_colours(pd.unique(t["L"]))
        drawn = 0
        for L in sorted(pd.unique(t["L"])):
            sel = (t["L"] == L).to_numpy()
            # gamma_ms is signed (docs/model.md); the exponential lives on gamma_ms >= 0, so this diagnostic
            # sees max(gamma_ms, 0), as the fit's KS check does
            vals = np.maximum(t.loc[sel, lab.value].to_numpy(dtype=float), 0.0)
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
    need(points, ("sigma", "L", "mean", "mean_err"), "points")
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
    lab, c = points_and_fit(points, fit, geometry)
    sd = scale_two_branch(points, c["sigma_c"], c["nu"], c["beta_over_nu"])
    far = np.abs(sd.sigma - c["sigma_c"]) >= min_X * abs(c["sigma_c"])
    with figure_style():
        ax = axes_or_new(ax)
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
        ax.set_title(exponents_text(c, lab), fontsize=7.5)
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


def _y_by_L(ax: Axes, points: pd.DataFrame, **style) -> None:
    """Y against Sigma with its error bars, a line of one colour per L (``style``: errorbar's options)."""
    colours = size_colours(pd.unique(points["L"]))
    for L, g in points.sort_values("sigma").groupby("L", sort=True):
        ax.errorbar(
            g["sigma"].astype(float),
            g["y"].astype(float),
            yerr=g["y_err"].astype(float),
            color=colours[L],
            marker="o",
            label=rf"$L = {L:g}$",
            **style,
        )


def _y_vs_sigma(ax: Axes, points: pd.DataFrame, c: dict, lab: GeometryLabels, amplitude, small: bool) -> None:
    _y_by_L(ax, points, ms=2 if small else 3.5, lw=0.7, elinewidth=0.6, capsize=1 if small else 1.8)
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
    need(points, ("sigma", "L", "y", "y_err"), "points")
    with figure_style():
        ax = axes_or_new(ax)
        if fit is None:
            _y_by_L(ax, points, ms=3.5)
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
