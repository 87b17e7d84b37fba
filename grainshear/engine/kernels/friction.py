"""The frictional driver: Cundall-Strack contacts with rotations, the flat floor's rolling constraint and
the time loop (friction_run_kernel). Composed of :mod:`.contact` (the normal law and the tangential spring),
:mod:`.history` and :mod:`.motion`, with its own pass over the grains (:func:`friction_pass`: the row loop,
then each grain's body forces, floor and kicks as soon as its row is done; a common step is one pass).

The contact (grain-grain, grain-plate and grain-floor particle alike), for a pair (i, j) at centre distance
r < D_ij, n = (x_i - x_j) / r: the normal force of the frictionless law; the tangential spring of
:func:`.contact.tangential_force` with k_t = kt_ratio K / D_ij, advanced by dt v_t, v_t = (v_i - v_j)_t -
(a_i w_i + a_j w_j) x n the sliding velocity of the contact point (a_i = D_i / 2); torques T_i = -a_i n x
F_t and T_j = -a_j n x F_t (``arm`` 0), or with a_i - delta / 2 in the torques only (``arm`` 1: LAMMPS
``pair_style granular``, for the cross-check). This is LAMMPS's ``tangential linear_history k_t 0 mu``.

Rotations: 2D one angular velocity w (and angle theta) per grain, 3D a vector w; I = m D^2 / 8 (disks) or
m D^2 / 10 (spheres); drag torque -B_r w with B_r / I = rot_drag B_i / m_i. The plate translates only.

The flat no-slip floor (``floor_kind`` 1) with rotating grains: a grain touching the wall (y_i < D_i / 2)
has its contact point at rest, u = v_i + w_i x (-a_i e_y) = 0 along the floor; it may roll, not slide
(:func:`floor_grain` once the grain's other forces are complete, :func:`roll_grain` after each half kick;
:func:`flat_floor_kernel` and :func:`floor_roll_kernel` are those for every grain, outside a step).
Units are the caller's (D = m = p = 1 for simple shear).
"""

import math

import numpy as np
from numba import njit

from . import motion as mo
from .codes import ERR_OVERLAP, GO_ON, RAN_OUT
from .contact import (
    FRAME_EPS,
    body_force,
    floor_normal,
    pair_energy_kernel,
    pair_force_kernel,
    tangent_stretch_2d,
    tangential_force,
    tangential_force_2d,
)
from .history import friction_rebuild_kernel
from .neighbours import pair_geometry_kernel

#: the parts of a :func:`friction_pass` (a bit mask): the list's rows (contact forces and torques, with
#: ``g.F`` and ``spin.T`` zeroed first), each grain's body forces and flat floor once its row is done, its
#: second half kick, its first half kick and drift
ROWS, FINISH, KICK2, KICK1 = 1, 2, 4, 8
#: a whole step in one pass (:func:`friction_run_kernel`'s common step)
FUSED = ROWS | FINISH | KICK2 | KICK1


@njit(cache=True, error_model="numpy")
def friction_forces_kernel(g, b, nb, spin, m, tan, dt, update, want_energy, stats):
    """Contact forces ``g.F`` (N_all, dim) and grain torques ``spin.T`` (N, 1 or 3) with tangential history:
    :func:`friction_pass`'s rows alone (body forces and the flat floor are the caller's). Returns the overlap
    error flag."""
    bad, _d2 = friction_pass(g, b, nb, spin, m, tan, dt, 0.5 * dt, update, want_energy, stats, ROWS, 0.0)
    return bad


