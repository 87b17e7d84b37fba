"""Pictures, movies and run logs of grainshear packings.

:func:`draw_packing` draws one packing (grains to scale, force chains, rattlers, floor and plate, Fig. 6a/e
arrows); :func:`write_movie` animates the frames of a recorded run and :func:`plot_run_log` plots its log
(runs are recorded by :func:`grainshear.io.record_run`; :func:`read_run` and :func:`read_log` read them
back). This package reads and draws only. Units: D = m = p = 1.
"""

from ..io.runs import RunFrames, read_log, read_run
from .eigen import GrainTensors, grain_tensors
from .movie import ffmpeg_available, movie_path, write_movie
from .packing import draw_packing
from .runlog import plot_run_log
from .style import paper_style, save_figure

__all__ = [
    "GrainTensors",
    "RunFrames",
    "draw_packing",
    "ffmpeg_available",
    "grain_tensors",
    "movie_path",
    "paper_style",
    "plot_run_log",
    "read_log",
    "read_run",
    "save_figure",
    "write_movie",
]
