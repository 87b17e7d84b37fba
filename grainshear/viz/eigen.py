"""The arrows of Fig. 6(a, e): the eigenvectors of one grain's stress and fabric sums, drawn on a picture of
its packing (:func:`grainshear.viz.draw_packing` with ``eigen``).

:func:`grain_tensors` sums a grain's contacts (the single-grain terms of Eqs. 8 and 9: stress in p D^d,
fabric dimensionless); :func:`draw_eigen` draws their eigenvectors and the angle theta' from the
compression direction. Lengths in D (units: D = m = p = 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib import patheffects
from matplotlib.patches import FancyArrowPatch

from ..errors import ParameterError
from ..measure.contacts import Contacts
from ..measure.tensors import internal_anisotropy
from .style import COLORS


@dataclass(frozen=True)
class GrainTensors:
    """Stress and fabric sums of one grain over its contacts (the single-grain terms of Eqs. 8 and 9).

    Attributes
    ----------
    stress : (dim, dim) float64, sum_c r_a F_b over the grain's contacts, r = r_i - r_c the branch vector
        from the contact partner to the grain and F the force on the grain; in p D^d. Symmetric for central
        forces; its trace is positive for repulsive contacts.
    fabric : (dim, dim) float64, sum_c n_a n_b, n = r / |r|; dimensionless, trace = number of contacts.
    n_contacts : int, grain-grain plus grain-wall contacts of the grain.
    """

    stress: np.ndarray
    fabric: np.ndarray
    n_contacts: int


def grain_tensors(contacts: Contacts, i: int, walls: bool = True) -> GrainTensors:
    """Stress and fabric sums of grain ``i``, as drawn in Fig. 6(a, e).

    Parameters
    ----------
    contacts : Contacts, from :func:`grainshear.measure.find_contacts`.
    i : int, the grain, 0 <= i < N.
    walls : bool, include the grain's contacts with the plate and the floor (default True; a grain in the
        bulk has none, so this only matters next to a wall).

    Returns
    -------
    GrainTensors.

    Raises
    ------
    ParameterError
        If ``i`` is not a grain index.

    Notes
    -----
    A grain-grain contact (i, j) is stored once with branch r_i - r_j and the force on i; seen from j the
    branch and the force both change sign, so r_a F_b is the same for both grains.
    """
    N = contacts.N
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= int(i) < N:
        raise ParameterError(f"grain must be an integer in [0, {N - 1}] (got {i!r})")
    i = int(i)
    dim = contacts.dim
    groups = [contacts.grain] + (list(contacts.boundary_groups) if walls else [])
    stress = np.zeros((dim, dim))
    fabric = np.zeros((dim, dim))
    n = 0
    for k, g in enumerate(groups):
        sel = (g.i == i) | ((g.j == i) if k == 0 else np.zeros(g.n, dtype=bool))
        if not sel.any():
            continue
        r, F = g.branch[sel], g.force[sel]
        stress += r.T @ F
        u = r / np.sqrt((r**2).sum(axis=1))[:, None]
        fabric += u.T @ u
        n += int(sel.sum())
    return GrainTensors(stress=0.5 * (stress + stress.T), fabric=fabric, n_contacts=n)


def draw_eigen(ax, contacts: Contacts, gi: int, eigen: str, diameter: float, centre: np.ndarray) -> None:
    """Draw on ``ax`` the eigenvectors of grain ``gi``'s stress and/or fabric sums (``eigen`` "stress",
    "fabric" or "both"; :func:`grain_tensors`, x-y block) as double arrows of length proportional to the
    eigenvalues about its ``centre`` (x, y in D; ``diameter`` in D), the compression direction
    (x - y)/sqrt(2) dashed, and a box with the angle theta' of the larger eigenvector from it, as in
    Fig. 6(a, e). The arrows are tagged by gid "eigen-stress" and "eigen-fabric"."""
    info = []
    T = grain_tensors(contacts, gi)
    kinds = ["stress", "fabric"] if eigen == "both" else [eigen]
    rad = 0.5 * diameter
    comp = np.array([1.0, -1.0]) / math.sqrt(2.0)
    ax.plot(
        [centre[0] - 2.2 * rad * comp[0], centre[0] + 2.2 * rad * comp[0]],
        [centre[1] - 2.2 * rad * comp[1], centre[1] + 2.2 * rad * comp[1]],
        ls=(0, (3, 2)),
        lw=0.7,
        color="black",
        zorder=4.0,
        gid="compression",
    )
    for kind in kinds:
        M = (T.stress if kind == "stress" else T.fabric)[:2, :2]
        w, v = np.linalg.eigh(M)
        w, v = w[::-1], v[:, ::-1]  # largest first
        if not w[0] > 0:
            continue
        sym = r"\sigma" if kind == "stress" else "R"
        for m in range(2):
            hl = 1.9 * rad * max(w[m], 0.0) / w[0]
            if hl <= 0:
                continue
            d = v[:, m] * hl
            arr = FancyArrowPatch(
                tuple(centre - d),
                tuple(centre + d),
                arrowstyle="<|-|>",
                mutation_scale=7,
                lw=1.3,
                color=COLORS[kind],
                zorder=4.5,
                shrinkA=0,
                shrinkB=0,
                path_effects=[patheffects.withStroke(linewidth=2.8, foreground="white")],
            )
            arr.set_gid(f"eigen-{kind}")
            ax.add_patch(arr)
            tip = centre + d * (1.0 + 0.18 / max(hl, 1e-9) * 2)
            ax.text(
                tip[0],
                tip[1],
                rf"${sym}_{m + 1}$",
                color=COLORS[kind],
                fontsize=7,
                ha="center",
                va="center",
                zorder=6,
                bbox=dict(boxstyle="round,pad=0.08", fc="white", ec="none", alpha=0.8),
            )
        _, theta = internal_anisotropy(M)
        info.append(rf"${sym}$: $\theta' = {math.degrees(theta):.1f}^\circ$")
    if info:
        ax.text(
            0.02,
            0.98,
            f"grain {gi}\n" + "\n".join(info),
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=7,
            zorder=7,
            bbox=dict(boxstyle="round,pad=0.25", fc="white", ec="0.6", lw=0.4),
        )