@njit(cache=True, error_model="numpy")
def friction_pass(g, b, nb, spin, m, tan, dt, h, update, want_energy, stats, parts, maxd2):
    """One pass over the grains doing the ``parts`` (:data:`ROWS` | :data:`FINISH` | :data:`KICK2` |
    :data:`KICK1`) of a step of ``dt = 2 h``, each grain's in that order.

    ROWS: contact forces ``g.F`` (N_all, dim) and grain torques ``spin.T`` (N, 1 or 3) with tangential
    history. ``g.v`` and ``spin.w`` are the grains' velocities at which the contact points slide (the
    half-step ones inside a step); plate particles move with ``b.plate_vel`` and do not rotate, floor
    particles are at rest. With ``update`` each contact's xi is rotated and advanced by dt v_t (a step of
    ``dt``: the MD step, or FIRE's); without, forces are those of the stored xi (set-up). ``stats`` receives
    (normal energy, tangential spring energy, frictional work of this call, contacts, sliding contacts); the
    energies only ``want_energy`` (else 0: the normal energy costs a logarithm per contact).

    The half list holds, for grain i, only grains j > i and wall particles, so when row i is done grain i's
    force and torque are complete and grain i is not read again. So the rest of its step can follow at once,
    as in :func:`.frictionless.fused_step`. FINISH: its body forces (:func:`.contact.body_force`) and the flat
    no-slip floor (:func:`floor_grain`, ``b.wall_F`` zeroed first). KICK2: its second half kick, translation
    and rotation, ``v = (v + h F / m) / (1 + h bm)`` (and ``w`` with ``T / I``, ``br``), then the floor's
    rolling rule. KICK1: the next step's first half kick ``v += h (F / m - bm v)``, the rolling rule, the
    drift ``x += dt v`` and (2D) the angle. A part done for each grain in turn is the same arithmetic in
    the same order as the part done for all grains in a pass of its own: the fused step is bit-identical.

    Returns (overlap error flag, the largest squared displacement since the list was built, ``maxd2``
    included (KICK1; else ``maxd2``)).

    The row loop is the frictional twin of :func:`.pairs.contact_row` (the same pair vector, normal law and
    overlap test, then :func:`.contact.tangential_force`), written over plain arrays taken from the
    containers once a call: arrays passed to an inlined helper, or read from a container, are
    reference-counted by numba at every use (measured 2.5 to 7 times slower per row, and 3 times slower
    per step for kick helpers that read the containers), so neither the row nor the kicks are helpers.
    """
    x, v, w, diam, F, T, hist = g.x, g.v, spin.w, g.diam, g.F, spin.T, spin.hist
    inv_m, bm_a, inv_I, br_a, touch, x_ref, theta = (
        g.inv_m,
        g.bm,
        spin.inv_I,
        spin.br,
        g.touch,
        nb.x_ref,
        spin.theta,
    )
    mass, B_i, wall_F = g.mass, g.B_i, b.wall_F
    nb_start, nb_j, nb_img, plate_vel = nb.start, nb.j, nb.img, b.plate_vel
    N, L, K, law, dim = m.N, m.L, m.K, m.law, len(m.plate_ext)
    kt_ratio, mu, arm = tan.kt_ratio, tan.mu, tan.arm
    n_plate = b.plate_off.shape[0]
    N_all = x.shape[0]
    rows = (parts & ROWS) != 0
    body = (parts & FINISH) != 0 and (m.gravity != 0.0 or m.flow_rate != 0.0)
    flat = m.floor_kind == 1
    floor = (parts & FINISH) != 0 and flat
    kick2 = (parts & KICK2) != 0
    kick1 = (parts & KICK1) != 0
    nw = w.shape[1]
    if rows:
        for i in range(N_all):
            for k in range(dim):
                F[i, k] = 0.0
        for i in range(N):
            for k in range(T.shape[1]):
                T[i, k] = 0.0
    if floor:
        for k in range(dim):
            wall_F[k] = 0.0
    Un = 0.0
    Ut = 0.0
    Wf = 0.0
    nc = 0
    ns = 0
    bad = False
    for i in range(N):
        ai = 0.5 * diam[i]
        k_end = nb_start[i + 1] if rows else nb_start[i]
        for kk in range(nb_start[i], k_end):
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
            fr = pair_force_kernel(r2, dij, K, law)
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
            kt = kt_ratio * K / dij
            fcrit = mu * fn
            hx = hist[kk, 0]
            hy = hist[kk, 1]
            hz = 0.0
            if dim == 3:
                hz = hist[kk, 2]
            if dim == 2 and update and abs(hx * nx + hy * ny) * kt > FRAME_EPS * fcrit:
                # the stretch is turned into the tangent plane: the law on xi_t along t = (-n_y, n_x)
                vts = nx * vry - ny * vrx - wrz
                hs = tangent_stretch_2d(hx, hy, nx, ny)
                fts, hs, slid, wf = tangential_force_2d(hs, vts, kt, fcrit, dt)
                fsx = -fts * ny
                fsy = fts * nx
                fsz = 0.0
                hx = -hs * ny
                hy = hs * nx
            else:
                vnn = vrx * nx + vry * ny + vrz * nz
                # v_t - (wr x n)
                vtx = vrx - vnn * nx - (wry * nz - wrz * ny)
                vty = vry - vnn * ny - (wrz * nx - wrx * nz)
                vtz = vrz - vnn * nz - (wrx * ny - wry * nx)
                fsx, fsy, fsz, hx, hy, hz, slid, wf = tangential_force(
                    hx, hy, hz, nx, ny, nz, vtx, vty, vtz, kt, fcrit, dt, update
                )
            nc += 1
            if slid:
                ns += 1
                Wf += wf
            hist[kk, 0] = hx
            hist[kk, 1] = hy
            if dim == 3:
                hist[kk, 2] = hz
            if want_energy:
                Un += pair_energy_kernel(r2, dij, K, law)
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
        if body:
            bx, by = body_force(mass[i], B_i[i], x[i, 1], m.gravity, m.flow_rate)
            F[i, 1] += by
            F[i, 0] += bx
        if floor:
            _uw, bad_w = floor_grain(i, x, F, T, touch, diam, inv_m, inv_I, wall_F, K, law, dim, False)
            bad |= bad_w
        im = inv_m[i]
        iI = inv_I[i]
        if kick2:
            c = 1.0 / (1.0 + h * bm_a[i])
            for k in range(dim):
                v[i, k] = (v[i, k] + h * F[i, k] * im) * c
            cr = 1.0 / (1.0 + h * br_a[i])
            for k in range(nw):
                w[i, k] = (w[i, k] + h * T[i, k] * iI) * cr
            if flat and touch[i]:
                roll_grain(v, w, ai, im, iI, i, dim)
        if kick1:
            bm = bm_a[i]
            for k in range(dim):
                v[i, k] += h * (F[i, k] * im - bm * v[i, k])
            br = br_a[i]
            for k in range(nw):
                w[i, k] += h * (T[i, k] * iI - br * w[i, k])
            if flat and touch[i]:
                # on the flat floor (at x): the contact point at rest before the drift
                roll_grain(v, w, ai, im, iI, i, dim)
            d2 = 0.0
            for k in range(dim):
                x[i, k] += dt * v[i, k]
                dd = x[i, k] - x_ref[i, k]
                d2 += dd * dd
            if d2 > maxd2:
                maxd2 = d2
            if dim == 2:
                theta[i] += dt * w[i, 0]
    stats[0] = Un
    stats[1] = Ut
    stats[2] = Wf
    stats[3] = nc
    stats[4] = ns
    return bad, maxd2


