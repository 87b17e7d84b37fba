"""The frictionless driver: the full force evaluation, the fused step and the time loop (run_kernel).

Composed of :mod:`.pairs` (the neighbour loop), :mod:`.contact` (the laws), :mod:`.neighbours` (the list)
and :mod:`.motion` (kicks, the plate, the MS test). Every kernel takes the containers of
:mod:`.containers`: ``g`` Grains, ``b`` Bounds, ``nb`` Verlet, ``m`` Model, ``d`` Drive. Serial and
bit-reproducible. Units are the caller's (D = m = p = 1 for shear, D = m = g' = 1 for the riverbed).

Floors (``m.floor_kind``): 0, frozen particles (in ``x``, part of the pair list); 1, a flat mirror wall at
y = 0 (:func:`.contact.floor_normal`; the tangential force and velocity of every touching grain are set to
zero, the wall carrying the tangential load).
"""

from numba import njit

from .codes import ERR_OVERLAP, GO_ON, RAN_OUT
from .contact import body_force, floor_normal
from .motion import (
    final_kick,
    fused_plate_step,
    kick_drift,
    ms_test,
    place_plate,
    plate_final_kick,
    plate_force,
    plate_force_kernel,
    plate_kick_drift,
    zero_rows,
)
from .neighbours import pair_geometry_kernel, rebuild_kernel
from .pairs import contact_row


@njit(cache=True, inline="always")
def flat_floor_grain(yi, di, fxi, fyi, fzi, wall_F, K, law, three, want_energy):
    """Grain i on the frictionless flat floor, its net force (fxi, fyi, fzi) complete: the wall's normal
    force added, its tangential load moved to ``wall_F``. Returns (fxi, fyi, fzi, touching, U, overlap)."""
    if yi >= 0.5 * di:
        return fxi, fyi, fzi, False, 0.0, False
    fy, U, bad = floor_normal(yi, di, K, law, want_energy)
    if yi > 0.0:
        fyi += fy
        wall_F[1] -= fy
    # the wall takes the grain's whole tangential load
    wall_F[0] += fxi
    fxi = 0.0
    if three:
        wall_F[2] += fzi
        fzi = 0.0
    return fxi, fyi, fzi, True, U, bad


@njit(cache=True, error_model="numpy")
def forces_kernel(g, b, nb, m, want_energy):
    """Contact, boundary and body forces (no damping) on every particle, into ``g.F`` (N_all, dim).

    ``m.gravity`` g (force -m_i g along y) and ``m.flow_rate`` v0/H (force B_i v0 y_i/H along x) are the
    riverbed's body forces, zero in simple shear. ``g.touch[i]`` is set for grains on a flat no-slip floor,
    and ``b.wall_F`` (dim,) receives the total force of the grains on that flat floor (normal and
    tangential). Returns (U, overlap_error): the potential energy if ``want_energy`` (else 0), and whether
    some pair is closer than half its contact distance.
    """
    x, F, N = g.x, g.F, m.N
    three = len(m.plate_ext) == 3
    dim = len(m.plate_ext)
    for i in range(x.shape[0]):
        for k in range(dim):
            F[i, k] = 0.0
    if m.gravity != 0.0 or m.flow_rate != 0.0:
        for i in range(N):
            bx, by = body_force(g.mass[i], g.B_i[i], x[i, 1], m.gravity, m.flow_rate)
            F[i, 1] += by
            F[i, 0] += bx
    acc = (0.0, 0.0, 0.0, 0, 0)
    bad = False
    for i in range(N):
        zi = x[i, 2] if three else 0.0
        fxi, fyi, fzi, bad_i, acc = contact_row(
            x, F, nb, nb.start[i], nb.start[i + 1], x[i, 0], x[i, 1], zi, 0.0, 0.0, 0.0, m.K, m.law, three,
            want_energy, acc, None,
        )  # fmt: skip
        bad |= bad_i
        F[i, 0] += fxi
        F[i, 1] += fyi
        if three:
            F[i, 2] += fzi
    U = acc[0]
    if m.floor_kind == 1:
        wall_F = b.wall_F
        for k in range(dim):
            wall_F[k] = 0.0
        for i in range(N):
            fzi = F[i, 2] if three else 0.0
            fxi, fyi, fzi, on_floor, Uw, bad_w = flat_floor_grain(
                x[i, 1], g.diam[i], F[i, 0], F[i, 1], fzi, wall_F, m.K, m.law, three, want_energy
            )
            g.touch[i] = on_floor
            if on_floor:
                bad |= bad_w
                U += Uw
                F[i, 0] = fxi
                F[i, 1] = fyi
                if three:
                    F[i, 2] = fzi
    return U, bad


