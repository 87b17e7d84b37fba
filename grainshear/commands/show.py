"""``grainshear show``: draw a packing (grains, force chains, rattlers, walls) or plot a run's log CSV.

grainshear show runs/x/final.npz --out final.png
grainshear show runs/x/final.npz --eigen both --zoom 3 --out grain.png     # Fig. 6a/e arrows
grainshear show runs/3d/final.npz --slab-z 4 --slab-width 1.2 --out slab.png
grainshear show runs/x/log.csv --out log.png
"""

from __future__ import annotations

import os

from ..atomic import check_writable_file
from ..errors import ParameterError
from .args import (
    DRAWING_FLAGS,
    add_drawing_flags,
    add_view_arguments,
    drawing_options,
)

#: Picture formats matplotlib writes without extra software.
OUT_SUFFIXES = (".png", ".pdf", ".svg", ".eps", ".jpg", ".jpeg", ".tif", ".tiff", ".webp")


#: the line of ``grainshear --help`` that names ``grainshear show``
SUMMARY = "draw a packing with its force chains, or plot a run log"


def add_arguments(p) -> None:
    p.add_argument("file", metavar="PACKING.npz|LOG.csv", help="a packing file or a run's log CSV")
    p.add_argument(
        "--out", default=None, help="picture to write (.png, .pdf, .svg, ...; default: FILE with .png)"
    )
    p.add_argument("--dpi", type=float, default=200.0, help="resolution of raster pictures (default 200)")
    p.add_argument(
        "--width", type=float, default=3.4, help="figure width in inches (default 3.4, one column)"
    )
    p.add_argument(
        "--png-colors",
        type=int,
        default=None,
        metavar="N",
        help="write a palette PNG of N <= 256 colours (a third of the size; default: full colour)",
    )
    p.add_argument("--title", default=None, help="title (default: dim, L, N, Sigma and stage; '' for none)")
    g = p.add_argument_group("packing pictures")
    add_drawing_flags(g, DRAWING_FLAGS)
    g.add_argument(
        "--eigen",
        choices=("stress", "fabric", "both"),
        default=None,
        help="draw one grain's stress/fabric eigenvectors and theta' as in Fig. 6a/e",
    )
    g.add_argument("--grain", type=int, default=None, help="the grain for --eigen/--zoom (default: central)")
    g.add_argument("--zoom", type=float, default=None, help="close-up of half-width ZOOM D around the grain")
    add_view_arguments(g)
    g = p.add_argument_group("log plots")
    g.add_argument(
        "--F-tol",
        dest="F_tol",
        type=float,
        default=None,
        help="draw the MS force tolerance on the residual panel",
    )


def _out_path(args) -> str:
    out = args.out if args.out is not None else os.path.splitext(args.file)[0] + ".png"
    ext = os.path.splitext(out)[1].lower()
    if ext not in OUT_SUFFIXES:
        raise ParameterError(f"--out must end in one of {', '.join(OUT_SUFFIXES)} (got {out!r})")
    check_writable_file(out, "--out")
    if os.path.abspath(out) == os.path.abspath(args.file):
        raise ParameterError("--out would overwrite the input file")
    if not args.dpi > 0 or not args.width > 0:
        raise ParameterError(f"--dpi and --width must be positive (got {args.dpi}, {args.width})")
    if args.png_colors is not None and (ext != ".png" or not 2 <= args.png_colors <= 256):
        raise ParameterError(
            f"--png-colors needs a .png --out and 2 <= N <= 256 (got {args.png_colors}, {out!r})"
        )
    return out


def run(args) -> int:
    from ..io import load_packing
    from ..viz import draw_packing, paper_style, plot_run_log
    from ..viz.style import save_figure

    if not os.path.isfile(args.file):
        raise ParameterError(f"no such file {args.file!r}")
    out = _out_path(args)
    ext = os.path.splitext(args.file)[1].lower()
    with paper_style():
        if ext == ".csv":
            fig = plot_run_log(args.file, F_tol=args.F_tol, title=args.title, width=args.width)
        elif ext == ".npz":
            packing = load_packing(args.file)
            fig = draw_packing(
                packing,
                eigen=args.eigen,
                grain=args.grain,
                zoom=args.zoom,
                **drawing_options(args, DRAWING_FLAGS),
                title=args.title,
                width=args.width,
            )
        else:
            raise ParameterError(f"show draws a packing (.npz) or a run log (.csv), not {args.file!r}")
        save_figure(fig, out, dpi=args.dpi, png_colors=args.png_colors)  # complete or absent
    print(out)
    return 0
