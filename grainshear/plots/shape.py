"""The shape of P(value) against L: the 10th percentile over the median at each Sigma (:mod:`..analysis.shape`).

An exponential ensemble sits on the dashed line (0.152); ensembles whose small values are rarer (a peak at
value > 0, the paper's L > xi regime below Sigma_c) lie above it.
"""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure

from ..analysis.shape import EXPONENTIAL_Q10
from .style import figure_style, save

__all__ = ["shape_figure"]


def shape_figure(table, stem, formats=("png", "pdf")) -> list[str]:
    """Draw q10/median against L (one line per Sigma, colour by Sigma) and save it as ``stem``.png/.pdf.

    Parameters
    ----------
    table : DataFrame from :func:`grainshear.analysis.shape.shape_table` (L in D, Sigma dimensionless).
    stem : path without suffix; formats : file suffixes.

    Returns
    -------
    list of str, the files written.
    """
    t = table.dropna(subset=["q10_over_median"])
    with figure_style():
        fig = Figure(figsize=(4.6, 3.4), layout="constrained")
        ax = fig.add_subplot()
        sig = sorted(t["sigma"].unique())
        colors = dict(zip(sig, np.linspace(0.1, 0.9, max(len(sig), 1))))
        cm = mpl.colormaps["viridis"]
        for s in sig:
            g = t[t["sigma"] == s].sort_values("L")
            ax.errorbar(g["L"], g["q10_over_median"], yerr=g["q10_err"], marker="o", ms=3, lw=1,
                        color=cm(colors[s]), label=f"{s:g}")  # fmt: skip
        ax.axhline(EXPONENTIAL_Q10, ls="--", color="0.4", lw=1, label="exponential")
        ax.set_xscale("log")
        ax.set_xticks(sorted(int(v) for v in t["L"].unique()))
        ax.xaxis.set_major_formatter(mpl.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(mpl.ticker.NullFormatter())
        ax.set_xlabel("L (D)")
        ax.set_ylabel("10th percentile / median")
        ax.legend(title="Sigma", fontsize=6, title_fontsize=7, ncol=2, frameon=False)
        return save(fig, stem, formats)
