"""Ensemble views of the microstructure of MS packings: Fig. 5 (packing fraction) and Fig. 6 (stress and
fabric anisotropy), drawn from a run table with the columns of :func:`grainshear.measure.measure_packing`.

Every function takes ``ax=None`` (a new Agg figure is made) and returns the Axes or Figure it drew on; no
pyplot state is touched. One colour per L, error bars are standard errors of the mean over runs.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..analysis.microstructure import JammingFit, ensemble_mean, jamming_fit, ratio_slope, select
from ..errors import ParameterError

#: Axis labels in the paper's symbols.
LABELS = {
    "sigma": r"$\Sigma$",
    "L": r"$L$",
    "phi_ms": r"$\phi_{\rm ms}$",
    "stress_ratio_xy": r"$\sigma_{xy}/\sigma_{yy}$",
    "fabric_ratio_xy": r"$R_{xy}/R_{yy}$",
    "lambda_x": r"$\lambda_x = \sigma_{xx}/\sigma_{yy} - 1$",
    "lambda_z": r"$\lambda_z = \sigma_{zz}/\sigma_{yy} - 1$",
    "rho_x": r"$\rho_x = R_{xx}/R_{yy} - 1$",
    "rho_z": r"$\rho_z = R_{zz}/R_{yy} - 1$",
    "z": r"$z$",
    "z_nr": r"$z$ (no rattlers)",
    "Sigma_i": r"$\Sigma_i$",
    "theta_stress": r"$\theta'$ (stress) [rad]",
    "theta_fabric": r"$\theta'$ (fabric) [rad]",
}
MARKERS = ("o", "s", "^", "v", "D", "<", ">", "p", "h", "*")


def new_axes(figsize=(4.0, 3.2)) -> Axes:
    """One Axes on a new Figure with an Agg canvas (no pyplot)."""
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def _colours(values) -> dict:
    """One colour per value (sorted), from viridis, as the paper's one colour per L."""
    from matplotlib import colormaps

    values = sorted(values)
    cmap = colormaps["viridis"]
    n = max(len(values) - 1, 1)
    return {v: cmap(0.9 * k / n) for k, v in enumerate(values)}


def _arr(series) -> np.ndarray:
    return np.asarray(series, dtype=float)


def _fmt(v) -> str:
    return f"{v:g}"


def plot_vs_sigma(
    table: pd.DataFrame,
    column: str,
    ax: Axes | None = None,
    dim: int | None = None,
    ylabel: str | None = None,
) -> Axes:
    """Ensemble mean of ``column`` against Sigma, one curve per L, error bars = SEM.

    Parameters
    ----------
    table : run table with L, sigma (dim, censored) and ``column``; censored runs are left out.
    column : a measure column, e.g. "phi_ms" (Fig. 5a), "lambda_x" (Fig. 6c), "rho_z" (Fig. 6h).
    ax : Axes or None; dim : 2 or 3 when the table holds both; ylabel : default from :data:`LABELS`.

    Returns
    -------
    Axes.
    """
    m = ensemble_mean(table, column, dim=dim)
    ax = new_axes() if ax is None else ax
    colours = _colours(pd.unique(m["L"]))
    for L, g in m.groupby("L", sort=True):
        ax.errorbar(
            _arr(g["sigma"]),
            _arr(g["mean"]),
            yerr=_arr(g["sem"].fillna(0.0)),
            color=colours[L],
            marker="o",
            ms=4,
            capsize=2,
            lw=1,
            label=f"$L = {_fmt(L)}$",
        )
    ax.set_xlabel(LABELS["sigma"])
    ax.set_ylabel(ylabel or LABELS.get(column, column))
    ax.legend(fontsize="small", frameon=False)
    return ax


def plot_phi_vs_sigma(table: pd.DataFrame, ax: Axes | None = None, dim: int | None = None) -> Axes:
    """Fig. 5(a): phi_ms against Sigma, one colour per L."""
    return plot_vs_sigma(table, "phi_ms", ax=ax, dim=dim)


