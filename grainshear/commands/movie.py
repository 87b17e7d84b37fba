"""``grainshear movie``: animate the frames of a recorded run, strain and force residual in each title.

grainshear run --dim 2 --L 10 --sigma 0.1 --seed 1 --out runs/m --frames-every-strain 0.005
grainshear movie runs/m --out run.mp4          # .gif instead (with a message) when ffmpeg is missing
grainshear movie runs/m --out run.gif --fps 12 --every 2
"""

from __future__ import annotations

import os

from ..atomic import check_writable_file
from ..errors import ParameterError
from .args import add_drawing_flags, add_view_arguments, drawing_options, note

#: the layers a movie's frames can leave out
MOVIE_FLAGS = ("forces", "rattlers", "legend")


#: the line of ``grainshear --help`` that names ``grainshear movie``
SUMMARY = "animate a recorded run (mp4 with ffmpeg, else gif)"


def add_arguments(p) -> None:
    p.add_argument("run_dir", metavar="RUN_DIR", help="run directory with frames.csv and frames/")
    p.add_argument("--out", default=None, help="movie file (.mp4, .gif, ...; default RUN_DIR/run.mp4)")
    p.add_argument("--fps", type=float, default=8.0, help="frames per second (default 8)")
    p.add_argument("--dpi", type=float, default=120.0, help="resolution (default 120)")
    p.add_argument("--every", type=int, default=1, help="use every EVERY-th frame (the last is always used)")
    p.add_argument("--width", type=float, default=3.4, help="picture width in inches (default 3.4)")
    add_drawing_flags(p, MOVIE_FLAGS)
    add_view_arguments(p)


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
        note("movie", f"no ffmpeg writer found; writing a GIF instead: {path}")
    with paper_style():
        written = write_movie(
            args.run_dir,
            out,
            fps=args.fps,
            dpi=args.dpi,
            every=args.every,
            width=args.width,
            **drawing_options(args, MOVIE_FLAGS),
        )
    print(written)
    return 0
