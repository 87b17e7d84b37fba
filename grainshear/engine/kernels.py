"""Every numba kernel of grainshear: neighbour list, contact forces, boundaries and the time loop.

Pure functions over plain float64 arrays, serial and bit-reproducible. Units are the caller's (D = m = p = 1
for shear, D = m = g' = 1 for the riverbed).

Particle indexing used throughout: ``0 .. N-1`` are grains, ``N .. N+n_plate-1`` the particles of the rigid
top plate, ``N+n_plate .. N_all-1`` the frozen floor particles. ``x`` holds all of them, ``(N_all, dim)``.
x (and z) of grains and plate particles are wrapped into [0, L) at every neighbour-list rebuild; between
rebuilds they drift freely and each stored pair carries the periodic image (-1, 0, 1 along x and z) it was
found with, so the force loop needs no minimum-image arithmetic, and boxes with fewer than three cells along a
periodic edge (L = 3 in 3D) are handled exactly.

Contact laws (``law``): 0 is Eq. (A3), F = K (D_ij / r - 1) r_hat; 1 is App. A2, F = K (1 - r / D_ij) r_hat;
both repulsive, zero for r >= D_ij.

Floors (``floor_kind``): 0, frozen particles (in ``x``, part of the pair list); 1, a flat mirror wall at y = 0
(a grain touches it when y_i < D_i / 2, normal force from the same law with r = 2 y_i and D_ij = D_i; the
tangential force and velocity of every touching grain are set to zero, the wall carrying the tangential load).
"""

import math

import numpy as np
from numba import njit

#: dtypes of the Verlet list: unsigned, so that numba emits no negative-index wraparound code in the
#: force loop (measured: 25 % faster contacts than with signed indices)
NB_START_DTYPE = np.uint64
NB_INDEX_DTYPE = np.uint32

# status codes returned by run_kernel
RAN_OUT = 0
MS_REACHED = 1
STRAIN_CAP = 2
ERR_NONFINITE = -1
ERR_OVERLAP = -2
ERR_ABOVE_PLATE = -3
ERR_BELOW_FLOOR = -4


@njit(cache=True, inline="always")
def pair_force_kernel(r2, dij, K, law):
    """|F| / r of one pair at squared distance r2 < dij^2 (see module docstring): one sqrt, one division."""
    inv_r = 1.0 / math.sqrt(r2)
    if law == 0:
        return K * (dij * inv_r - 1.0) * inv_r
    return K * (inv_r - 1.0 / dij)


