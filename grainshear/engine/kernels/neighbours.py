"""The neighbour list, written once: periodic wrapping, the cell list, the half Verlet list (and its O(N^2)
oracle), the per-pair constants, the sort of the grains by cell and the frictionless rebuild.

Particle indexing used throughout: ``0 .. N-1`` are grains, ``N .. N+n_plate-1`` the particles of the rigid
top plate, ``N+n_plate .. N_all-1`` the frozen floor particles. ``x`` holds all of them, ``(N_all, dim)``.
x (and z) of grains and plate particles are wrapped into [0, L) at every neighbour-list rebuild; between
rebuilds they drift freely and each stored pair carries the periodic image (-1, 0, 1 along x and z) it was
found with, so the force loop needs no minimum-image arithmetic, and boxes with fewer than three cells along a
periodic edge (L = 3 in 3D) are handled exactly. Units are the caller's (D = 1).
"""

import math

import numpy as np
from numba import njit

from .codes import NB_INDEX_DTYPE
from .containers import Verlet


@njit(cache=True)
def wrap_kernel(x, image, N, n_plate, plate_pos, plate_off, plate_shift, L, dim):
    """Wrap grain x (and z) into [0, L), counting images; recompute the plate particles' wrap shifts."""
    for i in range(N):
        for k in range(0, dim, 2):  # x and, in 3D, z
            c = math.floor(x[i, k] / L)
            if c != 0:
                x[i, k] -= c * L
                image[i, k] += c
                if x[i, k] >= L:  # round-off at the upper edge
                    x[i, k] -= L
                    image[i, k] += 1
    for a in range(n_plate):
        for k in range(dim):
            px = plate_pos[k] + plate_off[a, k]
            s = 0.0
            if k != 1:
                s = math.floor(px / L) * L
            plate_shift[a, k] = s
            x[N + a, k] = px - s


@njit(cache=True, inline="always")
def periodic_cell(c, n):
    """Cell index c of a periodic row of n cells brought into 0..n-1, and the image it came from (-1, 0, 1)."""
    if c < 0:
        return c + n, -1
    if c >= n:
        return c - n, 1
    return c, 0


@njit(cache=True, inline="always")
def listed(x, i, j, imx, imz, di, dj, L, dim, skin):
    """The list's criterion: particle j at image (imx, imz) within (D_i + D_j)/2 + skin of grain i."""
    dx = x[i, 0] - (x[j, 0] + imx * L)
    dy = x[i, 1] - x[j, 1]
    r2 = dx * dx + dy * dy
    if dim == 3:
        dz = x[i, 2] - (x[j, 2] + imz * L)
        r2 += dz * dz
    rc = 0.5 * (di + dj) + skin
    return r2 < rc * rc


