"""Numba kernels of frictional grains: the Cundall-Strack contact, rotations, and their time loop.

Pure functions over plain float64 arrays, serial and bit-reproducible; the frictionless kernels of
:mod:`.kernels` are left as they are (their wrap, list build and plate kicks are called, not changed).
Units are the caller's (D = m = p = 1 for simple shear).

The contact (grain-grain, grain-plate and grain-floor particle alike), for a pair (i, j) at centre distance
r < D_ij, n = (x_i - x_j) / r, overlap delta = D_ij - r:

- normal force on i: the frictionless law of :mod:`.kernels` (law 0 or 1), magnitude F_n >= 0;
- tangential spring: k_t = kt_ratio K / D_ij (K / D_ij is law 1's normal stiffness and law 0's at contact);
  the spring's stretch xi (a vector, one per contact) is rotated into the tangent plane keeping its length
  and then advanced by dt v_t, v_t = (v_i - v_j)_t - (a_i w_i + a_j w_j) x n the sliding velocity of the
  contact point (a_i = D_i / 2); the force is F_t = -k_t xi; where |F_t| > mu F_n the contact slides: F_t is
  scaled to mu F_n and xi to -F_t / k_t (the Coulomb limit), and the spring energy lost is counted as
  frictional work mu F_n times the slip;
- torques: T_i = -a_i n x F_t and T_j = -a_j n x F_t (``arm`` 0), the arms the sliding velocity uses, so
  that contact forces do no net work on a sticking contact beyond the spring's energy change; ``arm`` 1 uses
  a_i - delta / 2 in the torques only (LAMMPS ``pair_style granular``, for the cross-check).

This is LAMMPS's ``tangential linear_history k_t 0 mu`` with no damping (the same rotation rule, frame update
skipped when |xi . n| k_t <= 1e-10 mu F_n, the same rescaling). A pair leaving contact forgets its xi.

History through neighbour-list rebuilds: every listed pair carries the integer key img + image_i - image_j
(x, and z in 3D), which a wrap does not change (pos + image L is the unwrapped position), so after a rebuild
each new pair takes the xi of the old pair with the same (i, j, key). Grains are not re-sorted here, so
indices are stable. Plate particles count image shift / L, floor particles 0.

Rotations: 2D one angular velocity w (and angle theta) per grain, 3D a vector w; I = m D^2 / 8 (disks) or
m D^2 / 10 (spheres); drag torque -B_r w with B_r / I = rot_drag B_i / m_i. The plate translates only.

The flat no-slip floor (``floor_kind`` 1) with rotating grains: a grain touching the wall (y_i < D_i / 2)
has its contact point at rest, u = v_i + w_i x (-a_i e_y) = 0 along the floor; it may roll, not slide. The
wall's tangential force keeps u from changing (:func:`flat_floor_kernel`, after the other forces) and, where
the frictionless engine zeroes a touching grain's tangential velocity (after each half kick), the impulse
J = -u / (1/m + a^2/I) at the contact point zeroes u (:func:`floor_roll_kernel`).
"""

import math

import numpy as np
from numba import njit

from . import kernels as kn

#: LAMMPS's EPSILON of the frame update
FRAME_EPS = 1e-10


@njit(cache=True)
def pair_keys_kernel(image, plate_shift, N, n_plate, L, dim, nb_start, nb_j, nb_img, key):
    """key[k] = img + image_i - image_j (x, z) of every listed pair: invariant under wrapping."""
    for i in range(N):
        for kk in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[kk]
            jx = 0
            jz = 0
            if j < N:
                jx = image[j, 0]
                if dim == 3:
                    jz = image[j, 2]
            elif j < N + n_plate:
                jx = int(round(plate_shift[j - N, 0] / L))
                if dim == 3:
                    jz = int(round(plate_shift[j - N, 2] / L))
            key[kk, 0] = nb_img[kk, 0] + image[i, 0] - jx
            key[kk, 1] = 0
            if dim == 3:
                key[kk, 1] = nb_img[kk, 1] + image[i, 2] - jz