@njit(cache=True)
def pair_energy_kernel(r2, dij, K, law):
    """Pair energy U(r), zero at r = D_ij: K (r - D - D ln(r/D)) for law 0, K D (1 - r/D)^2 / 2 for law 1."""
    r = math.sqrt(r2)
    if law == 0:
        return K * (r - dij - dij * math.log(r / dij))
    return 0.5 * K * dij * (1.0 - r / dij) ** 2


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
            czz = cz + oz
            imz = 0
            if czz < 0:
                czz += ncz
                imz = -1
            elif czz >= ncz:
                czz -= ncz
                imz = 1
            for oy in range(-1, 2):
                cyy = cy + oy
                if cyy < 0 or cyy >= ncy:
                    continue
                for ox in range(-1, 2):
                    cxx = cx + ox
                    imx = 0
                    if cxx < 0:
                        cxx += ncx
                        imx = -1
                    elif cxx >= ncx:
                        cxx -= ncx
                        imx = 1
                    j = head[(czz * ncy + cyy) * ncx + cxx]
                    while j >= 0:
                        if j >= N or j > i:
                            dx = x[i, 0] - (x[j, 0] + imx * L)
                            dy = x[i, 1] - x[j, 1]
                            r2 = dx * dx + dy * dy
                            if dim == 3:
                                dz = x[i, 2] - (x[j, 2] + imz * L)
                                r2 += dz * dz
                            rc = 0.5 * (di + diam[j]) + skin
                            if r2 < rc * rc:
                                if n < cap:
                                    nb_j[n] = j
                                    nb_img[n, 0] = imx
                                    nb_img[n, 1] = imz
                                n += 1
                        j = nxt[j]
    nb_start[N] = n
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
def forces_kernel(
    x,
    diam,
    mass,
    Bi,
    N,
    L,
    dim,
    K,
    law,
    floor_kind,
    gravity,
    flow_rate,
    nb_start,
    nb_j,
    nb_img,
    F,
    touch,
    wall_F,
    want_energy,
):
    """Contact, boundary and body forces (no damping) on every particle, into ``F`` (N_all, dim).

    ``gravity`` g (force -m_i g along y) and ``flow_rate`` v0/H (force B_i v0 y_i/H along x) are the
    riverbed's body forces, zero in simple shear. ``touch[i]`` is set for grains on a flat no-slip floor, and
    ``wall_F`` (dim,) receives the total force of the grains on that flat floor (normal and tangential).
    Returns (U, overlap_error): the potential energy if ``want_energy`` (else 0), and whether some pair is
    closer than half its contact distance.
    """
    N_all = x.shape[0]
    U = 0.0
    bad = False
    for i in range(N_all):
        for k in range(dim):
            F[i, k] = 0.0
    if gravity != 0.0 or flow_rate != 0.0:
        for i in range(N):
            F[i, 1] -= mass[i] * gravity
            F[i, 0] += Bi[i] * flow_rate * x[i, 1]
    if dim == 2:
        for i in range(N):
            xi = x[i, 0]
            yi = x[i, 1]
            di = diam[i]
            fxi = 0.0
            fyi = 0.0
            for kk in range(nb_start[i], nb_start[i + 1]):
                j = nb_j[kk]
                dx = xi - x[j, 0] - nb_img[kk, 0] * L
                dy = yi - x[j, 1]
                r2 = dx * dx + dy * dy
                dij = 0.5 * (di + diam[j])
                if r2 < dij * dij:
                    if r2 < 0.25 * dij * dij:
                        bad = True
                    fr = pair_force_kernel(r2, dij, K, law)
                    if want_energy:
                        U += pair_energy_kernel(r2, dij, K, law)
                    fx = fr * dx
                    fy = fr * dy
                    fxi += fx
                    fyi += fy
                    F[j, 0] -= fx
                    F[j, 1] -= fy
            F[i, 0] += fxi
            F[i, 1] += fyi
    else:
        for i in range(N):
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            di = diam[i]
            fxi = 0.0
            fyi = 0.0
            fzi = 0.0
            for kk in range(nb_start[i], nb_start[i + 1]):
                j = nb_j[kk]
                dx = xi - x[j, 0] - nb_img[kk, 0] * L
                dy = yi - x[j, 1]
                dz = zi - x[j, 2] - nb_img[kk, 1] * L
                r2 = dx * dx + dy * dy + dz * dz
                dij = 0.5 * (di + diam[j])
                if r2 < dij * dij:
                    if r2 < 0.25 * dij * dij:
                        bad = True
                    fr = pair_force_kernel(r2, dij, K, law)
                    if want_energy:
                        U += pair_energy_kernel(r2, dij, K, law)
                    fx = fr * dx
                    fy = fr * dy
                    fz = fr * dz
                    fxi += fx
                    fyi += fy
                    fzi += fz
                    F[j, 0] -= fx
                    F[j, 1] -= fy
                    F[j, 2] -= fz
            F[i, 0] += fxi
            F[i, 1] += fyi
            F[i, 2] += fzi
    if floor_kind == 1:
        for k in range(dim):
            wall_F[k] = 0.0
        for i in range(N):
            di = diam[i]
            yi = x[i, 1]
            if yi < 0.5 * di:
                touch[i] = True
                r2 = 4.0 * yi * yi
                if r2 < 0.25 * di * di:
                    bad = True
                if yi > 0.0:
                    fr = pair_force_kernel(r2, di, K, law)
                    if want_energy:
                        U += pair_energy_kernel(r2, di, K, law)
                    F[i, 1] += fr * 2.0 * yi
                    wall_F[1] -= fr * 2.0 * yi
                # the wall takes the grain's whole tangential load
                wall_F[0] += F[i, 0]
                F[i, 0] = 0.0
                if dim == 3:
                    wall_F[2] += F[i, 2]
                    F[i, 2] = 0.0
            else:
                touch[i] = False
    return U, bad


