"""The joint confidence regions of the critical values, (Sigma_c, nu) and (Sigma_c, beta/nu), with a point marked.

Drawn from :func:`grainshear.analysis.joint_region` (Delta chi^2 of the pair, the third value profiled out, on
the fit's primary window): the 68 % and 95 % regions of two parameters (Delta chi^2 < 2.30 and 5.99), the
best fit, and a given point (e.g. the paper's values). Dimensionless axes. Save with :func:`~.style.save`
(PNG and PDF).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..analysis.consistency import joint_region
from ..analysis.intervals import chi2_threshold
from ..errors import ParameterError
from .labels import labels
from .style import figure_style, new_figure

__all__ = ["PAIRS", "fig_confidence_regions"]

#: the two panels
PAIRS = (("sigma_c", "nu"), ("sigma_c", "beta_over_nu"))


def _symbol(name: str, lab) -> str:
    return {"sigma_c": f"${lab.sigma}_c$", "nu": r"$\nu$", "beta_over_nu": r"$\beta/\nu$"}[name]


def fig_confidence_regions(
    fit,
    point: dict | None = None,
    fig: Figure | None = None,
    *,
    geometry: str = "shear2d",
    regions: dict | None = None,
    n: int = 25,
    point_label: str = "paper",
) -> Figure:
    """Two panels: the joint 68 % and 95 % regions of (Sigma_c, nu) and (Sigma_c, beta/nu), a point marked.

    Parameters
    ----------
    fit : FitResult (needs its profile intervals: ``fit_critical`` computes them).
    point : dict, optional
        ``{"sigma_c": ..., "nu": ..., "beta_over_nu": ...}`` to mark (a star), e.g. the paper's values.
    fig : Figure, optional (a new one, two panels side by side).
    geometry : "shear3d", "shear2d" or "riverbed" (symbols).
    regions : dict, optional
        ``{pair: DataFrame}`` from :func:`~grainshear.analysis.joint_region`, to draw without recomputing.
    n : int
        Grid points per axis when computing the regions.
    point_label : str
        Legend text of ``point``.

    Returns
    -------
    Figure with two Axes.
    """
    if fit.profile_ci is None:
        raise ParameterError("the fit has no profile intervals to draw regions from")
    lab = labels(geometry)
    t68, t95 = chi2_threshold(0.6827, 2), chi2_threshold(0.95, 2)
    with figure_style():
        fig = fig or new_figure(ncols=2)
        axes = fig.subplots(1, 2)
        for ax, pair in zip(axes, PAIRS):
            tab = regions[pair] if regions is not None and pair in regions else joint_region(fit, pair, n=n)
            xs = np.unique(tab[pair[0]])
            ys = np.unique(tab[pair[1]])
            Z = tab.pivot(index=pair[1], columns=pair[0], values="delta_chi2").loc[ys, xs].to_numpy()
            ax.contourf(xs, ys, Z, levels=[0, t68, t95], colors=["#6a8fc7", "#c8d6ee"])
            ax.contour(xs, ys, Z, levels=[t68, t95], colors=["#24467a", "#6a8fc7"], linewidths=0.8)
            ax.plot(getattr(fit, pair[0]), getattr(fit, pair[1]), "o", color="k", ms=3.5, label="best fit")
            if point is not None:
                ax.plot(point[pair[0]], point[pair[1]], "*", color="#c0392b", ms=8, label=point_label)
            ax.set_xlabel(_symbol(pair[0], lab))
            ax.set_ylabel(_symbol(pair[1], lab))
        axes[0].legend(loc="best", frameon=False, title="68 %, 95 % regions", title_fontsize=6.5)
    return fig