@njit(cache=True)
def carry_history_kernel(N, dim, o_start, o_j, o_key, o_hist, n_start, n_j, n_key, n_hist):
    """Give each pair of the new list the xi of the old pair with the same (i, j, key), else zero."""
    for i in range(N):
        for kk in range(n_start[i], n_start[i + 1]):
            for d in range(dim):
                n_hist[kk, d] = 0.0
            j = n_j[kk]
            for oo in range(o_start[i], o_start[i + 1]):
                if o_j[oo] == j and o_key[oo, 0] == n_key[kk, 0] and o_key[oo, 1] == n_key[kk, 1]:
                    for d in range(dim):
                        n_hist[kk, d] = o_hist[oo, d]
                    break


@njit(cache=True)
def friction_rebuild_kernel(
    x, diam, image, N, L, dim, skin, plate_pos, plate_off, plate_shift, x_ref, plate_ref,
    nb_start, nb_j, nb_img, hist, counters,
):  # fmt: skip
    """Wrap, rebuild the half list (grown 1.5 times when full) and carry each contact's xi over.

    Returns (nb_j, nb_img, hist): new arrays (the old ones are read for the history)."""
    n_plate = plate_off.shape[0]
    o_start = nb_start.copy()
    o_j = nb_j.copy()
    o_hist = hist.copy()
    o_key = np.empty((nb_j.shape[0], 2), np.int64)
    pair_keys_kernel(image, plate_shift, N, n_plate, L, dim, o_start, o_j, nb_img, o_key)
    kn.wrap_kernel(x, image, N, n_plate, plate_pos, plate_off, plate_shift, L, dim)
    n = kn.build_list_kernel(x, diam, N, L, dim, skin, nb_start, nb_j, nb_img)
    if n > nb_j.shape[0]:
        cap = int(n * 1.5) + 16
        nb_j = np.empty(cap, kn.NB_INDEX_DTYPE)
        nb_img = np.empty((cap, 2), np.int8)
        kn.build_list_kernel(x, diam, N, L, dim, skin, nb_start, nb_j, nb_img)
    new_hist = np.zeros((nb_j.shape[0], dim))
    n_key = np.empty((nb_j.shape[0], 2), np.int64)
    pair_keys_kernel(image, plate_shift, N, n_plate, L, dim, nb_start, nb_j, nb_img, n_key)
    carry_history_kernel(N, dim, o_start, o_j, o_key, o_hist, nb_start, nb_j, n_key, new_hist)
    for i in range(N):
        for k in range(dim):
            x_ref[i, k] = x[i, k]
    for k in range(dim):
        plate_ref[k] = plate_pos[k]
    counters[0] += 1
    return nb_j, nb_img, new_hist