@njit(cache=True, error_model="numpy")
def fused_step(g, nb, m, wall_F, h, dt):
    """One whole step in a single pass over the grains (see run_kernel): forces, kicks and drift.

    The half list holds, for grain i, only grains j > i and wall particles, so when row i is done the force
    on grain i is complete and grain i is not read again in this force evaluation: it can be kicked and
    drifted at once. ``g.bm`` is B_i/m_i and ``g.kc`` is 1/(1 + (dt/2) B_i/m_i), precomputed (a division per
    grain and step costs as much as a contact). On entry F[:N] must be zero (it accumulates the rows'
    reactions); on exit it is zero again and wall particles hold this step's forces. Returns (max squared
    displacement since the list was built, overlap error).
    """
    x, v, F, N = g.x, g.v, g.F, m.N
    x_ref = nb.x_ref
    three = len(m.plate_ext) == 3
    dim = len(m.plate_ext)
    for a in range(N, x.shape[0]):
        for k in range(dim):
            F[a, k] = 0.0
    for k in range(dim):
        wall_F[k] = 0.0
    bad = False
    maxd2 = 0.0
    body = m.gravity != 0.0 or m.flow_rate != 0.0
    flat = m.floor_kind == 1
    acc = (0.0, 0.0, 0.0, 0, 0)
    k0 = nb.start[0]
    for i in range(N):
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2] if three else 0.0
        fxi = 0.0
        fyi = 0.0
        fzi = 0.0
        if body:
            bx, by = body_force(g.mass[i], g.B_i[i], yi, m.gravity, m.flow_rate)
            fyi += by
            fxi += bx
        k1 = nb.start[i + 1]
        fxi, fyi, fzi, bad_i, acc = contact_row(
            x, F, nb, k0, k1, xi, yi, zi, fxi, fyi, fzi, m.K, m.law, three, False, acc, None
        )
        bad |= bad_i
        fxi += F[i, 0]
        fyi += F[i, 1]
        if three:
            fzi += F[i, 2]
        on_floor = False
        if flat:
            fxi, fyi, fzi, on_floor, _U, _bad = flat_floor_grain(
                yi, g.diam[i], fxi, fyi, fzi, wall_F, m.K, m.law, three, False
            )
            g.touch[i] = on_floor
        k0 = k1
        im = g.inv_m[i]
        bm = g.bm[i]
        c = g.kc[i]
        ax = fxi * im
        ay = fyi * im
        az = fzi * im
        vx = (v[i, 0] + h * ax) * c
        vy = (v[i, 1] + h * ay) * c
        vz = 0.0
        if three:
            vz = (v[i, 2] + h * az) * c
        if on_floor:
            vx = 0.0
            vz = 0.0
        vx += h * (ax - bm * vx)
        vy += h * (ay - bm * vy)
        if three:
            vz += h * (az - bm * vz)
        if on_floor:
            vx = 0.0
            vz = 0.0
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
        if three:
            v[i, 2] = vz
            zi += dt * vz
            x[i, 2] = zi
            F[i, 2] = 0.0
            ddz = zi - x_ref[i, 2]
            d2 += ddz * ddz
        if d2 > maxd2:
            maxd2 = d2
    return maxd2, bad


