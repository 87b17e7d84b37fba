"""Movies of a recorded run: one :func:`~grainshear.viz.draw_packing` picture per frame, with the strain and
the force residual in each frame's title.

MP4 (and the other video containers) go through matplotlib's ffmpeg writer; without ffmpeg, the movie is
written as an animated GIF through Pillow instead, and the path written is returned so the caller can say so.
"""

from __future__ import annotations

import logging
import os

import numpy as np
from matplotlib import animation

from ..atomic import atomic_path
from ..errors import ParameterError
from ..io.runs import read_run
from .packing import default_force_width, draw_packing

log = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm")
GIF_SUFFIX = ".gif"


def ffmpeg_available() -> bool:
    """True when matplotlib can find an ffmpeg executable (rcParams["animation.ffmpeg_path"])."""
    return animation.writers.is_available("ffmpeg")


def movie_path(out, ffmpeg: bool | None = None) -> str:
    """The file a movie asked for as ``out`` will be written to: ``out`` itself, or, for a video suffix
    without ffmpeg, the same name with ``.gif``.

    Raises
    ------
    ParameterError
        For a suffix that is neither a video container nor .gif.
    """
    out = os.fspath(out)
    root, ext = os.path.splitext(out)
    ext = ext.lower()
    if ext == GIF_SUFFIX:
        return out
    if ext not in VIDEO_SUFFIXES:
        raise ParameterError(
            f"movie file must end in {GIF_SUFFIX} or one of {', '.join(VIDEO_SUFFIXES)} (got {out!r})"
        )
    if ffmpeg is None:
        ffmpeg = ffmpeg_available()
    return out if ffmpeg else root + GIF_SUFFIX


def sci_tex(x: float, digits: int = 2) -> str:
    """``x`` as mathtext: 2.84\\times10^{-1} (no $ signs); "--" for nan."""
    if not np.isfinite(x):
        return "--"
    if x == 0:
        return "0"
    e = int(np.floor(np.log10(abs(x))))
    m = x / 10.0**e
    if round(abs(m), digits - 1) >= 10.0:
        m, e = m / 10.0, e + 1
    return rf"{m:.{digits - 1}f}\times10^{{{e}}}"


def _y_range(files) -> tuple[float, float]:
    """(bottom, top) in D that holds every frame: floor to the highest plate (or bed surface) of the run."""
    lo, hi = np.inf, -np.inf
    for f in files:
        with np.load(f, allow_pickle=False) as z:
            floor, plate_pos, off = z["floor_pos"], z["plate_pos"], z["plate_offsets"]
            lo = min(lo, float(floor[:, 1].min()) - 0.5 if floor.shape[0] else -0.4)
            if off.shape[0]:
                hi = max(hi, float((plate_pos[1] + off[:, 1]).max()) + 2.3)
            else:
                hi = max(hi, float((z["pos"][:, 1] + 0.5 * z["diam"]).max()) + 0.6)
    return lo, hi


def write_movie(run_dir, out, *, fps: float = 8.0, dpi: float = 120.0, every: int = 1, **draw_kw) -> str:
    """Animate the frames of a run directory written by :func:`~grainshear.io.record_run`.

    Parameters
    ----------
    run_dir : path, the run directory (frames.csv and frames/).
    out : path, the movie; .mp4 (or .mov, .avi, .mkv, .webm, .m4v) needs ffmpeg, .gif needs only Pillow.
        A video asked for without ffmpeg is written as .gif next to it (see :func:`movie_path`).
    fps : float, frames per second of the movie.
    dpi : float, resolution; the picture is ``draw_kw.get("width", 3.4)`` inches wide.
    every : int, use every ``every``-th frame (the last frame, the final state, is always used).
    **draw_kw : passed to :func:`~grainshear.viz.draw_packing` (forces, rattlers, view, slab_z, ...); the
        y range and the force-line scale are fixed over the run so that the picture does not jump.

    Returns
    -------
    str, the path written.

    Raises
    ------
    ParameterError
        For a run directory without frames, an unknown suffix or bad options.
    """
    frames = read_run(run_dir)
    for name, val in (("fps", fps), ("dpi", dpi)):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not val > 0:
            raise ParameterError(f"{name} must be a positive number (got {val!r})")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ParameterError(f"every must be a positive integer (got {every!r})")
    for key in ("ax", "title", "ylim"):
        if key in draw_kw:
            raise ParameterError(f"{key} is set by write_movie, not a draw option here")
    path = movie_path(out)
    if path != os.fspath(out):
        log.info("no ffmpeg writer found: writing %s instead of %s", path, os.fspath(out))
    use = list(range(0, len(frames), every))
    if use[-1] != len(frames) - 1:
        use.append(len(frames) - 1)
    ylim = _y_range([frames.files[k] for k in use])
    sym = r"\gamma" if frames.value_name == "strain" else r"\delta/D"

    def title(k):
        unit = "pD" if frames_dim == 2 else "pD^2"
        return (
            rf"${sym}={frames.value[k]:.4f}$,  residual ${sci_tex(frames.residual[k])}\,{unit}$"
            f"\nframe {k}/{len(frames) - 1}, step {frames.step[k]}"
        )

    first = frames.packing(use[0])
    frames_dim = first.dim
    if draw_kw.get("force_width") is None:  # one scale for the whole movie: that of the final state
        draw_kw["force_width"] = default_force_width(frames.packing(use[-1]))
    fig = draw_packing(first, ylim=ylim, title=title(use[0]), **draw_kw)
    ax = fig.axes[0]
    if path.lower().endswith(GIF_SUFFIX):
        writer = animation.PillowWriter(fps=fps)
    else:
        writer = animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
    with atomic_path(path) as tmp, writer.saving(fig, tmp, dpi):
        for n, k in enumerate(use):
            if n:
                ax.clear()
                draw_packing(
                    frames.packing(k),
                    ax=ax,
                    ylim=ylim,
                    title=title(k),
                    **{kw: v for kw, v in draw_kw.items() if kw != "width"},
                )
            writer.grab_frame()
    return path
