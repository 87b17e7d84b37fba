"""The integrator's pieces, written once: the grains' half kicks and drift, the rigid plate's coupling to the
grains (the contact force on it, its kicks and drift, its particles placed), the MS test and the strain.

The scheme is the spec's damped velocity Verlet, grains:
    v_h = v + (dt/2)(F/m - (B_i/m) v);  x' = x + dt v_h;  v' = (v_h + (dt/2) F(x')/m) / (1 + (dt/2) B_i/m).
The plate is one rigid body of n_plate unit-mass particles with drag plate_B per particle, driven by
``plate_ext`` (the total external force F_ext); it is integrated the same way with the mean force per
particle. Grains on the flat no-slip floor (``touch``) keep zero tangential velocity. Units are the caller's.
"""

import numpy as np
from numba import njit

from ...model.geometry.shear_plate import plate_strain
from .codes import ERR_ABOVE_PLATE, ERR_BELOW_FLOOR, ERR_NONFINITE, GO_ON, MS_REACHED, STRAIN_CAP

#: gamma of the plate (:func:`grainshear.model.geometry.shear_plate.plate_strain`, compiled)
plate_strain_kernel = njit(cache=True, inline="always")(plate_strain)


@njit(cache=True, inline="always")
def hold_on_floor(v, i, dim):
    """A grain on the flat no-slip floor keeps zero tangential velocity (x, and z in 3D)."""
    v[i, 0] = 0.0
    if dim == 3:
        v[i, 2] = 0.0


@njit(cache=True, inline="always")
def drift(x, v, x_ref, i, dim, dt):
    """x_i += dt v_i; returns grain i's squared displacement since the list was built."""
    d2 = 0.0
    for k in range(dim):
        x[i, k] += dt * v[i, k]
        dd = x[i, k] - x_ref[i, k]
        d2 += dd * dd
    return d2


@njit(cache=True)
def kick_drift(g, x_ref, N, dim, h, dt, fused):
    """Grains: (if ``fused``) the second half kick of the step just finished, then the first half kick and
    the drift of the next; returns the largest squared displacement since the last list build."""
    x, v, F, inv_m, Bi, touch = g.x, g.v, g.F, g.inv_m, g.B_i, g.touch
    maxd2 = 0.0
    for i in range(N):
        im = inv_m[i]
        bm = Bi[i] * im
        if fused:
            c = 1.0 / (1.0 + h * bm)
            for k in range(dim):
                v[i, k] = (v[i, k] + h * F[i, k] * im) * c
            if touch[i]:
                hold_on_floor(v, i, dim)
        for k in range(dim):
            v[i, k] += h * (F[i, k] * im - bm * v[i, k])
        if touch[i]:
            hold_on_floor(v, i, dim)
        d2 = drift(x, v, x_ref, i, dim, dt)
        if d2 > maxd2:
            maxd2 = d2
    return maxd2


@njit(cache=True)
def zero_rows(F, N, dim):
    for i in range(N):
        for k in range(dim):
            F[i, k] = 0.0


@njit(cache=True)
def final_kick(g, N, dim, h):
    """Grains: the second half kick v' = (v_h + (dt/2) F/m) / (1 + (dt/2) B_i/m)."""
    v, F, inv_m, Bi, touch = g.v, g.F, g.inv_m, g.B_i, g.touch
    for i in range(N):
        im = inv_m[i]
        c = 1.0 / (1.0 + h * Bi[i] * im)
        for k in range(dim):
            v[i, k] = (v[i, k] + h * F[i, k] * im) * c
        if touch[i]:
            hold_on_floor(v, i, dim)


# ---------------------------------------------------------------------------------------------- the plate
@njit(cache=True)
def plate_force_kernel(F, N, n_plate, dim, out):
    """Sum the contact forces on the plate particles into ``out`` (dim,)."""
    for k in range(dim):
        s = 0.0
        for a in range(n_plate):
            s += F[N + a, k]
        out[k] = s


@njit(cache=True)
def plate_force(F, N, n_plate, dim):
    """A new (dim,) array holding the contact force on the plate (:func:`plate_force_kernel`)."""
    Fp = np.zeros(dim)
    plate_force_kernel(F, N, n_plate, dim, Fp)
    return Fp


@njit(cache=True, inline="always")
def place_plate(x, N, b):
    """The plate particles put at the plate's position (offsets less their wrap shifts)."""
    for a in range(b.plate_off.shape[0]):
        for k in range(x.shape[1]):
            x[N + a, k] = b.plate_pos[k] + b.plate_off[a, k] - b.plate_shift[a, k]