@njit(cache=True)
def build_list_kernel(x, diam, N, L, dim, skin, nb_start, nb_j, nb_img):
    """Half Verlet list of grain-grain (i < j) and grain-wall pairs with r < D_ij + skin, via a cell list.

    Returns the number of pairs found; if it exceeds ``len(nb_j)`` the list is incomplete and the caller
    must grow the arrays and call again. ``nb_img[k, 0]`` (and ``[k, 1]`` in 3D) is the periodic image of
    particle j along x (z): the pair vector is x_i - (x_j + img L).
    """
    N_all = x.shape[0]
    dmax = 0.0
    ymin = x[0, 1]
    ymax = x[0, 1]
    for i in range(N_all):
        if diam[i] > dmax:
            dmax = diam[i]
        if x[i, 1] < ymin:
            ymin = x[i, 1]
        if x[i, 1] > ymax:
            ymax = x[i, 1]
    cs = dmax + skin
    ncx = max(1, int(L / cs))
    ncy = max(1, int((ymax - ymin) / cs))
    ncz = 1
    if dim == 3:
        ncz = max(1, int(L / cs))
    hx = ncx / L
    hy = ncy / max(ymax - ymin, 1e-300)
    hz = ncz / L
    ncell = ncx * ncy * ncz
    head = np.full(ncell, -1, np.int64)
    nxt = np.empty(N_all, np.int64)
    cell_of = np.empty(N_all, np.int64)
    for i in range(N_all):
        cx = min(ncx - 1, max(0, int(x[i, 0] * hx)))
        cy = min(ncy - 1, max(0, int((x[i, 1] - ymin) * hy)))
        cz = 0
        if dim == 3:
            cz = min(ncz - 1, max(0, int(x[i, 2] * hz)))
        c = (cz * ncy + cy) * ncx + cx
        cell_of[i] = c
        nxt[i] = head[c]
        head[c] = i
    cap = nb_j.shape[0]
    n = 0
    zlo = 0
    zhi = 0
    if dim == 3:
        zlo = -1
        zhi = 1
    for i in range(N):
        nb_start[i] = n
        c = cell_of[i]
        cx = c % ncx
        cy = (c // ncx) % ncy
        cz = c // (ncx * ncy)
        di = diam[i]
        for oz in range(zlo, zhi + 1):
            czz, imz = periodic_cell(cz + oz, ncz)
            for oy in range(-1, 2):
                cyy = cy + oy
                if cyy < 0 or cyy >= ncy:
                    continue
                for ox in range(-1, 2):
                    cxx, imx = periodic_cell(cx + ox, ncx)
                    j = head[(czz * ncy + cyy) * ncx + cxx]
                    while j >= 0:
                        if (j >= N or j > i) and listed(x, i, j, imx, imz, di, diam[j], L, dim, skin):
                            if n < cap:
                                nb_j[n] = j
                                nb_img[n, 0] = imx
                                nb_img[n, 1] = imz
                            n += 1
                        j = nxt[j]
    nb_start[N] = n
    return n


@njit(cache=True)
def brute_force_pairs_kernel(x, diam, N, L, dim, skin, out_i, out_j, out_img):
    """Every grain-grain (i < j) and grain-wall pair image with r < D_ij + skin, by an O(N^2) loop.

    Images -1, 0, 1 along x (and z) are all tried, so this is the oracle for :func:`build_list_kernel`.
    Returns the number of pairs (written up to the capacity of the output arrays).
    """
    N_all = x.shape[0]
    n = 0
    cap = out_i.shape[0]
    zr = 1 if dim == 3 else 0
    for i in range(N):
        for j in range(i + 1, N_all):
            for imz in range(-zr, zr + 1):
                for imx in range(-1, 2):
                    if listed(x, i, j, imx, imz, diam[i], diam[j], L, dim, skin):
                        if n < cap:
                            out_i[n] = i
                            out_j[n] = j
                            out_img[n, 0] = imx
                            out_img[n, 1] = imz
                        n += 1
    return n


@njit(cache=True)
def pair_geometry_kernel(diam, N, L, dim, nb_start, nb_j, nb_img, nb_geo):
    """Per-pair constants of the list, for the fused steps: ``nb_geo[k] = (s_x, D_ij[, s_z])``.

    s_x = img_x L (and s_z = img_z L) is the periodic shift of particle j, so the pair vector is
    (x_i - x_j - s_x, y_i - y_j[, z_i - z_j - s_z]) with the same round-off as ``x_i - x_j - img L``; D_ij is
    (D_i + D_j)/2. Storing them saves a gather of diam[j] and an int-to-float conversion per pair and step.
    """
    for i in range(N):
        di = diam[i]
        for kk in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[kk]
            nb_geo[kk, 0] = nb_img[kk, 0] * L
            nb_geo[kk, 1] = 0.5 * (di + diam[j])
            if dim == 3:
                nb_geo[kk, 2] = nb_img[kk, 1] * L


@njit(cache=True)
def sort_kernel(g, N, L, dim, cell):
    """Reorder the grains by cell (y-major, then x, then z) so that neighbours sit close in memory.

    Every per-grain array of ``g`` (:class:`~.containers.Grains`) is permuted in place; ``g.perm[k]`` keeps
    the original index of the grain now in slot k. Cells of edge ``cell`` on the grid the neighbour list
    uses. Summation order changes with the order, so results stay deterministic for a seed but are not
    bitwise equal to an unsorted run.
    """
    x = g.x
    ymin = x[0, 1]
    ymax = x[0, 1]
    for i in range(N):
        if x[i, 1] < ymin:
            ymin = x[i, 1]
        if x[i, 1] > ymax:
            ymax = x[i, 1]
    ncx = max(1, int(L / cell))
    ncy = max(1, int((ymax - ymin) / cell) + 1)
    ncz = max(1, int(L / cell)) if dim == 3 else 1
    ncell = ncx * ncy * ncz
    count = np.zeros(ncell + 1, np.int64)
    key = np.empty(N, np.int64)
    for i in range(N):
        cx = min(ncx - 1, max(0, int(x[i, 0] / L * ncx)))
        cy = min(ncy - 1, max(0, int((x[i, 1] - ymin) / cell)))
        cz = 0
        if dim == 3:
            cz = min(ncz - 1, max(0, int(x[i, 2] / L * ncz)))
        c = (cy * ncz + cz) * ncx + cx
        key[i] = c
        count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    order = np.empty(N, np.int64)
    for i in range(N):
        order[count[key[i]]] = i
        count[key[i]] += 1
    tmp = np.empty((N, dim))
    for arr in (g.x, g.v):
        for k in range(N):
            for d in range(dim):
                tmp[k, d] = arr[order[k], d]
        for k in range(N):
            for d in range(dim):
                arr[k, d] = tmp[k, d]
    itmp = np.empty((N, dim), np.int64)
    for k in range(N):
        for d in range(dim):
            itmp[k, d] = g.image[order[k], d]
    for k in range(N):
        for d in range(dim):
            g.image[k, d] = itmp[k, d]
    t1 = np.empty(N)
    for arr1 in (g.diam, g.mass, g.inv_m, g.B_i, g.bm, g.kc):
        for k in range(N):
            t1[k] = arr1[order[k]]
        for k in range(N):
            arr1[k] = t1[k]
    tb = np.empty(N, np.bool_)
    tp = np.empty(N, np.int64)
    for k in range(N):
        tb[k] = g.touch[order[k]]
        tp[k] = g.perm[order[k]]
    for k in range(N):
        g.touch[k] = tb[k]
        g.perm[k] = tp[k]


@njit(cache=True)
def build_verlet(x, diam, N, L, dim, skin, nb):
    """Build the half list of ``nb`` (:class:`~.containers.Verlet`) at x, growing its arrays 1.5 times when
    full, with its per-pair constants, the reference positions left as they are. Returns the Verlet (new
    arrays where it grew)."""
    n = build_list_kernel(x, diam, N, L, dim, skin, nb.start, nb.j, nb.img)
    nb_j, nb_img, geo = nb.j, nb.img, nb.geo
    if n > nb_j.shape[0]:
        cap = int(n * 1.5) + 16
        nb_j = np.empty(cap, NB_INDEX_DTYPE)
        nb_img = np.empty((cap, 2), np.int8)
        build_list_kernel(x, diam, N, L, dim, skin, nb.start, nb_j, nb_img)
    if geo.shape[0] != nb_j.shape[0]:
        geo = np.empty((nb_j.shape[0], dim))
    pair_geometry_kernel(diam, N, L, dim, nb.start, nb_j, nb_img, geo)
    return Verlet(nb.start, nb_j, nb_img, geo, nb.x_ref, nb.plate_ref, nb.counters)


@njit(cache=True)
def set_reference(x, plate_pos, N, dim, nb):
    """The list's reference positions set to the present ones, and the rebuild counted in counters[0]."""
    for i in range(N):
        for k in range(dim):
            nb.x_ref[i, k] = x[i, k]
    for k in range(dim):
        nb.plate_ref[k] = plate_pos[k]
    nb.counters[0] += 1


@njit(cache=True)
def rebuild_kernel(g, b, nb, N, L, dim, skin, dmax):
    """A neighbour-list rebuild: wrap positions, sort the grains by cell, build the half list (reallocated
    1.5 times larger when full) with its per-pair constants, reset the displacement references, count it.
    ``dmax`` is the largest particle diameter. Returns the Verlet (new arrays when reallocated)."""
    n_plate = b.plate_off.shape[0]
    wrap_kernel(g.x, g.image, N, n_plate, b.plate_pos, b.plate_off, b.plate_shift, L, dim)
    sort_kernel(g, N, L, dim, dmax + skin)
    nb = build_verlet(g.x, g.diam, N, L, dim, skin, nb)
    set_reference(g.x, b.plate_pos, N, dim, nb)
    return nb
