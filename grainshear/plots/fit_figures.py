"""The figures of the critical fit (App. B of Clark et al., PRE 97, 062901, 2018), drawn from its tables: Fig. 7
:func:`fig7_single_branch` (the single-branch collapse with the fitted g), Figs. 8 and 9
:func:`fig8_window_scan` (the critical values of each window) and Fig. 10 :func:`fig10_constant_ltilde`
(Y at constant scaled size). Each draws on ``ax`` (a new Agg figure when None; no pyplot state is touched)
and returns its Axes (the Figure, for the window scan); nothing here runs a fit.
"""

from __future__ import annotations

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
from .labels import (
    axes_or_new,
    critical_values,
    default_x_cut,
    exponents_text,
    labels,
    need,
    points_and_fit,
    tidy_log_axis,
)
from .style import MARKERS, figure_style, new_figure, size_colours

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
    lab, c = points_and_fit(points, fit, geometry)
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
        ax = axes_or_new(ax)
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
        ax.set_title(exponents_text(c, lab), fontsize=7.5)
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
    need(windows, ("X_max", "L_min", "status", "nu", "sigma_c", "beta_over_nu", "chi2_per_dof"), "windows")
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
    lab, c = points_and_fit(points, fit, geometry)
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
        ax = axes_or_new(ax)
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
        ax.set_title(exponents_text(c, lab), fontsize=7.5)
    return ax
