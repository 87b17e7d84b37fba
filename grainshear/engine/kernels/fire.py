"""The FIRE finish's kernels: damped dynamics until the state is near MS, then FIRE to the MS state.

The plain protocol relaxes the last stretch to an MS packing with the damped dynamics itself. Near the end
the residual force decays like exp(-k t / B) along the softest mode (stiffness k), which at B = Gamma = 5
takes most of a run's steps (measured at 2D L = 10, Sigma = 0.12: one to two thirds). FIRE (Bitzek et al.,
PRL 97, 170201 (2006); the FIRE 2.0 form of Guenole et al., Comput. Mater. Sci. 175, 109584 (2020)) is
inertial with adaptive damping, so it relaxes soft modes at rate ~ sqrt(k / m) instead.

:func:`finish_kernel` runs the spec's damped velocity Verlet (:func:`.frictionless.run_kernel`, unchanged
and bit for bit) in stretches of ``n_check`` steps and watches the residual (largest net force on a grain,
and the plate's net force as the MS test weighs it). When the rule of its docstring says the run is on its
last tail, it switches to FIRE on the same force field (contacts, boundaries, body forces, the plate's
F_ext; no damping), and FIRE runs until every grain force and the plate's net force are below F_tol.
Velocities are then set to zero: a minimiser's end point is at rest, so the MS test of the damped dynamics
(speeds below v_tol) holds there too. In the driven stage FIRE's end point must match the damped tail's
predicted one, or the attempt is undone. Each FIRE iteration costs one force evaluation and counts as a step.

Same indexing, containers and units as :mod:`.frictionless`. ``saved.state`` (float64, FIRE_STATE_LEN)
carries the finish between calls (blocks of a stage); its slots are the S_* constants.
"""

import numpy as np
from numba import njit

from .codes import ERR_NONFINITE, ERR_OVERLAP, MS_REACHED, RAN_OUT, STRAIN_CAP
from .frictionless import forces_kernel
from .motion import drift, escaped, hold_on_floor, place_plate, plate_force_kernel, strain_capped
from .neighbours import pair_geometry_kernel, rebuild_kernel

# FIRE 2.0 constants (Guenole et al. 2020, Table 1); dt_min is a multiple of the MD step dt, dt_max is given
FIRE_N_DELAY = 20
FIRE_F_INC = 1.1
FIRE_F_DEC = 0.5
FIRE_ALPHA0 = 0.25
FIRE_F_ALPHA = 0.99
FIRE_DT_MIN_FACTOR = 0.02

# slots of the finish's bookkeeping ``state``
(
    S_MODE,
    S_DT,
    S_ALPHA,
    S_NPOS,
    S_LAMBDA,
    S_R0,
    S_R1,
    S_NEXT_HIST,
    S_LIMIT,
    S_ATTEMPTS,
    S_REJECTED,
    S_ITER,
    S_LAST_ERR,
    S_FIRE_STEPS,
    S_NHIST,
) = range(15)
FIRE_STATE_LEN = 15
#: the decay of the residual counts as steady when two successive ratios agree to this fraction of their log
STEADY_TOL = 0.1
#: the status of :func:`finish_kernel` with ``hand_back``: an attempt was rejected and the state restored
FIRE_REJECTED = 10


@njit(cache=True)
def residual_kernel(F, N, n_plate, dim, plate_ext, plate_check_scale):
    """The MS test's residual: max over grains of |F_i|, and |F_plate,contact + F_ext| * plate_check_scale."""
    r2 = 0.0
    for i in range(N):
        f2 = 0.0
        for k in range(dim):
            f2 += F[i, k] * F[i, k]
        if f2 > r2:
            r2 = f2
    if n_plate > 0:
        fp2 = 0.0
        for k in range(dim):
            s = plate_ext[k]
            for a in range(n_plate):
                s += F[N + a, k]
            s *= plate_check_scale
            fp2 += s * s
        if fp2 > r2:
            r2 = fp2
    return np.sqrt(r2)