@njit(cache=True)
def plate_force_kernel(F, N, n_plate, dim, out):
    """Sum the contact forces on the plate particles into ``out`` (dim,)."""
    for k in range(dim):
        out[k] = 0.0
    for a in range(n_plate):
        for k in range(dim):
            out[k] += F[N + a, k]


@njit(cache=True)
def sort_kernel(x, v, diam, mass, inv_m, Bi, bm_a, kc_a, image, touch, perm, N, L, dim, cell):
    """Reorder the grains by cell (y-major, then x, then z) so that neighbours sit close in memory.

    Every per-grain array is permuted in place; ``perm[k]`` keeps the original index of the grain now in
    slot k. Cells of edge ``cell`` on the grid the neighbour list uses. Summation order changes with the
    order, so results stay deterministic for a seed but are not bitwise equal to an unsorted run.
    """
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
    for arr in (x, v):
        for k in range(N):
            for d in range(dim):
                tmp[k, d] = arr[order[k], d]
        for k in range(N):
            for d in range(dim):
                arr[k, d] = tmp[k, d]
    itmp = np.empty((N, dim), np.int64)
    for k in range(N):
        for d in range(dim):
            itmp[k, d] = image[order[k], d]
    for k in range(N):
        for d in range(dim):
            image[k, d] = itmp[k, d]
    t1 = np.empty(N)
    for arr1 in (diam, mass, inv_m, Bi, bm_a, kc_a):
        for k in range(N):
            t1[k] = arr1[order[k]]
        for k in range(N):
            arr1[k] = t1[k]
    tb = np.empty(N, np.bool_)
    tp = np.empty(N, np.int64)
    for k in range(N):
        tb[k] = touch[order[k]]
        tp[k] = perm[order[k]]
    for k in range(N):
        touch[k] = tb[k]
        perm[k] = tp[k]


@njit(cache=True)
def _kick_drift(x, v, F, inv_m, Bi, touch, x_ref, N, dim, h, dt, fused):
    """Grains: (if ``fused``) the second half kick of the step just finished, then the first half kick and
    the drift of the next; returns the largest squared displacement since the last list build."""
    maxd2 = 0.0
    for i in range(N):
        im = inv_m[i]
        bm = Bi[i] * im
        if fused:
            c = 1.0 / (1.0 + h * bm)
            for k in range(dim):
                v[i, k] = (v[i, k] + h * F[i, k] * im) * c
            if touch[i]:
                v[i, 0] = 0.0
                if dim == 3:
                    v[i, 2] = 0.0
        for k in range(dim):
            v[i, k] += h * (F[i, k] * im - bm * v[i, k])
        if touch[i]:
            v[i, 0] = 0.0
            if dim == 3:
                v[i, 2] = 0.0
        d2 = 0.0
        for k in range(dim):
            x[i, k] += dt * v[i, k]
            dd = x[i, k] - x_ref[i, k]
            d2 += dd * dd
        if d2 > maxd2:
            maxd2 = d2
    return maxd2


@njit(cache=True)
def _zero_rows(F, N, dim):
    for i in range(N):
        for k in range(dim):
            F[i, k] = 0.0


@njit(cache=True)
def _final_kick(v, F, inv_m, Bi, touch, N, dim, h):
    """Grains: the second half kick v' = (v_h + (dt/2) F/m) / (1 + (dt/2) B_i/m)."""
    for i in range(N):
        im = inv_m[i]
        c = 1.0 / (1.0 + h * Bi[i] * im)
        for k in range(dim):
            v[i, k] = (v[i, k] + h * F[i, k] * im) * c
        if touch[i]:
            v[i, 0] = 0.0
            if dim == 3:
                v[i, 2] = 0.0


@njit(cache=True)
def _plate_kick_drift(plate_pos, plate_vel, plate_ref, Fp, plate_ext, n_plate, plate_B, dim, h, dt, fused):
    """The rigid plate: as _kick_drift, with the mean force per plate particle (unit mass)."""
    d2 = 0.0
    for k in range(dim):
        fpp = (Fp[k] + plate_ext[k]) / n_plate
        if fused:
            plate_vel[k] = (plate_vel[k] + h * fpp) / (1.0 + h * plate_B)
        plate_vel[k] += h * (fpp - plate_B * plate_vel[k])
        plate_pos[k] += dt * plate_vel[k]
        dd = plate_pos[k] - plate_ref[k]
        d2 += dd * dd
    return d2