@njit(cache=True)
def body_forces_kernel(F, x, mass, Bi, N, gravity, flow_rate):
    """Add the riverbed's body forces (:func:`.contact.body_force`; zero in simple shear)."""
    if gravity != 0.0 or flow_rate != 0.0:
        for i in range(N):
            bx, by = body_force(mass[i], Bi[i], x[i, 1], gravity, flow_rate)
            F[i, 1] += by
            F[i, 0] += bx


@njit(cache=True)
def floor_grain(i, x, F, T, touch, diam, inv_m, inv_I, wall_F, K, law, dim, want_energy):
    """Grain i and the flat no-slip wall (:func:`flat_floor_kernel`), its force and torque complete: sets
    ``touch[i]``; returns (energy, overlap error)."""
    di = diam[i]
    yi = x[i, 1]
    if yi >= 0.5 * di:
        touch[i] = False
        return 0.0, False
    touch[i] = True
    fy, Uw, bad = floor_normal(yi, di, K, law, want_energy)
    U = 0.0
    if yi > 0.0:
        U = Uw
        F[i, 1] += fy
        wall_F[1] -= fy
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
def flat_floor_kernel(g, spin, b, m, want_energy):
    """The flat no-slip wall at y = 0 for rotating grains: a grain touches it when y_i < a_i = D_i / 2.

    Normal force: the frictionless engine's (:func:`.contact.floor_normal`). Tangential: the force f_w the
    wall exerts at the contact point c = x_i - a_i e_y so that the contact point's velocity
    u = v_i + w_i x (-a_i e_y) (2D: u_x = v_x + a w; 3D also u_z = v_z - a w_x) does not change:
    f_w = -(F_x / m + a T_z / I) / (1/m + a^2/I) along x (and likewise along z), with its torque
    (-a e_y) x f_w added to ``T``. The grain may roll, not slide. ``F`` and ``T`` must already hold every
    other force and torque (contacts, body forces). ``touch[i]`` is set for touching grains; ``wall_F``
    (dim,) receives the force of the grains on the wall (normal, and -f_w). Returns (U, overlap_error).
    """
    wall_F = b.wall_F
    dim = len(m.plate_ext)
    U = 0.0
    bad = False
    for k in range(dim):
        wall_F[k] = 0.0
    x, F, T, touch, diam, inv_m, inv_I = g.x, g.F, spin.T, g.touch, g.diam, g.inv_m, spin.inv_I
    for i in range(m.N):
        Uw, bad_w = floor_grain(i, x, F, T, touch, diam, inv_m, inv_I, wall_F, m.K, m.law, dim, want_energy)
        U += Uw
        bad |= bad_w
    return U, bad


@njit(cache=True)
def floor_roll_kernel(v, w, diam, inv_m, inv_I, touch, N, dim):
    """Bring the contact point of every grain touching the flat floor to rest: the impulse J = -u / (1/m +
    a^2/I) at the contact point, shared by translation (J / m) and rotation (a J / I), for each tangential
    direction (2D: u = v_x + a w; 3D: u_x = v_x + a w_z and u_z = v_z - a w_x). It only removes kinetic
    energy: Delta E = -u^2 / (2 (1/m + a^2/I))."""
    for i in range(N):
        if touch[i]:
            roll_grain(v, w, 0.5 * diam[i], inv_m[i], inv_I[i], i, dim)


