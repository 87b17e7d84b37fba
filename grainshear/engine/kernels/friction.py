"""The frictional driver: Cundall-Strack contacts with rotations, the flat floor's rolling constraint and
the time loop (friction_run_kernel). Composed of :mod:`.pairs` (the same neighbour loop as the frictionless
engine, with ``fric``), :mod:`.contact`, :mod:`.history` and :mod:`.motion`.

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
(:func:`flat_floor_kernel` after the other forces, :func:`floor_roll_kernel` after each half kick).
Units are the caller's (D = m = p = 1 for simple shear).
"""

import numpy as np
from numba import njit

from . import motion as mo
from .codes import ERR_OVERLAP, GO_ON, RAN_OUT
from .contact import body_force, floor_normal
from .history import friction_rebuild_kernel
from .neighbours import pair_geometry_kernel
from .pairs import contact_row


@njit(cache=True, error_model="numpy")
def friction_forces_kernel(g, b, nb, spin, m, tan, update, want_energy, stats):
    """Contact forces ``g.F`` (N_all, dim) and grain torques ``spin.T`` (N, 1 or 3) with tangential history.

    ``g.v`` and ``spin.w`` are the grains' velocities at which the contact points slide (the half-step ones
    inside a step); plate particles move with ``b.plate_vel`` and do not rotate, floor particles are at
    rest. With ``update`` each contact's xi is rotated and advanced by dt v_t (a step); without, forces are
    those of the stored xi (set-up). ``stats`` receives (normal energy, tangential spring energy, frictional
    work of this call, contacts, sliding contacts); the energies only ``want_energy`` (else 0: the normal
    energy costs a logarithm per contact). Returns the overlap error flag.
    """
    x, F, T, N = g.x, g.F, spin.T, m.N
    three = len(m.plate_ext) == 3
    dim = len(m.plate_ext)
    for i in range(x.shape[0]):
        for k in range(dim):
            F[i, k] = 0.0
    for i in range(N):
        for k in range(T.shape[1]):
            T[i, k] = 0.0
    n_plate = b.plate_off.shape[0]
    acc = (0.0, 0.0, 0.0, 0, 0)
    bad = False
    for i in range(N):
        fric = (i, g.v, spin.w, T, spin.hist, b.plate_vel, g.diam, N, n_plate, tan.kt_ratio, tan.mu, tan.arm,
                m.dt, update)  # fmt: skip
        zi = x[i, 2] if three else 0.0
        fzi = F[i, 2] if three else 0.0
        fxi, fyi, fzi, bad_i, acc = contact_row(
            x, F, nb, nb.start[i], nb.start[i + 1], x[i, 0], x[i, 1], zi, F[i, 0], F[i, 1], fzi, m.K, m.law,
            three, want_energy, acc, fric,
        )  # fmt: skip
        bad |= bad_i
        F[i, 0] = fxi
        F[i, 1] = fyi
        if three:
            F[i, 2] = fzi
    stats[0] = acc[0]
    stats[1] = acc[1]
    stats[2] = acc[2]
    stats[3] = acc[3]
    stats[4] = acc[4]
    return bad


@njit(cache=True)
def body_forces_kernel(F, x, mass, Bi, N, gravity, flow_rate):
    """Add the riverbed's body forces (:func:`.contact.body_force`; zero in simple shear)."""
    if gravity != 0.0 or flow_rate != 0.0:
        for i in range(N):
            bx, by = body_force(mass[i], Bi[i], x[i, 1], gravity, flow_rate)
            F[i, 1] += by
            F[i, 0] += bx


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
    x, F, T, diam, touch, wall_F = g.x, g.F, spin.T, g.diam, g.touch, b.wall_F
    dim = len(m.plate_ext)
    U = 0.0
    bad = False
    for k in range(dim):
        wall_F[k] = 0.0
    for i in range(m.N):
        di = diam[i]
        yi = x[i, 1]
        if yi >= 0.5 * di:
            touch[i] = False
            continue
        touch[i] = True
        fy, Uw, bad_w = floor_normal(yi, di, m.K, m.law, want_energy)
        bad |= bad_w
        if yi > 0.0:
            U += Uw
            F[i, 1] += fy
            wall_F[1] -= fy
        a = 0.5 * di
        im = g.inv_m[i]
        iI = spin.inv_I[i]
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
def friction_step_forces(g, b, nb, spin, m, tan, stats):
    """The forces of a step at the drifted positions: contacts (stretches advanced), body forces, the flat
    floor. Returns the overlap error flag; ``stats`` as :func:`friction_forces_kernel`'s."""
    bad = friction_forces_kernel(g, b, nb, spin, m, tan, True, False, stats)
    body_forces_kernel(g.F, g.x, g.mass, g.B_i, m.N, m.gravity, m.flow_rate)
    if m.floor_kind == 1:
        _u, bad_floor = flat_floor_kernel(g, spin, b, m, False)
        bad = bad or bad_floor
    return bad


