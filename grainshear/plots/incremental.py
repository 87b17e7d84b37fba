"""The incremental protocol's figure: per-step <Delta gamma_ms>(Sigma) and cumulative <gamma>(Sigma) per L,
beside the single-step <gamma_ms>(Sigma) at the same (Sigma, L).

Drawn from per-(Sigma, L) tables as :func:`grainshear.analysis.ensemble_stats` gives them (columns sigma, L,
mean, mean_err, flag_censored), e.g. of :func:`grainshear.analysis.incremental.path_observations` of a
sweep's :func:`~grainshear.sweep.load_increments`. Strains dimensionless; L in D. No pyplot state is touched.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..errors import ParameterError
from .labels import tidy_log_axis
from .style import MARKERS, figure_style, new_figure, size_colours

_COLUMNS = ("sigma", "L", "mean", "mean_err")


def _draw(ax, points: pd.DataFrame, colours, filled: bool, label: str) -> None:
    p = points[np.isfinite(points["mean"].astype(float)) & (points["mean"].astype(float) > 0)]
    for k, (L, g) in enumerate(p.groupby("L")):
        g = g.sort_values("sigma")
        err = g["mean_err"].astype(float).to_numpy()
        flagged = (
            g["flag_censored"].astype(bool).to_numpy() if "flag_censored" in g else np.zeros(len(g), bool)
        )
        c = colours[L]
        ax.errorbar(
            g["sigma"].astype(float),
            g["mean"].astype(float),
            yerr=np.where(np.isfinite(err), err, 0.0),
            color=c,
            ls="-" if filled else ":",
            marker=MARKERS[k % len(MARKERS)],
            ms=3.5,
            mfc=c if filled else "none",
            label=f"{label} L = {int(L)}",
        )
        if flagged.any():  # points whose mean rests on a censored fraction above the flag: ringed
            ax.scatter(g["sigma"].to_numpy(float)[flagged], g["mean"].to_numpy(float)[flagged], s=40,
                       facecolors="none", edgecolors="0.4", linewidths=0.6, zorder=3)  # fmt: skip


def fig_incremental(
    steps: pd.DataFrame,
    cumulative: pd.DataFrame,
    single: pd.DataFrame | None = None,
    fig: Figure | None = None,
    *,
    obs: str = r"\gamma_{\rm ms}",
    sigma_step: float | None = None,
) -> Figure:
    """Two panels: (a) the per-step <Delta gamma_ms>(Sigma) per L; (b) the cumulative <gamma_ms>(Sigma) of
    the incremental paths (filled, solid) per L beside the single-step <gamma_ms>(Sigma) (open, dotted).

    Parameters
    ----------
    steps, cumulative : per-(Sigma, L) tables (columns sigma, L, mean, mean_err, optionally flag_censored) of
        the step increments and of the cumulative strain.
    single : the same table of the single-step protocol, or None.
    fig : Figure or None (a new two-panel Agg figure).
    obs : the observable's symbol (mathtext, no dollars); riverbed r"\\delta_{\\rm ms}".
    sigma_step : float or None, named in panel (a)'s title.

    Returns
    -------
    Figure. Points whose mean is infinite or not positive are left out; a ring marks points whose censored
    fraction is above the flag of :func:`~grainshear.analysis.ensemble_stats`.
    """
    for name, t in (("steps", steps), ("cumulative", cumulative), ("single", single)):
        if t is not None:
            missing = [c for c in _COLUMNS if c not in t]
            if missing:
                raise ParameterError(f"{name}: needs the columns {', '.join(missing)}")
    Ls = set(steps["L"]) | set(cumulative["L"]) | (set(single["L"]) if single is not None else set())
    with figure_style():
        fig = new_figure(ncols=2, width=7.4) if fig is None else fig
        ax_a, ax_b = fig.subplots(1, 2)
        colours = size_colours(Ls)
        _draw(ax_a, steps, colours, True, "incr.")
        _draw(ax_b, cumulative, colours, True, "incr.")
        if single is not None:
            _draw(ax_b, single, colours, False, "single")
        for ax in (ax_a, ax_b):
            ax.set_yscale("log")
            tidy_log_axis(ax.yaxis)
            ax.set_xlabel(r"$\Sigma$")
        ax_a.set_ylabel(rf"$\langle \Delta {obs} \rangle$ per step")
        ax_b.set_ylabel(rf"$\langle {obs} \rangle$")
        ax_a.set_title(
            "(a) per-step increment" + (rf", $\Delta\Sigma = {sigma_step:g}$" if sigma_step else ""),
            fontsize=7,
        )
        ax_b.set_title("(b) cumulative (filled) and single-step (open)", fontsize=7)
        ax_a.legend(fontsize=5.5)
        ax_b.legend(fontsize=5.5, ncols=2 if single is not None else 1)
    return fig