@njit(cache=True, error_model="numpy")
def friction_forces_kernel(
    x, v, w, diam, N, L, dim, K, law, kt_ratio, mu, arm, plate_vel, n_plate,
    nb_start, nb_j, nb_img, hist, F, T, dt, update, want_energy, stats,
):  # fmt: skip
    """Contact forces ``F`` (N_all, dim) and grain torques ``T`` (N, 1 or 3) with tangential history.

    ``v`` (N, dim) and ``w`` (N, 1 or 3) are the grains' velocities at which the contact points slide (the
    half-step ones inside a step); plate particles move with ``plate_vel`` and do not rotate, floor
    particles are at rest. With ``update`` each contact's xi is rotated and advanced by dt v_t (a step);
    without, forces are those of the stored xi (set-up). ``stats`` receives (normal energy, tangential spring
    energy, frictional work of this call, contacts, sliding contacts); the energies only ``want_energy``
    (else 0: the normal energy costs a logarithm per contact). Returns the overlap error flag.
    """
    N_all = x.shape[0]
    for i in range(N_all):
        for k in range(dim):
            F[i, k] = 0.0
    for i in range(N):
        for k in range(T.shape[1]):
            T[i, k] = 0.0
    Un = 0.0
    Ut = 0.0
    Wf = 0.0
    nc = 0
    ns = 0
    bad = False
    for i in range(N):
        ai = 0.5 * diam[i]
        for kk in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[kk]
            dx = x[i, 0] - x[j, 0] - nb_img[kk, 0] * L
            dy = x[i, 1] - x[j, 1]
            dz = 0.0
            r2 = dx * dx + dy * dy
            if dim == 3:
                dz = x[i, 2] - x[j, 2] - nb_img[kk, 1] * L
                r2 += dz * dz
            dij = 0.5 * (diam[i] + diam[j])
            if r2 >= dij * dij:
                for d in range(dim):
                    hist[kk, d] = 0.0
                continue
            if r2 < 0.25 * dij * dij:
                bad = True
            fr = kn.pair_force_kernel(r2, dij, K, law)
            r = math.sqrt(r2)
            inv_r = 1.0 / r
            fn = fr * r
            nx = dx * inv_r
            ny = dy * inv_r
            nz = dz * inv_r
            aj = 0.5 * diam[j]
            # relative velocity of i's and j's material points at the contact
            vjx = 0.0
            vjy = 0.0
            vjz = 0.0
            wjx = 0.0
            wjy = 0.0
            wjz = 0.0
            if j < N:
                vjx = v[j, 0]
                vjy = v[j, 1]
                if dim == 3:
                    vjz = v[j, 2]
                    wjx = w[j, 0]
                    wjy = w[j, 1]
                    wjz = w[j, 2]
                else:
                    wjz = w[j, 0]
            elif j < N + n_plate:
                vjx = plate_vel[0]
                vjy = plate_vel[1]
                if dim == 3:
                    vjz = plate_vel[2]
            vrx = v[i, 0] - vjx
            vry = v[i, 1] - vjy
            vrz = 0.0
            if dim == 3:
                vrz = v[i, 2] - vjz
                wrx = ai * w[i, 0] + aj * wjx
                wry = ai * w[i, 1] + aj * wjy
                wrz = ai * w[i, 2] + aj * wjz
            else:
                wrx = 0.0
                wry = 0.0
                wrz = ai * w[i, 0] + aj * wjz
            vnn = vrx * nx + vry * ny + vrz * nz
            # v_t - (wr x n)
            vtx = vrx - vnn * nx - (wry * nz - wrz * ny)
            vty = vry - vnn * ny - (wrz * nx - wrx * nz)
            vtz = vrz - vnn * nz - (wrx * ny - wry * nx)
            kt = kt_ratio * K / dij
            fcrit = mu * fn
            hx = hist[kk, 0]
            hy = hist[kk, 1]
            hz = 0.0
            if dim == 3:
                hz = hist[kk, 2]
            if update:
                rsht = hx * nx + hy * ny + hz * nz
                if abs(rsht) * kt > FRAME_EPS * fcrit:
                    shrmag = math.sqrt(hx * hx + hy * hy + hz * hz)
                    hx -= rsht * nx
                    hy -= rsht * ny
                    hz -= rsht * nz
                    prj = math.sqrt(hx * hx + hy * hy + hz * hz)
                    s = shrmag / prj if prj > 0.0 else 0.0
                    hx *= s
                    hy *= s
                    hz *= s
                hx += dt * vtx
                hy += dt * vty
                hz += dt * vtz
            fsx = -kt * hx
            fsy = -kt * hy
            fsz = -kt * hz
            magfs = math.sqrt(fsx * fsx + fsy * fsy + fsz * fsz)
            nc += 1
            if magfs > fcrit:
                shrmag = math.sqrt(hx * hx + hy * hy + hz * hz)
                if shrmag != 0.0:
                    s = fcrit / magfs
                    fsx *= s
                    fsy *= s
                    fsz *= s
                    hx = -fsx / kt
                    hy = -fsy / kt
                    hz = -fsz / kt
                    # Coulomb force times the slip (the length the spring gave up)
                    Wf += fcrit * (shrmag - math.sqrt(hx * hx + hy * hy + hz * hz))
                else:
                    fsx = 0.0
                    fsy = 0.0
                    fsz = 0.0
                ns += 1
            hist[kk, 0] = hx
            hist[kk, 1] = hy
            if dim == 3:
                hist[kk, 2] = hz
            if want_energy:
                Un += kn.pair_energy_kernel(r2, dij, K, law)
                Ut += 0.5 * kt * (hx * hx + hy * hy + hz * hz)
            fx = fr * dx + fsx
            fy = fr * dy + fsy
            F[i, 0] += fx
            F[i, 1] += fy
            F[j, 0] -= fx
            F[j, 1] -= fy
            if dim == 3:
                fz = fr * dz + fsz
                F[i, 2] += fz
                F[j, 2] -= fz
            # n x F_t, and the torque arms
            ci = ai
            cj = aj
            if arm == 1:
                ci = ai - 0.5 * (dij - r)
                cj = aj - 0.5 * (dij - r)
            tx = ny * fsz - nz * fsy
            ty = nz * fsx - nx * fsz
            tz = nx * fsy - ny * fsx
            if dim == 3:
                T[i, 0] -= ci * tx
                T[i, 1] -= ci * ty
                T[i, 2] -= ci * tz
                if j < N:
                    T[j, 0] -= cj * tx
                    T[j, 1] -= cj * ty
                    T[j, 2] -= cj * tz
            else:
                T[i, 0] -= ci * tz
                if j < N:
                    T[j, 0] -= cj * tz
    stats[0] = Un
    stats[1] = Ut
    stats[2] = Wf
    stats[3] = nc
    stats[4] = ns
    return bad