@njit(cache=True)
def friction_run_kernel(g, b, nb, spin, m, tan, d):
    """Advance by up to ``d.n_steps`` steps of damped velocity Verlet with rotations, checking every n_check.

    Per step (B_i/m_i = bm, rotational drag rate br):
        v_h = v + (dt/2)(F/m - bm v),  w_h = w + (dt/2)(T/I - br w),  x' = x + dt v_h,  theta' = theta + dt w_h;
        F', T' = the contacts at x' sliding at (v_h, w_h), xi advanced;  v' = (v_h + (dt/2) F'/m)/(1 + (dt/2) bm),
        w' likewise. The plate as in :func:`.frictionless.run_kernel`. Grains on the flat floor have their
        contact point brought to rest after each half kick. Entry and exit: x, v, w at a full step and F, T
        those of x and the stored xi. The MS test (:func:`.motion.ms_test` with ``spin``) also asks |T| / a_i
        and a_i |w| of every grain. ``spin.work`` accumulates the frictional work. Returns
        (status, steps_done, nb, spin); the list arrays and the stretches may be new, larger ones.
    """
    x, v, F, N, L, dt = g.x, g.v, g.F, m.N, m.L, m.dt
    dim, n_plate, nrot = len(m.plate_ext), b.plate_off.shape[0], spin.w.shape[1]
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
    for s in range(d.n_steps):
        # first half kicks and drift
        w, T = spin.w, spin.T
        for i in range(N):
            im = g.inv_m[i]
            bm = g.bm[i]
            for k in range(dim):
                v[i, k] += h * (F[i, k] * im - bm * v[i, k])
            iI = spin.inv_I[i]
            br = spin.br[i]
            for k in range(nrot):
                w[i, k] += h * (T[i, k] * iI - br * w[i, k])
            if m.floor_kind == 1 and g.touch[i]:
                # on the flat floor (at x): the contact point at rest before the drift
                roll_grain(v, w, 0.5 * g.diam[i], im, iI, i, dim)
            d2 = mo.drift(x, v, nb.x_ref, i, dim, dt)
            if d2 > maxd2:
                maxd2 = d2
            if dim == 2:
                spin.theta[i] += dt * w[i, 0]
        if n_plate > 0:
            maxd2 = max(
                maxd2,
                mo.plate_kick_drift(b, nb.plate_ref, Fp, m.plate_ext, n_plate, m.plate_B, dim, h, dt, False),
            )
            mo.place_plate(x, N, b)
        if maxd2 > half_skin2:
            nb, spin = friction_rebuild_kernel(g, b, nb, spin, N, L, dim, m.skin)
            maxd2 = 0.0
        bad = friction_step_forces(g, b, nb, spin, m, tan, stats)
        spin.work[0] += stats[2]
        if n_plate > 0:
            mo.plate_force_kernel(F, N, n_plate, dim, Fp)
        # second half kicks
        w, T = spin.w, spin.T
        for i in range(N):
            im = g.inv_m[i]
            c = 1.0 / (1.0 + h * g.bm[i])
            for k in range(dim):
                v[i, k] = (v[i, k] + h * F[i, k] * im) * c
            iI = spin.inv_I[i]
            cr = 1.0 / (1.0 + h * spin.br[i])
            for k in range(nrot):
                w[i, k] = (w[i, k] + h * T[i, k] * iI) * cr
            if m.floor_kind == 1 and g.touch[i]:
                roll_grain(v, w, 0.5 * g.diam[i], im, iI, i, dim)
        if n_plate > 0:
            mo.plate_final_kick(b, Fp, m.plate_ext, n_plate, m.plate_B, dim, h)
        if bad:
            return ERR_OVERLAP, s + 1, nb, spin
        step = d.step0 + s + 1
        if step % m.n_check != 0:
            continue
        status = mo.ms_test(g, b, m, d, Fp, spin, N, dim, n_plate)
        if status != GO_ON:
            return status, s + 1, nb, spin
    return RAN_OUT, d.n_steps, nb, spin
