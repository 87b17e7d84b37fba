"""Plot of a run's log CSV: strain, force residual and engine speed against the step count.

The residual panel shows what the MS rule compares with F_tol (the largest net force on a grain or the
plate, in p D^(d-1)); the strain panel shows gamma so far (riverbed: the mean grain displacement, in D).
"""

from __future__ import annotations

import os

import numpy as np
from matplotlib.figure import Figure

from ..errors import ParameterError
from ..io.runs import read_log


def plot_run_log(
    log,
    fig: Figure | None = None,
    *,
    F_tol: float | None = None,
    title: str | None = None,
    width: float = 3.4,
) -> Figure:
    """Three stacked panels against the step: strain, residual (log scale), steps per second.

    Parameters
    ----------
    log : path of a log CSV written by :func:`~grainshear.io.record_run`, or the dict of
        :func:`~grainshear.viz.read_log`.
    fig : Figure or None, drawn into (cleared first); None makes a new one ``width`` inches wide.
    F_tol : float or None, the force tolerance of the MS rule, drawn as a dashed line (p D^(d-1)).
    title : str or None, default: the file's name.

    Returns
    -------
    matplotlib.figure.Figure with three Axes.

    Raises
    ------
    ParameterError
        For an unreadable or empty log.
    """
    name = None
    if not isinstance(log, dict):
        name = os.path.basename(os.fspath(log))
        log = read_log(log)
    if not len(log.get("step", ())):
        raise ParameterError("the log has no rows to plot")
    vname = log.get("value_name", "strain")
    step = log["step"]
    if fig is None:
        fig = Figure(figsize=(width, 0.9 * width))
    else:
        fig.clear()
    axs = fig.subplots(
        3, 1, sharex=True, gridspec_kw=dict(hspace=0.08, left=0.17, right=0.96, top=0.93, bottom=0.12)
    )
    axs[0].plot(step, log[vname], color="#2166ac", lw=1.0)
    axs[0].set_ylabel(r"$\gamma$" if vname == "strain" else r"$\delta/D$")
    res = np.where(log["residual"] > 0, log["residual"], np.nan)
    axs[1].semilogy(step, res, color="#b2182b", lw=0.9)
    if F_tol is not None:
        axs[1].axhline(F_tol, ls="--", lw=0.7, color="black")
        axs[1].text(step[0], F_tol, r" $F_{\rm tol}$", va="bottom", ha="left", fontsize=7)
    axs[1].set_ylabel(r"residual / $pD^{d-1}$")
    if "steps_per_second" in log:
        axs[2].plot(step, log["steps_per_second"], color="0.3", lw=0.9)
    axs[2].set_ylabel("steps / s")
    axs[2].set_xlabel("step")
    axs[2].ticklabel_format(axis="both", style="sci", scilimits=(-3, 4), useMathText=True)
    for ax in axs:
        ax.tick_params(direction="in", top=True, right=True, labelsize=7)
        ax.yaxis.label.set_size(8)
    axs[2].xaxis.label.set_size(8)
    t = title if title is not None else (name or "")
    if t:
        axs[0].set_title(t, fontsize=8, pad=3)
    return fig
