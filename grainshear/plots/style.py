"""Figure style of the paper figures: serif text with STIX mathematics, ticks inside, one colour per L.

The style is a set of rcParams applied as a context (:func:`figure_style`), never to the global rcParams, so
that importing grainshear changes nothing in a user's own plots. Figures are made without pyplot
(:func:`new_figure`), on an Agg canvas, so that no display is needed.
"""

from __future__ import annotations

import contextlib
import os

import matplotlib as mpl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..viz.style import RC as _PICTURE_RC
from ..viz.style import save_figure

#: rcParams of the paper figures: the packing pictures' journal style (8 pt text, thin frames), with a
#: little more room for the figure panels of a report page (9 pt labels).
RC = {
    **_PICTURE_RC,
    "font.size": 8.5,
    "axes.labelsize": 9.0,
    "axes.titlesize": 9.0,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "xtick.top": True,
    "ytick.right": True,
    "xtick.minor.visible": False,
    "legend.fontsize": 7.0,
    "legend.handlelength": 1.6,
    "lines.linewidth": 1.0,
    "lines.markersize": 4.0,
    "errorbar.capsize": 1.8,
    "savefig.dpi": 150,
}

#: width of one panel in inches (a journal column is 3.4 in)
PANEL_WIDTH = 3.4
#: height of one panel in inches
PANEL_HEIGHT = 2.8
#: markers cycled over Sigma values where colour is taken by L (or the other way round)
MARKERS = ("o", "s", "^", "v", "D", "<", ">", "p", "h", "*", "X", "P")


@contextlib.contextmanager
def figure_style():
    """Context manager: draw (and save) figures with :data:`RC`.

    Examples
    --------
    >>> with figure_style():
    ...     ax = new_axes()
    >>> float(ax.figure.get_figwidth()) == PANEL_WIDTH
    True
    """
    with mpl.rc_context(RC):
        yield


def new_figure(
    ncols: int = 1, nrows: int = 1, width: float | None = None, height: float | None = None
) -> Figure:
    """A Figure of ``nrows`` x ``ncols`` panels with an Agg canvas and constrained layout (no pyplot).

    Parameters
    ----------
    ncols, nrows : int >= 1, panels across and down (the axes are not created here).
    width, height : float or None, inches; default :data:`PANEL_WIDTH` x ``ncols`` by
        :data:`PANEL_HEIGHT` x ``nrows``.
    """
    fig = Figure(figsize=(width or PANEL_WIDTH * ncols, height or PANEL_HEIGHT * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def new_axes(width: float | None = None, height: float | None = None):
    """One Axes on a new :func:`new_figure`."""
    return new_figure(width=width, height=height).add_subplot()


def size_colours(values, cmap: str = "viridis") -> dict:
    """One colour per value (sorted ascending), dark to light along ``cmap``: the paper's one colour per L.

    Parameters
    ----------
    values : iterable of numbers (e.g. the L of a table).
    cmap : str, a matplotlib colormap name.

    Returns
    -------
    dict value -> RGBA tuple.
    """
    from matplotlib import colormaps

    vals = sorted({v.item() if hasattr(v, "item") else v for v in values})
    cm = colormaps[cmap]
    n = max(len(vals) - 1, 1)
    return {v: cm(0.88 * k / n) for k, v in enumerate(vals)}


def save(fig: Figure, stem, formats=("png", "pdf"), dpi: float | None = None) -> list[str]:
    """Save ``fig`` as ``stem.png`` and ``stem.pdf`` (each atomically: a temporary file, then a rename).

    Parameters
    ----------
    fig : Figure.
    stem : path without suffix.
    formats : file suffixes to write.
    dpi : raster resolution (default :data:`RC` ``savefig.dpi``).

    Returns
    -------
    list of str, the paths written.
    """
    stem = os.fspath(stem)
    engine = fig.get_layout_engine()
    paths = []
    try:
        with figure_style():
            for fmt in formats:
                paths.append(save_figure(fig, f"{stem}.{fmt}", dpi=dpi or RC["savefig.dpi"]))
                # the first draw laid the panels out (constrained layout); the other formats keep that
                # layout instead of computing it again (a fifth of a report's drawing time), so the files agree
                fig.set_layout_engine("none")
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)
    return paths


__all__ = [
    "MARKERS",
    "PANEL_HEIGHT",
    "PANEL_WIDTH",
    "RC",
    "figure_style",
    "new_axes",
    "new_figure",
    "save",
    "size_colours",
]
