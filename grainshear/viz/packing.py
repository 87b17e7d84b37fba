"""Pictures of one packing: grains to scale, force chains, rattlers, floor and plate, and Fig. 6a/e's arrows
(:mod:`.eigen`).

A 2D packing is drawn as it is, with the periodic images of whatever crosses x = 0 or x = L; a 3D packing as
a slab (the grains whose centres lie within a width of the plane z = z0) or projected whole along z. Lengths
in D, forces in p D^(d-1) (units: D = m = p = 1).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Patch, Rectangle

from ..errors import ParameterError
from ..measure.contacts import Contacts, find_contacts
from ..measure.coordination import find_rattlers
from ..model.state import Packing
from ..status import RunStatus
from .eigen import draw_eigen
from .style import COLORS

EIGEN_CHOICES = (None, "stress", "fabric", "both")
#: Line width in D of a contact force of 1 p D^(d-1) in pictures of simple shear.
SHEAR_FORCE_WIDTH = 0.07
#: Line width in D of the mean grain-grain force where the force unit is not p D^(d-1) (riverbed).
MEAN_FORCE_WIDTH = 0.085
VIEWS = ("slab", "projection")

#: Margins of a figure that draw_packing makes itself, in inches (left, right, bottom, top), and the extra
#: bottom margin of the legend row.
_MARGINS = (0.45, 0.12, 0.36, 0.28)
_LEGEND_IN = 0.20


def _visible_copies(lo: np.ndarray, hi: np.ndarray, L: float, x0: float, x1: float):
    """Periodic copies (shift k L, k in -2..2) of objects spanning [lo, hi] in x that reach the window [x0, x1].

    Returns (index, shift): index (m,) into the objects, shift (m,) in D to add to their x.
    """
    idx, shift = [], []
    for k in (0, -1, 1, -2, 2):
        s = k * L
        vis = np.flatnonzero((lo + s < x1) & (hi + s > x0))
        idx.append(vis)
        shift.append(np.full(vis.size, s))
    return np.concatenate(idx), np.concatenate(shift)


def _wrap(x: np.ndarray, L: float) -> np.ndarray:
    x = np.mod(x, L)
    x[x >= L] -= L
    return x


def _min_image(d: np.ndarray, L: float) -> np.ndarray:
    return d - L * np.round(d / L)


def _check_options(packing, eigen, view, slab_width, force_width, zoom, width):
    if not isinstance(packing, Packing):
        raise ParameterError(f"packing must be a Packing (got {type(packing).__name__})")
    if packing.N == 0:
        raise ParameterError("the packing has no grains to draw")
    if eigen not in EIGEN_CHOICES:
        raise ParameterError(f"eigen must be one of {EIGEN_CHOICES} (got {eigen!r})")
    if view not in VIEWS:
        raise ParameterError(f"view must be one of {VIEWS} (got {view!r})")
    for name, val in (
        ("slab_width", slab_width),
        ("force_width", 1.0 if force_width is None else force_width),
        ("width", width),
    ):
        if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val) or val < 0:
            raise ParameterError(f"{name} must be a non-negative number (got {val!r})")
    if slab_width == 0 or width == 0:
        raise ParameterError("slab_width and width must be > 0")
    if zoom is not None and (not isinstance(zoom, (int, float)) or not zoom > 0):
        raise ParameterError(f"zoom must be a positive half-width in D (got {zoom!r})")


def _default_grain(packing: Packing, rattler: np.ndarray, centre: np.ndarray) -> int:
    """The non-rattler grain closest to ``centre`` (minimum image in x and z)."""
    d = packing.pos - centre[None, :]
    for k in range(0, packing.dim, 2):
        d[:, k] = _min_image(d[:, k], packing.L)
    r2 = (d**2).sum(axis=1)
    r2[rattler] = np.inf
    if not np.isfinite(r2).any():
        r2 = (d**2).sum(axis=1)
    return int(np.argmin(r2))


def default_force_width(packing: Packing, contacts: Contacts | None = None) -> float:
    """Line width in D per force unit that :func:`draw_packing` uses when ``force_width`` is None.

    Simple shear: :data:`SHEAR_FORCE_WIDTH` (forces in p D^(d-1)). Other geometries: the width that draws
    the mean grain-grain contact force :data:`MEAN_FORCE_WIDTH` D wide (SHEAR_FORCE_WIDTH without contacts).
    """
    if packing.meta.get("geometry", "shear") == "shear":
        return SHEAR_FORCE_WIDTH
    c = find_contacts(packing) if contacts is None else contacts
    if c.grain.n == 0:
        return SHEAR_FORCE_WIDTH
    mean = float(np.sqrt((c.grain.force**2).sum(axis=1)).mean())
    return MEAN_FORCE_WIDTH / mean if mean > 0 else SHEAR_FORCE_WIDTH


def _default_title(packing: Packing, z0: float, view: str, slab_width: float) -> str:
    """Dimension, L, N, Sigma and stage; in 3D a second line with the slab (or "projection")."""
    dim, L, N = packing.dim, packing.L, packing.N
    sigma = float(packing.meta.get("sigma", 0.0) or 0.0)
    stage = packing.meta.get("stage", "")
    if stage == "frame":
        vname = packing.meta.get("value_name", "strain")
        sym = r"\gamma" if vname == "strain" else r"\delta/D"
        stage = rf"frame {packing.meta.get('frame', '?')}, ${sym}={float(packing.meta.get(vname, 0.0)):.4g}$"
    else:
        driven = (
            "sheared MS packing" if packing.meta.get("geometry", "shear") == "shear" else "driven MS packing"
        )
        stage = {"prepared": "prepared MS packing", "driven": driven}.get(stage, stage)
        if packing.meta.get("status") not in (None, RunStatus.MS) and stage == driven:
            stage = f"final state, {packing.meta.get('status')}"
    sym = r"\Sigma" if packing.meta.get("geometry", "shear") == "shear" else r"\Sigma'"
    title = ", ".join([f"{dim}D", f"$L={L:g}$", f"$N={N}$", rf"${sym}={sigma:.3g}$"])
    title += f" ({stage})" if stage else ""
    if dim == 3:
        title += "\n" + (
            f"slab $|z-{z0:.3g}|\\leq{slab_width / 2:.3g}$" if view == "slab" else "projected along $z$"
        )
    return title


def draw_packing(
    packing: Packing,
    ax=None,
    *,
    forces: bool = True,
    rattlers: bool = True,
    eigen: str | None = None,
    grain: int | None = None,
    zoom: float | None = None,
    view: str = "slab",
    slab_z: float | None = None,
    slab_width: float = 1.0,
    force_width: float | None = None,
    images: bool = True,
    load: bool = True,
    legend: bool = True,
    title: str | None = None,
    ylim: tuple[float, float] | None = None,
    width: float = 3.4,
    contacts: Contacts | None = None,
) -> Figure:
    """Draw a packing to scale with its contact forces; return the matplotlib Figure.

    Parameters
    ----------
    packing : Packing, 2D or 3D (simple shear or riverbed).
    ax : matplotlib Axes or None; None makes a new Figure (no pyplot, so no GUI backend is needed) of
        ``width`` inches whose height follows the packing's aspect ratio.
    forces : bool, draw every contact force as a line between the centres (grain-grain, grain-plate,
        grain-floor) with width proportional to its magnitude: force chains.
    rattlers : bool, draw rattlers (grains with fewer than d + 1 contacts, removed iteratively; see
        :func:`grainshear.measure.find_rattlers`) hollow.
    eigen : None, "stress", "fabric" or "both": draw the eigenvectors of one grain's stress and/or fabric
        sums (:func:`grain_tensors`, x-y block) as double arrows of length proportional to the eigenvalues,
        the compression direction (x - y)/sqrt(2) dashed and the angle theta' of the larger eigenvector
        from it, as in Fig. 6(a, e).
    grain : int or None, the grain of ``eigen`` (default: the non-rattler grain closest to the centre).
    zoom : float or None, half-width in D of a close-up around ``grain`` (a Fig. 6a-style inset view).
    view : "slab" or "projection" (3D only): the grains whose centres lie within ``slab_width``/2 of the
        plane z = ``slab_z`` (default L/2), or every grain projected along z. Grains are drawn back to front
        (larger z in front), the farther ones lighter.
    slab_z, slab_width : float, in D (3D only).
    force_width : float or None, line width in D of a contact force of one force unit (p D^(d-1); riverbed:
        m g'). Default: :data:`SHEAR_FORCE_WIDTH` = 0.07 D for simple shear, the same for every packing so
        that pictures and movie frames compare (the mean force of an MS packing, about 1.2, is drawn about
        0.08 D wide); for other geometries, whose forces grow with depth, the width that draws the packing's
        mean grain-grain force 0.085 D wide (:func:`default_force_width`)..
    images : bool, draw the periodic images of grains, wall particles and contact lines that cross x = 0
        or x = L (the x extent of the picture is the periodic cell).
    load : bool, draw the load on the plate: -p y_hat and, for Sigma > 0, tau x_hat = Sigma p x_hat.
    legend : bool, a legend row below the axes (only on a figure made here).
    title : str or None, default: dimension, L, N, Sigma and the packing's stage (3D: a second line with
        the slab); "" for none.
    ylim : (float, float) or None, y range in D (default: floor to plate plus room for the load arrows).
    width : float, figure width in inches when ``ax`` is None (3.4 in = one journal column).
    contacts : Contacts or None, precomputed contacts of this packing (default: found here).

    Returns
    -------
    matplotlib.figure.Figure, with artists tagged by gid: "grains", "walls", "forces", "eigen-stress",
    "eigen-fabric". The grains' EllipseCollection holds one offset per drawn disc (periodic images
    included); the forces' LineCollection one segment per drawn line, linewidths in points.

    Raises
    ------
    ParameterError
        For an option out of range, a packing without grains, or invalid contact parameters in its meta.
    """
    _check_options(packing, eigen, view, slab_width, force_width, zoom, width)
    dim, L, N = packing.dim, packing.L, packing.N
    c = find_contacts(packing) if contacts is None else contacts
    if force_width is None:
        force_width = default_force_width(packing, c)
    is_rattler = find_rattlers(c)
    rattler = is_rattler if rattlers else np.zeros(N, dtype=bool)  # the grains drawn hollow
    has_plate = packing.plate_offsets.shape[0] > 0
    plate = packing.plate_particles.copy()
    floor = packing.floor_pos.copy()
    pos = packing.pos.copy()
    for arr in (pos, plate, floor):
        arr[:, 0] = _wrap(arr[:, 0], L)

    # --- 3D: which particles are in the picture, and their depth
    if dim == 3:
        z0 = L / 2.0 if slab_z is None else float(slab_z)
        half = slab_width / 2.0 if view == "slab" else np.inf
        dz_g = _min_image(pos[:, 2] - z0, L)
        dz_p = _min_image(plate[:, 2] - z0, L)
        dz_f = _min_image(floor[:, 2] - z0, L)
        in_g, in_p, in_f = (np.abs(dz_g) <= half), (np.abs(dz_p) <= half), (np.abs(dz_f) <= half)
        span = min(half, L / 2.0)
    else:
        z0 = 0.0
        dz_g, dz_p, dz_f = np.zeros(N), np.zeros(len(plate)), np.zeros(len(floor))
        in_g, in_p, in_f = np.ones(N, bool), np.ones(len(plate), bool), np.ones(len(floor), bool)
        span = 1.0

    # --- the eigen grain (needed for the window when zooming)
    gi = None
    if eigen is not None or zoom is not None:
        if grain is None:
            centre = np.full(dim, L / 2.0)
            top = packing.plate_pos[1] if has_plate else float((pos[:, 1] + 0.5 * packing.diam).max())
            centre[1] = 0.5 * top
            if dim == 3:
                centre[2] = z0
            gi = _default_grain(packing, is_rattler, centre)
        else:
            if isinstance(grain, bool) or not isinstance(grain, (int, np.integer)) or not 0 <= grain < N:
                raise ParameterError(f"grain must be an integer in [0, {N - 1}] (got {grain!r})")
            gi = int(grain)
        if dim == 3:
            in_g[gi] = True

    # --- window
    y_bottom = float(floor[:, 1].min()) - 0.5 if floor.shape[0] else -0.4
    if has_plate:
        y_top = float(plate[:, 1].max()) + 0.5 + (1.8 if load else 0.3)
    else:
        y_top = float((pos[:, 1] + 0.5 * packing.diam).max()) + 0.6
    if ylim is not None:
        y_bottom, y_top = float(ylim[0]), float(ylim[1])
        if not y_top > y_bottom:
            raise ParameterError(f"ylim must be (bottom, top) with top > bottom, in D (got {ylim!r})")
    x0, x1 = 0.0, L
    if zoom is not None:
        cx, cy = pos[gi, 0], pos[gi, 1]
        x0, x1 = cx - zoom, cx + zoom
        y_bottom, y_top = cy - zoom, cy + zoom

    if title is None:
        title = _default_title(packing, z0, view, slab_width)

    # --- figure and the length scale of the axes (points per D) for the force-line widths
    legend_here = legend and ax is None
    if ax is None:
        left, right, bottom, top = _MARGINS
        bottom += _LEGEND_IN if legend_here else 0.0
        top += 0.13 * title.count("\n")
        aw = width - left - right
        ah = aw * (y_top - y_bottom) / (x1 - x0)
        fig = Figure(figsize=(width, ah + bottom + top))
        H = ah + bottom + top
        ax = fig.add_axes([left / width, bottom / H, aw / width, ah / H])
    fig = ax.figure
    ax.set_xlim(x0, x1)
    ax.set_ylim(y_bottom, y_top)
    ax.set_aspect("equal", adjustable="box")
    ax.apply_aspect()
    pts_per_D = ax.get_position().width * fig.get_figwidth() * 72.0 / (x1 - x0)

    def shade(color, dz):
        """Blend towards white with depth behind the plane (3D): the nearest layer in full colour."""
        rgba = np.tile(to_rgba(color), (dz.size, 1))
        if dim == 3:
            f = np.clip((span - dz) / (2.0 * span), 0.0, 1.0)[:, None] * 0.55
            rgba[:, :3] = rgba[:, :3] * (1.0 - f) + f
        return rgba

    def discs(xy, d, face, dz, gid, zorder, edge=COLORS["edge"], lw=0.35):
        r = 0.5 * d
        if images:
            idx, sh = _visible_copies(xy[:, 0] - r, xy[:, 0] + r, L, x0, x1)
        else:
            idx, sh = np.arange(len(xy)), np.zeros(len(xy))
        order = np.argsort(dz[idx], kind="stable")  # back to front
        idx, sh = idx[order], sh[order]
        off = np.column_stack([xy[idx, 0] + sh, xy[idx, 1]])
        coll = EllipseCollection(
            d[idx],
            d[idx],
            np.zeros(idx.size),
            units="xy",
            offsets=off,
            offset_transform=ax.transData,
            facecolors=face[idx],
            edgecolors=edge,
            linewidths=lw,
            zorder=zorder,
        )
        coll.set_gid(gid)
        coll.particle_index = idx  # which particle each disc shows (periodic images repeat it)
        ax.add_collection(coll)
        return coll

    # --- walls
    wall_xy = np.concatenate([plate[in_p], floor[in_f]])
    if wall_xy.shape[0]:
        wall_dz = np.concatenate([dz_p[in_p], dz_f[in_f]])
        # walls are not depth-shaded: they are the same lattice at every z
        discs(
            wall_xy[:, :2],
            np.ones(len(wall_xy)),
            np.tile(to_rgba(COLORS["wall"]), (len(wall_xy), 1)),
            wall_dz,
            "walls",
            1.0,
            edge="#1e1e1e",
        )
    if floor.shape[0] == 0:  # flat no-slip wall at y = 0
        ax.add_patch(
            Rectangle(
                (x0, y_bottom),
                x1 - x0,
                -y_bottom,
                facecolor="#bdbdbd",
                edgecolor="none",
                hatch="////",
                zorder=0.5,
            )
        )
        ax.axhline(0.0, color=COLORS["wall"], lw=0.8, zorder=0.6)

    # --- grains
    large = packing.diam > packing.diam.min() * (1.0 + 1e-6)
    face = np.where(large[:, None], to_rgba(COLORS["large"]), to_rgba(COLORS["small"]))
    if dim == 3:
        face = np.where(large[:, None], shade(COLORS["large"], dz_g), shade(COLORS["small"], dz_g))
    face[rattler] = to_rgba(COLORS["rattler"])
    if gi is not None and eigen is not None:
        face[gi] = to_rgba(COLORS["highlight"])
    gsel = np.flatnonzero(in_g)
    coll = discs(pos[gsel, :2], packing.diam[gsel], face[gsel], dz_g[gsel], "grains", 2.0)
    coll.particle_index = gsel[coll.particle_index]

    # --- contact forces
    if forces:
        segs, mags = [], []
        walls_in = [in_p, in_f]
        for k, g in enumerate([c.grain, c.plate, c.floor]):
            if g.n == 0:
                continue
            keep = in_g[g.i]
            if k == 0:
                keep &= in_g[g.j]
            elif g.j.min() >= 0:  # particle walls: the partner must be in the slab too
                keep &= walls_in[k - 1][g.j]
            a = pos[g.i[keep], :2]
            b = a - g.branch[keep, :2]
            segs.append(np.stack([a, b], axis=1))
            mags.append(np.sqrt((g.force[keep] ** 2).sum(axis=1)))
        if segs:
            seg = np.concatenate(segs)
            mag = np.concatenate(mags)
            lo = seg[:, :, 0].min(axis=1)
            hi = seg[:, :, 0].max(axis=1)
            if images:
                idx, sh = _visible_copies(lo, hi, L, x0, x1)
            else:
                idx, sh = np.arange(len(seg)), np.zeros(len(seg))
            seg = seg[idx].copy()
            seg[:, :, 0] += sh[:, None]
            color = np.array(to_rgba(COLORS["force"]))
            if eigen is not None:  # paler (but opaque: overlapping round caps would show) under the arrows
                color[:3] = 0.5 * color[:3] + 0.5
            lc = LineCollection(
                seg,
                linewidths=force_width * pts_per_D * mag[idx],
                colors=[tuple(color)],
                capstyle="round",
                zorder=3.0,
            )
            lc.set_gid("forces")
            lc.force_magnitude = mag[idx]  # p D^(d-1), one per segment
            ax.add_collection(lc)

    # --- the load on the plate (Fig. 1b): -p y_hat and tau x_hat
    sigma = float(packing.meta.get("sigma", 0.0) or 0.0)
    if load and has_plate and zoom is None:
        y_arrow = float(plate[:, 1].max()) + 0.6
        xm = 0.5 * (x0 + x1)
        ax.add_patch(
            FancyArrowPatch(
                (xm, y_arrow + 1.1),
                (xm, y_arrow),
                arrowstyle="-|>",
                mutation_scale=7,
                lw=0.8,
                color=COLORS["load"],
                zorder=5,
            )
        )
        ax.text(xm + 0.25, y_arrow + 0.55, r"$p$", fontsize=8, va="center", ha="left")
        if sigma > 0:
            xa = x0 + 0.62 * (x1 - x0)
            ax.add_patch(
                FancyArrowPatch(
                    (xa, y_arrow + 0.3),
                    (xa + max(1.0, 0.16 * (x1 - x0)), y_arrow + 0.3),
                    arrowstyle="-|>",
                    mutation_scale=7,
                    lw=0.8,
                    color=COLORS["load"],
                    zorder=5,
                )
            )
            ax.text(xa, y_arrow + 0.85, r"$\tau=\Sigma p$", fontsize=8, va="center", ha="left")

    # --- eigenvectors of one grain (Fig. 6a, e)
    if eigen is not None:
        draw_eigen(ax, c, gi, eigen, packing.diam[gi], pos[gi, :2])

    # --- labels
    ax.set_xlabel(r"$x/D$", labelpad=1.5)
    ax.set_ylabel(r"$y/D$", labelpad=1.5)
    ax.tick_params(direction="in", length=2.5, width=0.6, labelsize=7, top=True, right=True)
    if title:
        ax.set_title(title, fontsize=8, pad=3)
    if legend_here:
        handles = [
            Patch(fc=COLORS["small"], ec=COLORS["edge"], lw=0.4, label="small"),
            Patch(fc=COLORS["large"], ec=COLORS["edge"], lw=0.4, label="large"),
        ]
        if rattlers:
            handles.append(Patch(fc=COLORS["rattler"], ec=COLORS["edge"], lw=0.4, label="rattler"))
        if wall_xy.shape[0] or has_plate:
            handles.append(Patch(fc=COLORS["wall"], ec="#1e1e1e", lw=0.4, label="floor / plate"))
        if forces:
            if packing.meta.get("geometry", "shear") == "shear":
                unit = r"$|F|=pD$" if dim == 2 else r"$|F|=pD^2$"
            else:
                unit = r"$|F|=mg'$"
            handles.append(Line2D([], [], color=COLORS["force"], lw=force_width * pts_per_D, label=unit))
        fig.legend(
            handles=handles,
            loc="lower center",
            ncol=len(handles),
            fontsize=6.5,
            frameon=False,
            handlelength=1.2,
            handletextpad=0.4,
            columnspacing=0.9,
            borderaxespad=0.15,
        )
    return fig