@njit(cache=True, error_model="numpy")
def _fused_plate_step(
    x,
    F,
    N,
    n_plate,
    dim,
    Fp,
    plate_pos,
    plate_vel,
    plate_ref,
    plate_off,
    plate_shift,
    plate_ext,
    plate_B,
    h,
    dt,
):
    """The plate's part of a fused step, in one call: the contact force on it into ``Fp`` (as
    plate_force_kernel), its second and next first half kicks and drift (as _plate_kick_drift with
    ``fused``), and its particles placed at the new position. Returns its squared displacement since the
    list was built."""
    d2 = 0.0
    for k in range(dim):
        fk = 0.0
        for a in range(n_plate):
            fk += F[N + a, k]
        Fp[k] = fk
        fpp = (fk + plate_ext[k]) / n_plate
        pv = (plate_vel[k] + h * fpp) / (1.0 + h * plate_B)
        pv += h * (fpp - plate_B * pv)
        plate_vel[k] = pv
        pp = plate_pos[k] + dt * pv
        plate_pos[k] = pp
        for a in range(n_plate):
            x[N + a, k] = pp + plate_off[a, k] - plate_shift[a, k]
        dd = pp - plate_ref[k]
        d2 += dd * dd
    return d2


@njit(cache=True, error_model="numpy")
def _fused_step_2d(
    x,
    v,
    F,
    diam,
    mass,
    inv_m,
    Bi,
    bm_a,
    kc_a,
    touch,
    x_ref,
    N,
    L,
    K,
    law,
    floor_kind,
    gravity,
    flow_rate,
    nb_start,
    nb_j,
    nb_geo,
    wall_F,
    h,
    dt,
):
    """One whole 2D step in a single pass over the grains (see run_kernel): forces, kicks and drift.

    The half list holds, for grain i, only grains j > i and wall particles, so when row i is done the force
    on grain i is complete and grain i is not read again in this force evaluation: it can be kicked and
    drifted at once. ``nb_geo`` holds each pair's periodic shift and D_ij (:func:`pair_geometry_kernel`).
    ``bm_a`` is B_i/m_i and ``kc_a`` is 1/(1 + (dt/2) B_i/m_i), precomputed (a division per grain and step
    costs as much as a contact). On entry F[:N] must be zero (it accumulates the rows' reactions); on exit it
    is zero again and wall particles hold this step's forces. Returns (max squared displacement since the
    list was built, overlap error).
    """
    n_all = x.shape[0]
    for a in range(N, n_all):
        F[a, 0] = 0.0
        F[a, 1] = 0.0
    wall_F[0] = 0.0
    wall_F[1] = 0.0
    bad = False
    maxd2 = 0.0
    body = gravity != 0.0 or flow_rate != 0.0
    flat = floor_kind == 1
    k0 = nb_start[0]
    for i in range(N):
        xi = x[i, 0]
        yi = x[i, 1]
        fxi = 0.0
        fyi = 0.0
        if body:
            fyi -= mass[i] * gravity
            fxi += Bi[i] * flow_rate * yi
        k1 = nb_start[i + 1]
        for kk in range(k0, k1):
            j = nb_j[kk]
            dx = xi - x[j, 0] - nb_geo[kk, 0]
            dy = yi - x[j, 1]
            r2 = dx * dx + dy * dy
            dij = nb_geo[kk, 1]
            q = dij * dij
            if r2 < q:
                bad |= r2 < 0.25 * q  # the same bits as 0.25 * dij * dij
                fr = pair_force_kernel(r2, dij, K, law)
                fx = fr * dx
                fy = fr * dy
                fxi += fx
                fyi += fy
                F[j, 0] -= fx
                F[j, 1] -= fy
        fxi += F[i, 0]
        fyi += F[i, 1]
        on_floor = False
        if flat:
            di = diam[i]
            if yi < 0.5 * di:
                on_floor = True
                if yi > 0.0:
                    fr = pair_force_kernel(4.0 * yi * yi, di, K, law)
                    fyi += fr * 2.0 * yi
                    wall_F[1] -= fr * 2.0 * yi
                wall_F[0] += fxi
                fxi = 0.0
            touch[i] = on_floor
        k0 = k1
        im = inv_m[i]
        bm = bm_a[i]
        c = kc_a[i]
        ax = fxi * im
        ay = fyi * im
        vx = (v[i, 0] + h * ax) * c
        vy = (v[i, 1] + h * ay) * c
        if on_floor:
            vx = 0.0
        vx += h * (ax - bm * vx)
        vy += h * (ay - bm * vy)
        if on_floor:
            vx = 0.0
        v[i, 0] = vx
        v[i, 1] = vy
        xi += dt * vx
        yi += dt * vy
        x[i, 0] = xi
        x[i, 1] = yi
        F[i, 0] = 0.0
        F[i, 1] = 0.0
        ddx = xi - x_ref[i, 0]
        ddy = yi - x_ref[i, 1]
        d2 = ddx * ddx + ddy * ddy
        if d2 > maxd2:
            maxd2 = d2
    return maxd2, bad