@njit(cache=True)
def body_forces_kernel(F, x, mass, Bi, N, gravity, flow_rate):
    """Add the riverbed's body forces: -m_i g along y and B_i (v0/H) y_i along x (zero in simple shear)."""
    if gravity != 0.0 or flow_rate != 0.0:
        for i in range(N):
            F[i, 1] -= mass[i] * gravity
            F[i, 0] += Bi[i] * flow_rate * x[i, 1]


@njit(cache=True)
def flat_floor_kernel(x, F, T, diam, inv_m, inv_I, N, dim, K, law, touch, wall_F, want_energy):
    """The flat no-slip wall at y = 0 for rotating grains: a grain touches it when y_i < a_i = D_i / 2.

    Normal force: the frictionless engine's (the contact law with r = 2 y_i, D_ij = D_i). Tangential: the
    force f_w the wall exerts at the contact point c = x_i - a_i e_y so that the contact point's velocity
    u = v_i + w_i x (-a_i e_y) (2D: u_x = v_x + a w; 3D also u_z = v_z - a w_x) does not change:
    f_w = -(F_x / m + a T_z / I) / (1/m + a^2/I) along x (and likewise along z), with its torque
    (-a e_y) x f_w added to ``T``. The grain may roll, not slide. ``F`` and ``T`` must already hold every
    other force and torque (contacts, body forces). ``touch[i]`` is set for touching grains; ``wall_F``
    (dim,) receives the force of the grains on the wall (normal, and -f_w). Returns (U, overlap_error).
    """
    U = 0.0
    bad = False
    for k in range(dim):
        wall_F[k] = 0.0
    for i in range(N):
        di = diam[i]
        yi = x[i, 1]
        if yi >= 0.5 * di:
            touch[i] = False
            continue
        touch[i] = True
        r2 = 4.0 * yi * yi
        if r2 < 0.25 * di * di:
            bad = True
        if yi > 0.0:
            fr = kn.pair_force_kernel(r2, di, K, law)
            if want_energy:
                U += kn.pair_energy_kernel(r2, di, K, law)
            F[i, 1] += fr * 2.0 * yi
            wall_F[1] -= fr * 2.0 * yi
        a = 0.5 * di
        im = inv_m[i]
        iI = inv_I[i]
        inv_M = 1.0 / (im + a * a * iI)
        kz = 2 if dim == 3 else 0
        # along x: u_x = v_x + a w_z; an impulse J e_x at c gives w_z its a J / I
        fw = -(F[i, 0] * im + a * T[i, kz] * iI) * inv_M
        F[i, 0] += fw
        T[i, kz] += a * fw
        wall_F[0] -= fw
        if dim == 3:
            # along z: u_z = v_z - a w_x; an impulse J e_z at c gives w_x its -a J / I
            fw = -(F[i, 2] * im - a * T[i, 0] * iI) * inv_M
            F[i, 2] += fw
            T[i, 0] -= a * fw
            wall_F[2] -= fw
    return U, bad


@njit(cache=True)
def floor_roll_kernel(v, w, diam, inv_m, inv_I, touch, N, dim):
    """Bring the contact point of every grain touching the flat floor to rest: the impulse J = -u / (1/m +
    a^2/I) at the contact point, shared by translation (J / m) and rotation (a J / I), for each tangential
    direction (2D: u = v_x + a w; 3D: u_x = v_x + a w_z and u_z = v_z - a w_x). It only removes kinetic
    energy: Delta E = -u^2 / (2 (1/m + a^2/I))."""
    for i in range(N):
        if touch[i]:
            _roll_grain(v, w, 0.5 * diam[i], inv_m[i], inv_I[i], i, dim)


