"""Figures of the paper drawn from tables: the critical scaling of <gamma_ms>^-1 (:mod:`.figures`: Figs. 2-4,
7-10) and the microstructure of MS packings (:mod:`.microstructure`: Figs. 5, 6), the joint confidence regions of the critical values
(:mod:`.confidence`), in one style
(:mod:`.style`). Every function draws on an Agg canvas without pyplot and returns its Axes or Figure.
"""

from .confidence import fig_confidence_regions
from .figures import (
    GEOMETRY_LABELS,
    critical_values,
    fig2ab_distribution,
    fig2c_mean_strain,
    fig2d_collapse,
    fig7_single_branch,
    fig8_window_scan,
    fig10_constant_ltilde,
    fig_y_vs_sigma,
)
from .microstructure import figure5, figure6
from .style import figure_style, new_axes, new_figure, save

__all__ = [
    "GEOMETRY_LABELS",
    "critical_values",
    "fig2ab_distribution",
    "fig2c_mean_strain",
    "fig2d_collapse",
    "fig7_single_branch",
    "fig8_window_scan",
    "fig10_constant_ltilde",
    "fig_confidence_regions",
    "fig_y_vs_sigma",
    "figure5",
    "figure6",
    "figure_style",
    "new_axes",
    "new_figure",
    "save",
]