@njit(cache=True, error_model="numpy")
def _fused_step_3d(
    x,
    v,
    F,
    diam,
    mass,
    inv_m,
    Bi,
    bm_a,
    kc_a,
    touch,
    x_ref,
    N,
    L,
    K,
    law,
    floor_kind,
    gravity,
    flow_rate,
    nb_start,
    nb_j,
    nb_geo,
    wall_F,
    h,
    dt,
):
    """The 3D twin of :func:`_fused_step_2d` (same contract)."""
    n_all = x.shape[0]
    for a in range(N, n_all):
        F[a, 0] = 0.0
        F[a, 1] = 0.0
        F[a, 2] = 0.0
    wall_F[0] = 0.0
    wall_F[1] = 0.0
    wall_F[2] = 0.0
    bad = False
    maxd2 = 0.0
    body = gravity != 0.0 or flow_rate != 0.0
    flat = floor_kind == 1
    k0 = nb_start[0]
    for i in range(N):
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        fxi = 0.0
        fyi = 0.0
        fzi = 0.0
        if body:
            fyi -= mass[i] * gravity
            fxi += Bi[i] * flow_rate * yi
        k1 = nb_start[i + 1]
        for kk in range(k0, k1):
            j = nb_j[kk]
            dx = xi - x[j, 0] - nb_geo[kk, 0]
            dy = yi - x[j, 1]
            dz = zi - x[j, 2] - nb_geo[kk, 2]
            r2 = dx * dx + dy * dy + dz * dz
            dij = nb_geo[kk, 1]
            q = dij * dij
            if r2 < q:
                bad |= r2 < 0.25 * q  # the same bits as 0.25 * dij * dij
                fr = pair_force_kernel(r2, dij, K, law)
                fx = fr * dx
                fy = fr * dy
                fz = fr * dz
                fxi += fx
                fyi += fy
                fzi += fz
                F[j, 0] -= fx
                F[j, 1] -= fy
                F[j, 2] -= fz
        fxi += F[i, 0]
        fyi += F[i, 1]
        fzi += F[i, 2]
        on_floor = False
        if flat:
            di = diam[i]
            if yi < 0.5 * di:
                on_floor = True
                if yi > 0.0:
                    fr = pair_force_kernel(4.0 * yi * yi, di, K, law)
                    fyi += fr * 2.0 * yi
                    wall_F[1] -= fr * 2.0 * yi
                wall_F[0] += fxi
                wall_F[2] += fzi
                fxi = 0.0
                fzi = 0.0
            touch[i] = on_floor
        k0 = k1
        im = inv_m[i]
        bm = bm_a[i]
        c = kc_a[i]
        ax = fxi * im
        ay = fyi * im
        az = fzi * im
        vx = (v[i, 0] + h * ax) * c
        vy = (v[i, 1] + h * ay) * c
        vz = (v[i, 2] + h * az) * c
        if on_floor:
            vx = 0.0
            vz = 0.0
        vx += h * (ax - bm * vx)
        vy += h * (ay - bm * vy)
        vz += h * (az - bm * vz)
        if on_floor:
            vx = 0.0
            vz = 0.0
        v[i, 0] = vx
        v[i, 1] = vy
        v[i, 2] = vz
        xi += dt * vx
        yi += dt * vy
        zi += dt * vz
        x[i, 0] = xi
        x[i, 1] = yi
        x[i, 2] = zi
        F[i, 0] = 0.0
        F[i, 1] = 0.0
        F[i, 2] = 0.0
        ddx = xi - x_ref[i, 0]
        ddy = yi - x_ref[i, 1]
        ddz = zi - x_ref[i, 2]
        d2 = ddx * ddx + ddy * ddy + ddz * ddz
        if d2 > maxd2:
            maxd2 = d2
    return maxd2, bad