@njit(cache=True)
def _roll_grain(v, w, a, im, iI, i, dim):
    """Grain i's contact point with the floor brought to rest (:func:`floor_roll_kernel`)."""
    inv_M = 1.0 / (im + a * a * iI)
    kz = 2 if dim == 3 else 0
    J = -(v[i, 0] + a * w[i, kz]) * inv_M
    v[i, 0] += J * im
    w[i, kz] += a * J * iI
    if dim == 3:
        J = -(v[i, 2] - a * w[i, 0]) * inv_M
        v[i, 2] += J * im
        w[i, 0] -= a * J * iI


@njit(cache=True)
def _plate_sum(F, N, n_plate, dim, Fp):
    for k in range(dim):
        s = 0.0
        for a in range(n_plate):
            s += F[N + a, k]
        Fp[k] = s


@njit(cache=True)
def friction_run_kernel(
    x, v, w, theta, F, T, diam, mass, Bi, inv_m, inv_I, bm_a, br_a, image, N, L, dim, K, law, kt_ratio, mu,
    arm, floor_kind, touch, wall_F, gravity, flow_rate, dt, skin, plate_pos, plate_vel, plate_off, plate_shift,
    plate_ext, plate_B, x_ref, plate_ref, nb_start, nb_j, nb_img, hist, step0, n_steps, n_check, F_tol, v_tol,
    plate_check_scale, x0_plate, y0_plate, strain_cap, counters, work,
):  # fmt: skip
    """Advance by up to ``n_steps`` steps of damped velocity Verlet with rotations, checking every n_check.

    ``gravity`` and ``flow_rate`` are the riverbed's body forces (:func:`body_forces_kernel`), 0 in shear.
    ``floor_kind`` 1 is the flat no-slip wall (:func:`flat_floor_kernel` after the other forces, and
    :func:`floor_roll_kernel` after each half kick of the grains it flags in ``touch``, where the frictionless
    engine zeroes their tangential velocity); 0 the frozen lattice (its particles are in the pair list).

    Per step (B_i/m_i = bm, rotational drag rate br):
        v_h = v + (dt/2)(F/m - bm v),  w_h = w + (dt/2)(T/I - br w),  x' = x + dt v_h,  theta' = theta + dt w_h;
        F', T' = the contacts at x' sliding at (v_h, w_h), xi advanced;  v' = (v_h + (dt/2) F'/m)/(1 + (dt/2) bm),
        w' likewise. The plate as in :func:`.kernels.run_kernel`. Entry and exit: x, v, w at a full step and
        F, T those of x and the stored xi. MS (status MS_REACHED) when every grain's |F| and |T| / a_i are
        below F_tol, its |v| and a_i |w| below v_tol, and the plate as in the frictionless rule.
    ``work`` accumulates (frictional work, rebuilds with contacts carried). Returns
    (status, steps_done, nb_j, nb_img, hist); the list arrays may be new, larger ones.
    """
    n_plate = plate_off.shape[0]
    nrot = w.shape[1]
    h = 0.5 * dt
    half_skin2 = 0.25 * skin * skin
    Fp = np.zeros(dim)
    _plate_sum(F, N, n_plate, dim, Fp)
    stats = np.zeros(5)
    F_tol2 = F_tol * F_tol
    v_tol2 = v_tol * v_tol
    maxd2 = 0.0
    for i in range(N):
        d2 = 0.0
        for k in range(dim):
            dd = x[i, k] - x_ref[i, k]
            d2 += dd * dd
        maxd2 = max(maxd2, d2)
    for s in range(n_steps):
        # first half kicks and drift
        for i in range(N):
            im = inv_m[i]
            bm = bm_a[i]
            for k in range(dim):
                v[i, k] += h * (F[i, k] * im - bm * v[i, k])
            iI = inv_I[i]
            br = br_a[i]
            for k in range(nrot):
                w[i, k] += h * (T[i, k] * iI - br * w[i, k])
            if floor_kind == 1 and touch[i]:
                # on the flat floor (at x): the contact point at rest before the drift
                _roll_grain(v, w, 0.5 * diam[i], im, iI, i, dim)
            d2 = 0.0
            for k in range(dim):
                x[i, k] += dt * v[i, k]
                dd = x[i, k] - x_ref[i, k]
                d2 += dd * dd
            if d2 > maxd2:
                maxd2 = d2
            if dim == 2:
                theta[i] += dt * w[i, 0]
        if n_plate > 0:
            maxd2 = max(
                maxd2,
                kn._plate_kick_drift(
                    plate_pos, plate_vel, plate_ref, Fp, plate_ext, n_plate, plate_B, dim, h, dt, False
                ),
            )
            for a in range(n_plate):
                for k in range(dim):
                    x[N + a, k] = plate_pos[k] + plate_off[a, k] - plate_shift[a, k]
        if maxd2 > half_skin2:
            nb_j, nb_img, hist = friction_rebuild_kernel(
                x, diam, image, N, L, dim, skin, plate_pos, plate_off, plate_shift, x_ref, plate_ref,
                nb_start, nb_j, nb_img, hist, counters,
            )  # fmt: skip
            maxd2 = 0.0
        bad = friction_forces_kernel(
            x, v, w, diam, N, L, dim, K, law, kt_ratio, mu, arm, plate_vel, n_plate,
            nb_start, nb_j, nb_img, hist, F, T, dt, True, False, stats,
        )  # fmt: skip
        body_forces_kernel(F, x, mass, Bi, N, gravity, flow_rate)
        if floor_kind == 1:
            _u, bad_floor = flat_floor_kernel(
                x, F, T, diam, inv_m, inv_I, N, dim, K, law, touch, wall_F, False
            )
            bad = bad or bad_floor
        work[0] += stats[2]
        if n_plate > 0:
            _plate_sum(F, N, n_plate, dim, Fp)
        # second half kicks
        for i in range(N):
            im = inv_m[i]
            c = 1.0 / (1.0 + h * bm_a[i])
            for k in range(dim):
                v[i, k] = (v[i, k] + h * F[i, k] * im) * c
            iI = inv_I[i]
            cr = 1.0 / (1.0 + h * br_a[i])
            for k in range(nrot):
                w[i, k] = (w[i, k] + h * T[i, k] * iI) * cr
            if floor_kind == 1 and touch[i]:
                _roll_grain(v, w, 0.5 * diam[i], im, iI, i, dim)
        if n_plate > 0:
            for k in range(dim):
                plate_vel[k] = (plate_vel[k] + h * (Fp[k] + plate_ext[k]) / n_plate) / (1.0 + h * plate_B)
        if bad:
            return kn.ERR_OVERLAP, s + 1, nb_j, nb_img, hist
        step = step0 + s + 1
        if step % n_check != 0:
            continue
        fmax2 = 0.0
        vmax2 = 0.0
        for i in range(N):
            f2 = 0.0
            w2 = 0.0
            for k in range(dim):
                f2 += F[i, k] * F[i, k]
                w2 += v[i, k] * v[i, k]
            a = 0.5 * diam[i]
            t2 = 0.0
            o2 = 0.0
            for k in range(nrot):
                t2 += T[i, k] * T[i, k]
                o2 += w[i, k] * w[i, k]
            t2 /= a * a
            o2 *= a * a
            if not (f2 < 1e300 and w2 < 1e300 and t2 < 1e300 and o2 < 1e300):
                return kn.ERR_NONFINITE, s + 1, nb_j, nb_img, hist
            fmax2 = max(fmax2, f2, t2)
            vmax2 = max(vmax2, w2, o2)
            if x[i, 1] < 0.0:
                return kn.ERR_BELOW_FLOOR, s + 1, nb_j, nb_img, hist
            if n_plate > 0 and x[i, 1] > plate_pos[1]:
                return kn.ERR_ABOVE_PLATE, s + 1, nb_j, nb_img, hist
        ok = True
        if n_plate > 0:
            fp2 = 0.0
            wp2 = 0.0
            for k in range(dim):
                fpp = (Fp[k] + plate_ext[k]) * plate_check_scale
                fp2 += fpp * fpp
                wp2 += plate_vel[k] * plate_vel[k]
            if not (fp2 < 1e300 and wp2 < 1e300):
                return kn.ERR_NONFINITE, s + 1, nb_j, nb_img, hist
            if fp2 >= F_tol2 or wp2 >= v_tol2:
                ok = False
        if ok and fmax2 < F_tol2 and vmax2 < v_tol2:
            return kn.MS_REACHED, s + 1, nb_j, nb_img, hist
        if n_plate > 0 and strain_cap > 0.0:
            gamma = (plate_pos[0] - x0_plate) / (0.5 * (y0_plate + plate_pos[1]))
            if abs(gamma) >= strain_cap:
                return kn.STRAIN_CAP, s + 1, nb_j, nb_img, hist
    return kn.RAN_OUT, n_steps, nb_j, nb_img, hist