@njit(cache=True)
def fire_kernel(g, b, nb, m, d, dt_max, state):
    """Up to ``d.n_steps`` FIRE iterations (semi-implicit Euler, FIRE 2.0) from x, v with F = F(x) on entry.

    Grains have their masses; the plate is one body of mass n_plate driven by its contact force plus
    ``m.plate_ext``; floor particles are fixed; grains on a flat no-slip floor keep zero tangential velocity.
    Ends with MS_REACHED (velocities zeroed) when every grain force and the plate's net force (times
    ``plate_check_scale``) are below F_tol, STRAIN_CAP, RAN_OUT, or a negative error code. Returns
    (status, iterations, nb); F = F(x) on exit.
    """
    x, v, F, inv_m, touch, N, L = g.x, g.v, g.F, g.inv_m, g.touch, m.N, m.L
    plate_pos, plate_vel, plate_ext = b.plate_pos, b.plate_vel, m.plate_ext
    dim = len(m.plate_ext)
    n_plate = b.plate_off.shape[0]
    half_skin2 = 0.25 * m.skin * m.skin
    dt_f = state[S_DT]
    alpha = state[S_ALPHA]
    n_pos = int(state[S_NPOS])
    dt_min = FIRE_DT_MIN_FACTOR * m.dt
    M = float(n_plate)
    F_tol2 = m.F_tol * m.F_tol
    plate_check_scale = m.plate_check_scale
    dmax = 0.0
    for i in range(x.shape[0]):
        dmax = max(dmax, g.diam[i])
    pair_geometry_kernel(g.diam, N, L, dim, nb.start, nb.j, nb.img, nb.geo)
    Fp = np.zeros(dim)
    maxd2 = 0.0
    for it in range(d.n_steps):
        # power, norms and the convergence test at the current (x, F)
        plate_force_kernel(F, N, n_plate, dim, Fp)
        P = 0.0
        f_norm2 = 0.0
        fmax2 = 0.0
        for i in range(N):
            f2 = 0.0
            for k in range(dim):
                fk = F[i, k]
                P += fk * v[i, k]
                f2 += fk * fk
            if not f2 < 1e300:
                return ERR_NONFINITE, it, nb
            f_norm2 += f2
            if f2 > fmax2:
                fmax2 = f2
            err = escaped(x, i, plate_pos, n_plate)
            if err != 0:
                return err, it, nb
        fp2 = 0.0
        for k in range(dim):
            fk = Fp[k] + plate_ext[k]
            P += fk * plate_vel[k]
            f_norm2 += fk * fk
            fs = fk * plate_check_scale
            fp2 += fs * fs
        if strain_capped(b, d, n_plate):
            return STRAIN_CAP, it, nb
        if fmax2 < F_tol2 and fp2 < F_tol2:
            for i in range(N):
                for k in range(dim):
                    v[i, k] = 0.0
            for k in range(dim):
                plate_vel[k] = 0.0
            return MS_REACHED, it, nb
        # FIRE 2.0 step control
        if P > 0.0:
            n_pos += 1
            if n_pos > FIRE_N_DELAY:
                dt_f = min(dt_f * FIRE_F_INC, dt_max)
                alpha *= FIRE_F_ALPHA
        else:
            n_pos = 0
            dt_f = max(dt_f * FIRE_F_DEC, dt_min)
            alpha = FIRE_ALPHA0
            # step back half a step and stop
            for i in range(N):
                for k in range(dim):
                    x[i, k] -= 0.5 * dt_f * v[i, k]
                    v[i, k] = 0.0
            for k in range(dim):
                plate_pos[k] -= 0.5 * dt_f * plate_vel[k]
                plate_vel[k] = 0.0
        # semi-implicit Euler with FIRE mixing: v += dt F/m; v = (1 - a) v + a |v| F_hat; x += dt v
        vn = 0.0
        for i in range(N):
            for k in range(dim):
                v[i, k] += dt_f * F[i, k] * inv_m[i]
            if touch[i]:
                hold_on_floor(v, i, dim)
            for k in range(dim):
                vn += v[i, k] * v[i, k]
        if n_plate > 0:
            for k in range(dim):
                plate_vel[k] += dt_f * (Fp[k] + plate_ext[k]) / M
                vn += plate_vel[k] * plate_vel[k]
        mix = 0.0
        if f_norm2 > 0.0:
            mix = alpha * np.sqrt(vn) / np.sqrt(f_norm2)
        maxd2 = 0.0
        for i in range(N):
            for k in range(dim):
                v[i, k] = (1.0 - alpha) * v[i, k] + mix * F[i, k]
            if touch[i]:
                hold_on_floor(v, i, dim)
            d2 = drift(x, v, nb.x_ref, i, dim, dt_f)
            if d2 > maxd2:
                maxd2 = d2
        if n_plate > 0:
            d2 = 0.0
            for k in range(dim):
                plate_vel[k] = (1.0 - alpha) * plate_vel[k] + mix * (Fp[k] + plate_ext[k])
                plate_pos[k] += dt_f * plate_vel[k]
                dd = plate_pos[k] - nb.plate_ref[k]
                d2 += dd * dd
            if d2 > maxd2:
                maxd2 = d2
            place_plate(x, N, b)
        if maxd2 > half_skin2:
            nb = rebuild_kernel(g, b, nb, N, L, dim, m.skin, dmax)
        _U, bad = forces_kernel(g, b, nb, m, False)
        if bad:
            return ERR_OVERLAP, it + 1, nb
        state[S_DT] = dt_f
        state[S_ALPHA] = alpha
        state[S_NPOS] = n_pos
    return RAN_OUT, d.n_steps, nb


