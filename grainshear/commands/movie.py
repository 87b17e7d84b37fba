"""``grainshear movie``: animate the frames of a recorded run, strain and force residual in each title.

grainshear run --dim 2 --L 10 --sigma 0.1 --seed 1 --out runs/m --frames-every-strain 0.005
grainshear movie runs/m --out run.mp4          # .gif instead (with a message) when ffmpeg is missing
grainshear movie runs/m --out run.gif --fps 12 --every 2
"""

from __future__ import annotations

import argparse
import os
import sys

from ..atomic import check_writable_file
from ..errors import ParameterError


def add_parser(sub) -> None:
    p = sub.add_parser(
        "movie",
        help="animate a recorded run (mp4 with ffmpeg, else gif)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="run directory with frames.csv and frames/")
    p.add_argument("--out", default=None, help="movie file (.mp4, .gif, ...; default RUN_DIR/run.mp4)")
    p.add_argument("--fps", type=float, default=8.0, help="frames per second (default 8)")
    p.add_argument("--dpi", type=float, default=120.0, help="resolution (default 120)")
    p.add_argument("--every", type=int, default=1, help="use every EVERY-th frame (the last is always used)")
    p.add_argument("--width", type=float, default=3.4, help="picture width in inches (default 3.4)")
    p.add_argument("--no-forces", action="store_true", help="do not draw the contact forces")
    p.add_argument("--no-rattlers", action="store_true", help="do not mark rattlers")
    p.add_argument("--no-legend", action="store_true", help="no legend row")
    p.add_argument(
        "--force-width",
        type=float,
        default=None,
        help="line width in D of a unit contact force (default: 0.07 D per p D^(d-1) for simple shear; "
        "riverbed: the mean force drawn 0.085 D wide)",
    )
    p.add_argument("--view", choices=("slab", "projection"), default="slab", help="3D: a slab or all grains")
    p.add_argument("--slab-z", type=float, default=None, help="3D: slab centre z in D (default L/2)")
    p.add_argument("--slab-width", type=float, default=1.0, help="3D: slab width in D (default 1)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..viz import paper_style, read_run, write_movie
    from ..viz.movie import movie_path

    read_run(args.run_dir)  # bad directory -> ParameterError before anything is written
    out = args.out if args.out is not None else os.path.join(args.run_dir, "run.mp4")
    path = movie_path(out)  # checks the suffix
    check_writable_file(path, "--out")
    if not args.width > 0:
        raise ParameterError(f"--width must be positive (got {args.width})")
    if path != out:
        print(f"grainshear movie: no ffmpeg writer found; writing a GIF instead: {path}", file=sys.stderr)
    with paper_style():
        written = write_movie(
            args.run_dir,
            out,
            fps=args.fps,
            dpi=args.dpi,
            every=args.every,
            width=args.width,
            forces=not args.no_forces,
            rattlers=not args.no_rattlers,
            legend=not args.no_legend,
            force_width=args.force_width,
            view=args.view,
            slab_z=args.slab_z,
            slab_width=args.slab_width,
        )
    print(written)
    return 0