@njit(cache=True)
def plate_kick_drift(b, plate_ref, Fp, plate_ext, n_plate, plate_B, dim, h, dt, fused):
    """The rigid plate: as :func:`kick_drift`, with the mean force per plate particle (unit mass)."""
    plate_pos, plate_vel = b.plate_pos, b.plate_vel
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


@njit(cache=True, inline="always")
def plate_final_kick(b, Fp, plate_ext, n_plate, plate_B, dim, h):
    """The plate's second half kick, as :func:`final_kick`."""
    for k in range(dim):
        b.plate_vel[k] = (b.plate_vel[k] + h * (Fp[k] + plate_ext[k]) / n_plate) / (1.0 + h * plate_B)


@njit(cache=True, error_model="numpy")
def fused_plate_step(x, F, N, n_plate, dim, Fp, b, plate_ref, plate_ext, plate_B, h, dt):
    """The plate's part of a fused step, in one call: the contact force on it into ``Fp`` (as
    plate_force_kernel), its second and next first half kicks and drift (as plate_kick_drift with
    ``fused``), and its particles placed at the new position. Returns its squared displacement since the
    list was built."""
    plate_pos, plate_vel, plate_off, plate_shift = b.plate_pos, b.plate_vel, b.plate_off, b.plate_shift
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


# ------------------------------------------------------------------------------------ the MS test, gamma
@njit(cache=True, inline="always")
def escaped(x, i, plate_pos, n_plate):
    """ERR_BELOW_FLOOR or ERR_ABOVE_PLATE when grain i has left the box through the floor or the plate, else
    0."""
    if x[i, 1] < 0.0:
        return ERR_BELOW_FLOOR
    if n_plate > 0 and x[i, 1] > plate_pos[1]:
        return ERR_ABOVE_PLATE
    return 0


@njit(cache=True, inline="always")
def strain_capped(b, d, n_plate):
    """Whether the plate's strain gamma since (d.x0_plate, d.y0_plate) has reached the cap d.strain_cap."""
    if n_plate > 0 and d.strain_cap > 0.0:
        gamma = plate_strain_kernel(d.x0_plate, d.y0_plate, b.plate_pos[0], b.plate_pos[1])
        return abs(gamma) >= d.strain_cap
    return False


@njit(cache=True)
def ms_test(g, b, m, d, Fp, spin, N, dim, n_plate):
    """The spec's mechanical-stability test at a full step: MS_REACHED when every grain's net force is below
    F_tol and its speed below v_tol, and the plate's net force times ``plate_check_scale`` (1: the total, as
    the LAMMPS cross-check does; 1/n_plate: per plate particle) and its speed likewise; for frictional
    grains (``spin`` not None) also |T_i| / a_i and a_i |w_i| (a_i = D_i / 2). Else STRAIN_CAP when the
    strain reached its cap, a negative error code, or GO_ON."""
    x, v, F = g.x, g.v, g.F
    F_tol2 = m.F_tol * m.F_tol
    v_tol2 = m.v_tol * m.v_tol
    fmax2 = 0.0
    vmax2 = 0.0
    for i in range(N):
        f2 = 0.0
        w2 = 0.0
        for k in range(dim):
            f2 += F[i, k] * F[i, k]
            w2 += v[i, k] * v[i, k]
        t2 = 0.0
        o2 = 0.0
        if spin is not None:
            a = 0.5 * g.diam[i]
            for k in range(spin.T.shape[1]):
                t2 += spin.T[i, k] * spin.T[i, k]
                o2 += spin.w[i, k] * spin.w[i, k]
            t2 /= a * a
            o2 *= a * a
        if not (f2 < 1e300 and w2 < 1e300 and t2 < 1e300 and o2 < 1e300):  # NaN or inf
            return ERR_NONFINITE
        fmax2 = max(fmax2, f2, t2)
        vmax2 = max(vmax2, w2, o2)
        err = escaped(x, i, b.plate_pos, n_plate)
        if err != 0:
            return err
    ok = True
    if n_plate > 0:
        fp2 = 0.0
        wp2 = 0.0
        for k in range(dim):
            fpp = (Fp[k] + m.plate_ext[k]) * m.plate_check_scale
            fp2 += fpp * fpp
            wp2 += b.plate_vel[k] * b.plate_vel[k]
        if not (fp2 < 1e300 and wp2 < 1e300):
            return ERR_NONFINITE
        if fp2 >= F_tol2 or wp2 >= v_tol2:
            ok = False
    if ok and fmax2 < F_tol2 and vmax2 < v_tol2:
        return MS_REACHED
    if strain_capped(b, d, n_plate):
        return STRAIN_CAP
    return GO_ON