@njit(cache=True)
def save_state(g, b, sv):
    """The simulation's mutable state (grains in their slots, the plate, the floor's reaction) into ``sv``."""
    N = g.perm.shape[0]
    sv.xs[:, :] = g.x
    sv.vs[:, :] = g.v
    sv.Fs[:, :] = g.F
    for i in range(N):
        sv.consts_s[0, i] = g.diam[i]
        sv.consts_s[1, i] = g.mass[i]
        sv.consts_s[2, i] = g.inv_m[i]
        sv.consts_s[3, i] = g.B_i[i]
        sv.consts_s[4, i] = g.bm[i]
        sv.consts_s[5, i] = g.kc[i]
        sv.touch_s[i] = g.touch[i]
        sv.perm_s[i] = g.perm[i]
    sv.image_s[:, :] = g.image
    sv.plate_s[0, :] = b.plate_pos
    sv.plate_s[1, :] = b.plate_vel
    sv.plate_s[2, :] = b.wall_F
    sv.plate_shift_s[:, :] = b.plate_shift


@njit(cache=True)
def restore_state(g, b, sv):
    """The state :func:`save_state` saved, back."""
    N = g.perm.shape[0]
    g.x[:, :] = sv.xs
    g.v[:, :] = sv.vs
    g.F[:, :] = sv.Fs
    for i in range(N):
        g.diam[i] = sv.consts_s[0, i]
        g.mass[i] = sv.consts_s[1, i]
        g.inv_m[i] = sv.consts_s[2, i]
        g.B_i[i] = sv.consts_s[3, i]
        g.bm[i] = sv.consts_s[4, i]
        g.kc[i] = sv.consts_s[5, i]
        g.touch[i] = sv.touch_s[i]
        g.perm[i] = sv.perm_s[i]
    g.image[:, :] = sv.image_s
    b.plate_pos[:] = sv.plate_s[0, :]
    b.plate_vel[:] = sv.plate_s[1, :]
    b.wall_F[:] = sv.plate_s[2, :]
    b.plate_shift[:, :] = sv.plate_shift_s


@njit(cache=True)
def prediction_error(g, b, N, L, dim, sv, n_plate):
    """Largest distance between a grain (unwrapped) or the plate and its predicted end point."""
    err2 = 0.0
    for s in range(N):
        gi = g.perm[s]
        d2 = 0.0
        for k in range(dim):
            xk = g.x[s, k]
            if k != 1:
                xk += g.image[s, k] * L
            dd = xk - sv.pred[gi, k]
            d2 += dd * dd
        if d2 > err2:
            err2 = d2
    if n_plate > 0:
        d2 = 0.0
        for k in range(dim):
            dd = b.plate_pos[k] - sv.pred_plate[k]
            d2 += dd * dd
        if d2 > err2:
            err2 = d2
    return np.sqrt(err2)