@njit(cache=True)
def run_kernel(g, b, nb, m, d):
    """Advance by up to ``d.n_steps`` steps of the spec's damped velocity Verlet (:mod:`.motion`), checking
    every ``m.n_check``.

    Except at check steps and at the end of a block, a step is one pass over the grains
    (:func:`fused_step`): forces of row i, then grain i's second half kick, next first half kick and drift.
    At every step whose global index is a multiple of n_check the MS test (:func:`.motion.ms_test`) may end
    the run with MS_REACHED, STRAIN_CAP or a negative error code.

    Entry and exit: x, v at a full step and F = F(x). The neighbour list is rebuilt (after wrapping and
    sorting the grains by cell) whenever a particle has moved more than skin/2 since the last build;
    ``nb.counters[0]`` counts rebuilds. The per-pair constants ``nb.geo`` are recomputed on entry and at
    every rebuild. Returns (status, steps_done, nb): the list arrays may have been reallocated larger.
    """
    x, F, N, L = g.x, g.F, m.N, m.L
    dim = len(m.plate_ext)
    n_plate = b.plate_off.shape[0]
    h = 0.5 * m.dt
    dt = m.dt
    half_skin2 = 0.25 * m.skin * m.skin
    Fp = plate_force(F, N, n_plate, dim)
    dmax = 0.0
    for i in range(x.shape[0]):
        dmax = max(dmax, g.diam[i])
    if d.n_steps <= 0:
        return RAN_OUT, 0, nb
    pair_geometry_kernel(g.diam, N, L, dim, nb.start, nb.j, nb.img, nb.geo)
    maxd2 = kick_drift(g, nb.x_ref, N, dim, h, dt, False)
    if n_plate > 0:
        maxd2 = max(
            maxd2, plate_kick_drift(b, nb.plate_ref, Fp, m.plate_ext, n_plate, m.plate_B, dim, h, dt, False)
        )
    zero_rows(F, N, dim)
    place = True  # False after a fused step: fused_plate_step has placed the plate particles
    for s in range(d.n_steps):
        if n_plate > 0 and place:
            place_plate(x, N, b)
        if maxd2 > half_skin2:
            nb = rebuild_kernel(g, b, nb, N, L, dim, m.skin, dmax)
        step = d.step0 + s + 1
        check = step % m.n_check == 0
        if not (check or s == d.n_steps - 1):
            # the common step: one pass (forces, second half kick, next first half kick, drift)
            maxd2, bad = fused_step(g, nb, m, b.wall_F, h, dt)
            if bad:
                return ERR_OVERLAP, s + 1, nb
            if n_plate > 0:
                maxd2 = max(
                    maxd2,
                    fused_plate_step(
                        x, F, N, n_plate, dim, Fp, b, nb.plate_ref, m.plate_ext, m.plate_B, h, dt
                    ),
                )
                place = False
            continue
        # a check step, or the last of the block: end on a full step with F = F(x)
        place = True
        _U, bad = forces_kernel(g, b, nb, m, False)
        if n_plate > 0:
            plate_force_kernel(F, N, n_plate, dim, Fp)
        final_kick(g, N, dim, h)
        if n_plate > 0:
            plate_final_kick(b, Fp, m.plate_ext, n_plate, m.plate_B, dim, h)
        if bad:
            return ERR_OVERLAP, s + 1, nb
        if check:
            status = ms_test(g, b, m, d, Fp, None, N, dim, n_plate)
            if status != GO_ON:
                return status, s + 1, nb
        if s == d.n_steps - 1:
            return RAN_OUT, d.n_steps, nb
        maxd2 = kick_drift(g, nb.x_ref, N, dim, h, dt, False)
        if n_plate > 0:
            maxd2 = max(
                maxd2,
                plate_kick_drift(b, nb.plate_ref, Fp, m.plate_ext, n_plate, m.plate_B, dim, h, dt, False),
            )
        zero_rows(F, N, dim)
    return RAN_OUT, d.n_steps, nb