def plot_phi_vs_L(
    table: pd.DataFrame,
    ax: Axes | None = None,
    dim: int | None = None,
    phi_J: float | None = None,
    inset: bool = True,
) -> Axes:
    """Fig. 5(b): phi_ms against L, one marker per Sigma, the fitted phi_J dashed; inset phi_J - phi_ms.

    Parameters
    ----------
    table : run table (see :func:`plot_vs_sigma`).
    ax, dim : as there.
    phi_J : float or None; None fits phi_J, A and nu_J to the means per L pooled over Sigma
        (:func:`~grainshear.analysis.microstructure.jamming_fit`); a number holds phi_J fixed.
    inset : draw the inset: phi_J - phi_ms against L on log axes with the fitted line of slope -1/nu_J.

    Returns
    -------
    Axes (its ``jamming_fit`` attribute holds the JammingFit, or None when no fit was possible).
    """
    m = ensemble_mean(table, "phi_ms", dim=dim)
    ax = new_axes() if ax is None else ax
    for k, (s, g) in enumerate(m.groupby("sigma", sort=True)):
        ax.errorbar(
            _arr(g["L"]),
            _arr(g["mean"]),
            yerr=_arr(g["sem"].fillna(0.0)),
            marker=MARKERS[k % len(MARKERS)],
            ms=4,
            capsize=2,
            lw=1,
            label=rf"$\Sigma = {_fmt(s)}$",
        )
    try:
        fit = jamming_fit(table, dim=dim, phi_J=phi_J)
    except ParameterError:
        fit = None
    ax.jamming_fit = fit
    if fit is not None:
        ax.axhline(
            fit.phi_J,
            color="k",
            ls="--",
            lw=1,
            label=rf"$\phi_J = {fit.phi_J:.4f}$" + ("" if fit.fixed_phi_J else " (fit)"),
        )
    ax.set_xlabel(LABELS["L"])
    ax.set_ylabel(LABELS["phi_ms"])
    ax.legend(fontsize="small", frameon=False, loc="best")
    if inset and fit is not None:
        # phi_ms rises with L, so the lower right corner is the emptiest
        pooled = ensemble_mean(table, "phi_ms", by=("L",), dim=dim)
        _jamming_loglog(ax.inset_axes([0.6, 0.12, 0.37, 0.34]), pooled, fit, small=True)
    return ax


def plot_jamming_loglog(
    table: pd.DataFrame, ax: Axes | None = None, dim: int | None = None, phi_J: float | None = None
) -> Axes:
    """Inset of Fig. 5(b) as a panel of its own: phi_J - phi_ms against L on log axes (means per L pooled
    over Sigma, SEM error bars) with the fitted line A L^(-1/nu_J).

    Parameters
    ----------
    table, ax, dim : as for :func:`plot_vs_sigma`.
    phi_J : float or None, as for :func:`plot_phi_vs_L` (None: fitted).

    Returns
    -------
    Axes (its ``jamming_fit`` attribute holds the JammingFit).

    Raises
    ------
    ParameterError
        When the fit is impossible (fewer than 3 sizes with phi_J free, 2 with phi_J fixed).
    """
    fit = jamming_fit(table, dim=dim, phi_J=phi_J)
    ax = new_axes() if ax is None else ax
    _jamming_loglog(ax, ensemble_mean(table, "phi_ms", by=("L",), dim=dim), fit, small=False)
    ax.jamming_fit = fit
    return ax