@njit(cache=True)
def rebuild_kernel(
    x,
    v,
    diam,
    mass,
    inv_m,
    Bi,
    bm_a,
    kc_a,
    image,
    touch,
    perm,
    N,
    L,
    dim,
    skin,
    dmax,
    plate_pos,
    plate_off,
    plate_shift,
    x_ref,
    plate_ref,
    nb_start,
    nb_j,
    nb_img,
    counters,
):
    """A neighbour-list rebuild: wrap positions, sort the grains by cell, build the half list (reallocated
    1.5 times larger when full), reset the displacement references, count it in ``counters[0]``.
    ``dmax`` is the largest particle diameter. Returns (nb_j, nb_img), new arrays when reallocated."""
    n_plate = plate_off.shape[0]
    wrap_kernel(x, image, N, n_plate, plate_pos, plate_off, plate_shift, L, dim)
    sort_kernel(x, v, diam, mass, inv_m, Bi, bm_a, kc_a, image, touch, perm, N, L, dim, dmax + skin)
    n = build_list_kernel(x, diam, N, L, dim, skin, nb_start, nb_j, nb_img)
    if n > nb_j.shape[0]:
        cap = int(n * 1.5) + 16
        nb_j = np.empty(cap, NB_INDEX_DTYPE)
        nb_img = np.empty((cap, 2), np.int8)
        build_list_kernel(x, diam, N, L, dim, skin, nb_start, nb_j, nb_img)
    for i in range(N):
        for k in range(dim):
            x_ref[i, k] = x[i, k]
    for k in range(dim):
        plate_ref[k] = plate_pos[k]
    counters[0] += 1
    return nb_j, nb_img


