"""Figure style of grainshear's pictures: serif text with STIX mathematics, thin frames, small ticks.

The style is applied as a context (:func:`paper_style`), never to the global rcParams, so that importing
grainshear changes nothing in a user's own plots.
"""

from __future__ import annotations

import contextlib
import io
import os

import matplotlib as mpl

from ..atomic import atomic_path
from ..errors import ParameterError

#: rcParams of a physics-journal figure (8 pt text at a 3.4 in column width).
RC = {
    "font.family": "serif",
    "font.serif": ["STIXGeneral", "DejaVu Serif"],
    "mathtext.fontset": "stix",
    "font.size": 8.0,
    "axes.labelsize": 8.0,
    "axes.titlesize": 8.0,
    "axes.linewidth": 0.6,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "xtick.major.size": 2.5,
    "ytick.major.size": 2.5,
    "legend.fontsize": 7.0,
    "legend.frameon": False,
    "savefig.dpi": 200,
    "savefig.bbox": "standard",
}

#: Colours of the picture elements (grey grains so that the red force chains stand out, as in the
#: force-chain pictures of the jamming literature; the Fig. 6a/e arrows in blue and green).
COLORS = {
    "small": "#e3e3e3",
    "large": "#a9a9a9",
    "edge": "#505050",
    "rattler": "#ffffff",
    "wall": "#3c3c3c",
    "force": "#b2182b",
    "stress": "#2166ac",
    "fabric": "#1b7837",
    "load": "#000000",
    "highlight": "#f4a582",
}


@contextlib.contextmanager
def paper_style():
    """Context manager: draw and save figures in grainshear's style.

    Examples
    --------
    >>> from grainshear.viz.style import paper_style
    >>> with paper_style():
    ...     pass  # fig = draw_packing(packing); fig.savefig("packing.png")
    """
    with mpl.rc_context(RC):
        yield


def save_figure(fig, path, dpi: float = 200.0, png_colors: int | None = None) -> str:
    """Save ``fig`` to ``path`` atomically (a temporary file, then a rename), optionally as a palette PNG.

    Parameters
    ----------
    fig : matplotlib Figure.
    path : path; the suffix picks the format (png, pdf, svg, ...).
    dpi : float, resolution of raster formats.
    png_colors : int or None, for .png: quantise to this many colours (2..256, adaptive palette, no
        dithering). Packing pictures are flat colours, so 128-256 colours look the same at a third of the
        size. None keeps full colour.

    Returns
    -------
    str, the path written.
    """
    path = os.fspath(path)
    sfx = os.path.splitext(path)[1]
    ext = sfx.lower()
    if png_colors is not None:
        if ext != ".png":
            raise ParameterError(f"png_colors applies to .png files only (got {path!r})")
        if isinstance(png_colors, bool) or not isinstance(png_colors, int) or not 2 <= png_colors <= 256:
            raise ParameterError(f"png_colors must be an integer in [2, 256] (got {png_colors!r})")
    fmt = {".jpg": "jpeg", ".tif": "tiff"}.get(ext, ext[1:])
    with atomic_path(path) as tmp:
        if png_colors is None:
            fig.savefig(tmp, dpi=dpi, format=fmt)
        else:
            from PIL import Image

            buf = io.BytesIO()
            fig.savefig(buf, dpi=dpi, format="png")
            buf.seek(0)
            with Image.open(buf) as im:
                q = im.convert("RGB").quantize(
                    colors=png_colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
                )
                q.save(tmp, format="PNG", optimize=True)
    return path