def _nice_log_ticks(axis, values) -> None:
    """Label a log axis at the given values (2 significant figures), without the default minor labels,
    which clutter an axis spanning less than a decade."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    values = sorted({float(f"{v:.2g}") for v in values if v > 0})
    axis.set_major_locator(FixedLocator(values))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_locator(NullLocator())


def _jamming_loglog(ax: Axes, pooled: pd.DataFrame, fit: JammingFit, small: bool) -> None:
    d = fit.phi_J - pooled["mean"].to_numpy()
    L = pooled["L"].to_numpy(dtype=float)
    ok = d > 0
    ax.errorbar(
        L[ok],
        d[ok],
        yerr=_arr(pooled["sem"].fillna(0.0))[ok],
        color="k",
        marker="o",
        ms=3,
        lw=0,
        elinewidth=1,
        capsize=1.5,
    )
    Ls = np.geomspace(L.min(), L.max(), 50)
    ax.plot(
        Ls,
        fit.A * Ls ** (-1.0 / fit.nu_J),
        color="C3",
        lw=1,
        label=rf"slope $-1/\nu_J = {-1.0 / fit.nu_J:.2f}$, $\nu_J = {fit.nu_J:.2g} \pm {fit.nu_J_err:.1g}$",
    )
    ax.set_xscale("log")
    ax.set_yscale("log")
    _nice_log_ticks(ax.xaxis, L)
    if ok.any():
        _nice_log_ticks(ax.yaxis, np.geomspace(d[ok].min(), d[ok].max(), 3))
    size = "small" if small else None
    ax.set_xlabel(LABELS["L"], fontsize=size)
    ax.set_ylabel(
        r"$\phi_J - \phi_{\rm ms}$" + ("" if fit.fixed_phi_J else r", $\phi_J$ fitted"), fontsize=size
    )
    if small:
        ax.tick_params(labelsize="x-small")
    ax.legend(fontsize="x-small" if small else "small", frameon=False)


def plot_ratio_vs_sigma(
    table: pd.DataFrame, which: str = "fabric", ax: Axes | None = None, dim: int | None = None
) -> Axes:
    """Fig. 6(b) (``which="stress"``: sigma_xy/sigma_yy) or 6(f) (``"fabric"``: R_xy/R_yy) against Sigma,
    one colour per L, with the fitted line -a Sigma (and, for the stress, the force-balance line -Sigma).

    Returns
    -------
    Axes (its ``slope_fit`` attribute holds the SlopeFit over every L).
    """
    column = {"stress": "stress_ratio_xy", "fabric": "fabric_ratio_xy"}.get(which)
    if column is None:
        raise ParameterError(f"which must be 'stress' or 'fabric' (got {which!r})")
    ax = plot_vs_sigma(table, column, ax=ax, dim=dim)
    t = select(table, (column,), dim=dim)
    fit = ratio_slope(t, column, dim=dim)
    ax.slope_fit = fit
    s = np.linspace(0.0, float(t["sigma"].max()), 50)
    ax.plot(
        s, -fit.a * s, color="k", lw=1, ls="--", label=rf"$-a\Sigma$, $a = {fit.a:.3f} \pm {fit.a_err:.3f}$"
    )
    if which == "stress":
        ax.plot(s, -s, color="0.5", lw=1, ls=":", label=r"$-\Sigma$")
    ax.legend(fontsize="small", frameon=False)
    return ax


def figure5(table: pd.DataFrame, dim: int | None = None, phi_J: float | None = None) -> Figure:
    """Fig. 5: (a) phi_ms vs Sigma per L, (b) phi_ms vs L per Sigma with phi_J dashed, and (inset of (b) in
    the paper, here a panel of its own so that it never hides data) phi_J - phi_ms vs L on log axes with the
    fitted slope -1/nu_J. Panel (inset) is left out when the jamming fit is impossible."""
    try:
        jamming_fit(table, dim=dim, phi_J=phi_J)
        with_fit = True
    except ParameterError:
        with_fit = False
    ncol = 3 if with_fit else 2
    fig = Figure(figsize=(3.8 * ncol, 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, ncol)
    plot_phi_vs_sigma(table, ax=axes[0], dim=dim)
    plot_phi_vs_L(table, ax=axes[1], dim=dim, phi_J=phi_J, inset=False)
    tags = ["(a)", "(b)"]
    if with_fit:
        plot_jamming_loglog(table, ax=axes[2], dim=dim, phi_J=phi_J)
        tags.append("(b, inset)")
    for axis, tag in zip(axes, tags):
        axis.set_title(tag, loc="left", fontsize="medium")
    return fig


def figure6(table: pd.DataFrame, dim: int | None = None) -> Figure:
    """The ensemble panels of Fig. 6: top row stress (b: sigma_xy/sigma_yy, c: lambda_x, d: lambda_z),
    bottom row fabric (f: R_xy/R_yy, g: rho_x, h: rho_z); the z panels only in 3D."""
    t = select(table, dim=dim)
    if "dim" in t.columns and len(t):
        three = int(t["dim"].iloc[0]) == 3
    else:  # no dim column: 3D when lambda_z was measured
        three = "lambda_z" in t.columns and bool(np.isfinite(t["lambda_z"].astype(float)).any())
    ncol = 3 if three else 2
    fig = Figure(figsize=(3.6 * ncol, 6.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, ncol, squeeze=False)
    plot_ratio_vs_sigma(t, "stress", ax=axes[0, 0])
    plot_vs_sigma(t, "lambda_x", ax=axes[0, 1])
    plot_ratio_vs_sigma(t, "fabric", ax=axes[1, 0])
    plot_vs_sigma(t, "rho_x", ax=axes[1, 1])
    tags = [["(b)", "(c)"], ["(f)", "(g)"]]
    if three:
        plot_vs_sigma(t, "lambda_z", ax=axes[0, 2])
        plot_vs_sigma(t, "rho_z", ax=axes[1, 2])
        tags = [["(b)", "(c)", "(d)"], ["(f)", "(g)", "(h)"]]
    for r in range(2):
        for c in range(ncol):
            axes[r, c].set_title(tags[r][c], loc="left", fontsize="medium")
    return fig


__all__ = [
    "LABELS",
    "figure5",
    "figure6",
    "new_axes",
    "plot_jamming_loglog",
    "plot_phi_vs_L",
    "plot_phi_vs_sigma",
    "plot_ratio_vs_sigma",
    "plot_vs_sigma",
]