@njit(cache=True)
def run_kernel(
    x,
    v,
    F,
    diam,
    mass,
    inv_m,
    Bi,
    bm_a,
    kc_a,
    image,
    touch,
    perm,
    N,
    L,
    dim,
    K,
    law,
    floor_kind,
    gravity,
    flow_rate,
    dt,
    skin,
    wall_F,
    plate_pos,
    plate_vel,
    plate_off,
    plate_shift,
    plate_ext,
    plate_B,
    x_ref,
    plate_ref,
    nb_start,
    nb_j,
    nb_img,
    step0,
    n_steps,
    n_check,
    F_tol,
    v_tol,
    plate_check_scale,
    x0_plate,
    y0_plate,
    strain_cap,
    counters,
):
    """Advance by up to ``n_steps`` steps of the spec's damped velocity Verlet, checking every n_check.

    Grains:  v_h = v + (dt/2)(F/m - (B_i/m) v);  x' = x + dt v_h;  v' = (v_h + (dt/2) F(x')/m)/(1 + (dt/2) B_i/m).
    The plate is one rigid body of n_plate unit-mass particles with drag plate_B per particle, driven by
    ``plate_ext`` (the total external force F_ext); it is integrated the same way with the mean force per
    particle. Except at check steps and at the end of a block, a step is one pass over the grains (see
    _fused_step_2d): forces of row i, then grain i's second half kick, next first half kick and drift.
    At every step whose global index is a
    multiple of n_check, the run stops with MS_REACHED when every grain's net force and the plate's net
    force times ``plate_check_scale`` (1: the total, as the LAMMPS cross-check does; 1/n_plate: per plate
    particle) are below F_tol and every speed below v_tol, with STRAIN_CAP when the plate strain reaches
    strain_cap, or with a negative error code.

    Entry and exit: x, v at a full step and F = F(x). The neighbour list is rebuilt (after wrapping and
    sorting the grains by cell) whenever a particle has moved more than skin/2 since the last build;
    ``counters[0]`` counts rebuilds. The fused steps read the per-pair shifts and D_ij of
    :func:`pair_geometry_kernel`, recomputed on entry and at every rebuild. Returns (status, steps_done,
    nb_start, nb_j, nb_img): the list arrays may have been reallocated larger.
    """
    n_plate = plate_off.shape[0]
    h = 0.5 * dt
    half_skin2 = 0.25 * skin * skin
    Fp = np.zeros(dim)
    plate_force_kernel(F, N, n_plate, dim, Fp)
    F_tol2 = F_tol * F_tol
    v_tol2 = v_tol * v_tol
    dmax = 0.0
    for i in range(x.shape[0]):
        dmax = max(dmax, diam[i])
    if n_steps <= 0:
        return RAN_OUT, 0, nb_start, nb_j, nb_img
    nb_geo = np.empty((nb_j.shape[0], dim))
    pair_geometry_kernel(diam, N, L, dim, nb_start, nb_j, nb_img, nb_geo)
    maxd2 = _kick_drift(x, v, F, inv_m, Bi, touch, x_ref, N, dim, h, dt, False)
    if n_plate > 0:
        maxd2 = max(
            maxd2,
            _plate_kick_drift(
                plate_pos, plate_vel, plate_ref, Fp, plate_ext, n_plate, plate_B, dim, h, dt, False
            ),
        )
    _zero_rows(F, N, dim)
    place_plate = True  # False after a fused step: _fused_plate_step has placed the plate particles
    for s in range(n_steps):
        if n_plate > 0 and place_plate:
            for a in range(n_plate):
                for k in range(dim):
                    x[N + a, k] = plate_pos[k] + plate_off[a, k] - plate_shift[a, k]
        if maxd2 > half_skin2:
            nb_j, nb_img = rebuild_kernel(
                x,
                v,
                diam,
                mass,
                inv_m,
                Bi,
                bm_a,
                kc_a,
                image,
                touch,
                perm,
                N,
                L,
                dim,
                skin,
                dmax,
                plate_pos,
                plate_off,
                plate_shift,
                x_ref,
                plate_ref,
                nb_start,
                nb_j,
                nb_img,
                counters,
            )
            if nb_geo.shape[0] != nb_j.shape[0]:
                nb_geo = np.empty((nb_j.shape[0], dim))
            pair_geometry_kernel(diam, N, L, dim, nb_start, nb_j, nb_img, nb_geo)
        step = step0 + s + 1
        check = step % n_check == 0
        if not (check or s == n_steps - 1):
            # the common step: one pass (forces, second half kick, next first half kick, drift)
            if dim == 2:
                maxd2, bad = _fused_step_2d(
                    x,
                    v,
                    F,
                    diam,
                    mass,
                    inv_m,
                    Bi,
                    bm_a,
                    kc_a,
                    touch,
                    x_ref,
                    N,
                    L,
                    K,
                    law,
                    floor_kind,
                    gravity,
                    flow_rate,
                    nb_start,
                    nb_j,
                    nb_geo,
                    wall_F,
                    h,
                    dt,
                )
            else:
                maxd2, bad = _fused_step_3d(
                    x,
                    v,
                    F,
                    diam,
                    mass,
                    inv_m,
                    Bi,
                    bm_a,
                    kc_a,
                    touch,
                    x_ref,
                    N,
                    L,
                    K,
                    law,
                    floor_kind,
                    gravity,
                    flow_rate,
                    nb_start,
                    nb_j,
                    nb_geo,
                    wall_F,
                    h,
                    dt,
                )
            if bad:
                return ERR_OVERLAP, s + 1, nb_start, nb_j, nb_img
            if n_plate > 0:
                maxd2 = max(
                    maxd2,
                    _fused_plate_step(
                        x,
                        F,
                        N,
                        n_plate,
                        dim,
                        Fp,
                        plate_pos,
                        plate_vel,
                        plate_ref,
                        plate_off,
                        plate_shift,
                        plate_ext,
                        plate_B,
                        h,
                        dt,
                    ),
                )
                place_plate = False
            continue
        # a check step, or the last of the block: end on a full step with F = F(x)
        place_plate = True
        _U, bad = forces_kernel(
            x,
            diam,
            mass,
            Bi,
            N,
            L,
            dim,
            K,
            law,
            floor_kind,
            gravity,
            flow_rate,
            nb_start,
            nb_j,
            nb_img,
            F,
            touch,
            wall_F,
            False,
        )
        if n_plate > 0:
            plate_force_kernel(F, N, n_plate, dim, Fp)
        _final_kick(v, F, inv_m, Bi, touch, N, dim, h)
        if n_plate > 0:
            for k in range(dim):
                plate_vel[k] = (plate_vel[k] + h * (Fp[k] + plate_ext[k]) / n_plate) / (1.0 + h * plate_B)
        if bad:
            return ERR_OVERLAP, s + 1, nb_start, nb_j, nb_img
        if check:
            fmax2 = 0.0
            vmax2 = 0.0
            for i in range(N):
                f2 = 0.0
                w2 = 0.0
                for k in range(dim):
                    f2 += F[i, k] * F[i, k]
                    w2 += v[i, k] * v[i, k]
                if not (f2 < 1e300 and w2 < 1e300):  # NaN or inf
                    return ERR_NONFINITE, s + 1, nb_start, nb_j, nb_img
                if f2 > fmax2:
                    fmax2 = f2
                if w2 > vmax2:
                    vmax2 = w2
                if x[i, 1] < 0.0:
                    return ERR_BELOW_FLOOR, s + 1, nb_start, nb_j, nb_img
                if n_plate > 0 and x[i, 1] > plate_pos[1]:
                    return ERR_ABOVE_PLATE, s + 1, nb_start, nb_j, nb_img
            ok = True
            if n_plate > 0:
                fp2 = 0.0
                wp2 = 0.0
                for k in range(dim):
                    fpp = (Fp[k] + plate_ext[k]) * plate_check_scale
                    fp2 += fpp * fpp
                    wp2 += plate_vel[k] * plate_vel[k]
                if not (fp2 < 1e300 and wp2 < 1e300):
                    return ERR_NONFINITE, s + 1, nb_start, nb_j, nb_img
                if fp2 >= F_tol2 or wp2 >= v_tol2:
                    ok = False
            if ok and fmax2 < F_tol2 and vmax2 < v_tol2:
                return MS_REACHED, s + 1, nb_start, nb_j, nb_img
            if n_plate > 0 and strain_cap > 0.0:
                gamma = (plate_pos[0] - x0_plate) / (0.5 * (y0_plate + plate_pos[1]))
                if abs(gamma) >= strain_cap:
                    return STRAIN_CAP, s + 1, nb_start, nb_j, nb_img
        if s == n_steps - 1:
            return RAN_OUT, n_steps, nb_start, nb_j, nb_img
        maxd2 = _kick_drift(x, v, F, inv_m, Bi, touch, x_ref, N, dim, h, dt, False)
        if n_plate > 0:
            maxd2 = max(
                maxd2,
                _plate_kick_drift(
                    plate_pos, plate_vel, plate_ref, Fp, plate_ext, n_plate, plate_B, dim, h, dt, False
                ),
            )
        _zero_rows(F, N, dim)
    return RAN_OUT, n_steps, nb_start, nb_j, nb_img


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
                    dx = x[i, 0] - (x[j, 0] + imx * L)
                    dy = x[i, 1] - x[j, 1]
                    r2 = dx * dx + dy * dy
                    if dim == 3:
                        dz = x[i, 2] - (x[j, 2] + imz * L)
                        r2 += dz * dz
                    rc = 0.5 * (diam[i] + diam[j]) + skin
                    if r2 < rc * rc:
                        if n < cap:
                            out_i[n] = i
                            out_j[n] = j
                            out_img[n, 0] = imx
                            out_img[n, 1] = imz
                        n += 1
    return n