@njit(cache=True)
def roll_grain(v, w, a, im, iI, i, dim):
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
def friction_step_forces(g, b, nb, spin, m, tan, dt, stats):
    """The forces of a step of ``dt`` at the drifted positions: contacts (stretches advanced by dt v_t), body
    forces, the flat floor. Returns the overlap error flag; ``stats`` as :func:`friction_forces_kernel`'s."""
    bad, _d2 = friction_pass(g, b, nb, spin, m, tan, dt, 0.5 * dt, True, False, stats, ROWS | FINISH, 0.0)
    return bad


@njit(cache=True)
def first_half(g, b, nb, spin, m, tan, h, dt, maxd2):
    """Every grain's first half kick and drift (:func:`friction_pass`'s KICK1). Returns the largest squared
    displacement since the list was built, ``maxd2`` included."""
    _bad, maxd2 = friction_pass(g, b, nb, spin, m, tan, dt, h, False, False, np.zeros(5), KICK1, maxd2)
    return maxd2


@njit(cache=True)
def friction_run_kernel(g, b, nb, spin, m, tan, d):
    """Advance by up to ``d.n_steps`` steps of damped velocity Verlet with rotations, checking every n_check.

    Per step (B_i/m_i = bm, rotational drag rate br):
        v_h = v + (dt/2)(F/m - bm v),  w_h = w + (dt/2)(T/I - br w),  x' = x + dt v_h,  theta' = theta + dt w_h;
        F', T' = the contacts at x' sliding at (v_h, w_h), xi advanced;  v' = (v_h + (dt/2) F'/m)/(1 + (dt/2) bm),
        w' likewise. The plate as in :func:`.frictionless.run_kernel`. Grains on the flat floor have their
        contact point brought to rest after each half kick. Entry and exit: x, v, w at a full
        step and F, T those of x and the stored xi. The MS test (:func:`.motion.ms_test` with ``spin``) also
        asks |T| / a_i and a_i |w| of every grain. ``spin.work`` accumulates the frictional work. Returns
        (status, steps_done, nb, spin); the list arrays and the stretches may be new, larger ones.
    """
    x, F, N, L, dt = g.x, g.F, m.N, m.L, m.dt
    dim, n_plate = len(m.plate_ext), b.plate_off.shape[0]
    h = 0.5 * dt
    half_skin2 = 0.25 * m.skin * m.skin
    Fp = mo.plate_force(F, N, n_plate, dim)
    stats = np.zeros(5)
    pair_geometry_kernel(g.diam, N, L, dim, nb.start, nb.j, nb.img, nb.geo)
    maxd2 = 0.0
    for i in range(N):
        d2 = 0.0
        for k in range(dim):
            dd = x[i, k] - nb.x_ref[i, k]
            d2 += dd * dd
        maxd2 = max(maxd2, d2)
    if d.n_steps <= 0:
        return RAN_OUT, 0, nb, spin
    maxd2 = first_half(g, b, nb, spin, m, tan, h, dt, maxd2)
    for s in range(d.n_steps):
        if n_plate > 0:
            maxd2 = max(
                maxd2,
                mo.plate_kick_drift(b, nb.plate_ref, Fp, m.plate_ext, n_plate, m.plate_B, dim, h, dt, False),
            )
            mo.place_plate(x, N, b)
        if maxd2 > half_skin2:
            nb, spin = friction_rebuild_kernel(g, b, nb, spin, N, L, dim, m.skin)
            maxd2 = 0.0
        step = d.step0 + s + 1
        check = step % m.n_check == 0
        last = s == d.n_steps - 1
        # the common step in one pass; a check step, or the last of the block, ends on a full step (F, T those
        # of x) before its first half kick
        parts = ROWS | FINISH | KICK2 if check or last else FUSED
        bad, maxd2 = friction_pass(g, b, nb, spin, m, tan, dt, h, True, False, stats, parts, maxd2)
        spin.work[0] += stats[2]
        if n_plate > 0:
            mo.plate_force_kernel(F, N, n_plate, dim, Fp)
            mo.plate_final_kick(b, Fp, m.plate_ext, n_plate, m.plate_B, dim, h)
        if bad:
            return ERR_OVERLAP, s + 1, nb, spin
        if check:
            status = mo.ms_test(g, b, m, d, Fp, spin, N, dim, n_plate)
            if status != GO_ON:
                return status, s + 1, nb, spin
        if last:
            break
        if parts != FUSED:
            maxd2 = first_half(g, b, nb, spin, m, tan, h, dt, maxd2)
    return RAN_OUT, d.n_steps, nb, spin
