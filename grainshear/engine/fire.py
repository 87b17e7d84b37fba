"""Numba kernels of the FIRE finish: damped dynamics until the state is near MS, then FIRE to the MS state.

The plain protocol relaxes the last stretch to an MS packing with the damped dynamics itself. Near the end
the residual force decays like exp(-k t / B) along the softest mode (stiffness k), which at B = Gamma = 5
takes most of a run's steps (measured at 2D L = 10, Sigma = 0.12: one to two thirds). FIRE (Bitzek et al.,
PRL 97, 170201 (2006); the FIRE 2.0 form of Guenole et al., Comput. Mater. Sci. 175, 109584 (2020)) is
inertial with adaptive damping, so it relaxes soft modes at rate ~ sqrt(k / m) instead.

:func:`finish_kernel` runs the spec's damped velocity Verlet (:func:`~grainshear.engine.kernels.run_kernel`,
unchanged and bit for bit) in stretches of ``n_check`` steps and watches the residual (largest net force on a
grain, and the plate's net force as the MS test weighs it). When the rule of its docstring says the run is
on its last tail, it switches to FIRE on the same force field (contacts, boundaries, body forces, the
plate's F_ext; no damping), and FIRE runs until every grain force and the plate's net force are below F_tol.
Velocities are then set to zero: a minimiser's end point is at rest, so the MS test of the damped dynamics
(speeds below v_tol) holds there too. In the driven stage FIRE's end point must match the damped tail's
predicted one, or the attempt is undone. Each FIRE iteration costs one force evaluation and counts as a step.

Same indexing and units as :mod:`grainshear.engine.kernels`: grains ``0..N-1``, plate ``N..N+n_plate-1``
(one rigid body of n_plate unit masses), floor particles after them.

``fire_state`` (float64, length FIRE_STATE_LEN) carries the finish between calls (blocks of a stage); its
slots are the S_* constants.
"""

import numpy as np
from numba import njit

from .kernels import (
    ERR_ABOVE_PLATE,
    ERR_BELOW_FLOOR,
    ERR_NONFINITE,
    ERR_OVERLAP,
    MS_REACHED,
    RAN_OUT,
    STRAIN_CAP,
    forces_kernel,
    plate_force_kernel,
    rebuild_kernel,
    run_kernel,
)

# FIRE 2.0 constants (Guenole et al. 2020, Table 1); dt_min is a multiple of the MD step dt, dt_max is given
FIRE_N_DELAY = 20
FIRE_F_INC = 1.1
FIRE_F_DEC = 0.5
FIRE_ALPHA0 = 0.25
FIRE_F_ALPHA = 0.99
FIRE_DT_MIN_FACTOR = 0.02

# slots of ``fire_state``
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
def fire_kernel(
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
    x_ref,
    plate_ref,
    nb_start,
    nb_j,
    nb_img,
    n_steps,
    F_tol,
    plate_check_scale,
    x0_plate,
    y0_plate,
    strain_cap,
    counters,
    dt_max,
    fire_state,
):
    """Up to ``n_steps`` FIRE iterations (semi-implicit Euler, FIRE 2.0) from x, v with F = F(x) on entry.

    Grains have their masses; the plate is one body of mass n_plate driven by its contact force plus
    ``plate_ext``; floor particles are fixed; grains on a flat no-slip floor keep zero tangential velocity.
    Ends with MS_REACHED (velocities zeroed) when every grain force and the plate's net force (times
    ``plate_check_scale``) are below F_tol, STRAIN_CAP, RAN_OUT, or a negative error code. Returns
    (status, iterations, nb_start, nb_j, nb_img); F = F(x) on exit.
    """
    n_plate = plate_off.shape[0]
    half_skin2 = 0.25 * skin * skin
    dt_f = fire_state[S_DT]
    alpha = fire_state[S_ALPHA]
    n_pos = int(fire_state[S_NPOS])
    dt_min = FIRE_DT_MIN_FACTOR * dt
    M = float(n_plate)
    F_tol2 = F_tol * F_tol
    dmax = 0.0
    for i in range(x.shape[0]):
        dmax = max(dmax, diam[i])
    Fp = np.zeros(dim)
    maxd2 = 0.0
    for it in range(n_steps):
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
                return ERR_NONFINITE, it, nb_start, nb_j, nb_img
            f_norm2 += f2
            if f2 > fmax2:
                fmax2 = f2
            if x[i, 1] < 0.0:
                return ERR_BELOW_FLOOR, it, nb_start, nb_j, nb_img
            if n_plate > 0 and x[i, 1] > plate_pos[1]:
                return ERR_ABOVE_PLATE, it, nb_start, nb_j, nb_img
        fp2 = 0.0
        for k in range(dim):
            fk = Fp[k] + plate_ext[k]
            P += fk * plate_vel[k]
            f_norm2 += fk * fk
            fs = fk * plate_check_scale
            fp2 += fs * fs
        if n_plate > 0 and strain_cap > 0.0:
            gamma = (plate_pos[0] - x0_plate) / (0.5 * (y0_plate + plate_pos[1]))
            if abs(gamma) >= strain_cap:
                return STRAIN_CAP, it, nb_start, nb_j, nb_img
        if fmax2 < F_tol2 and fp2 < F_tol2:
            for i in range(N):
                for k in range(dim):
                    v[i, k] = 0.0
            for k in range(dim):
                plate_vel[k] = 0.0
            return MS_REACHED, it, nb_start, nb_j, nb_img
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
                v[i, 0] = 0.0
                if dim == 3:
                    v[i, 2] = 0.0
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
                v[i, 0] = 0.0
                if dim == 3:
                    v[i, 2] = 0.0
            d2 = 0.0
            for k in range(dim):
                x[i, k] += dt_f * v[i, k]
                dd = x[i, k] - x_ref[i, k]
                d2 += dd * dd
            if d2 > maxd2:
                maxd2 = d2
        if n_plate > 0:
            d2 = 0.0
            for k in range(dim):
                plate_vel[k] = (1.0 - alpha) * plate_vel[k] + mix * (Fp[k] + plate_ext[k])
                plate_pos[k] += dt_f * plate_vel[k]
                dd = plate_pos[k] - plate_ref[k]
                d2 += dd * dd
            if d2 > maxd2:
                maxd2 = d2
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
        if bad:
            return ERR_OVERLAP, it + 1, nb_start, nb_j, nb_img
        fire_state[S_DT] = dt_f
        fire_state[S_ALPHA] = alpha
        fire_state[S_NPOS] = n_pos
    return RAN_OUT, n_steps, nb_start, nb_j, nb_img


@njit(cache=True)
def _save_state(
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
    plate_pos,
    plate_vel,
    plate_shift,
    wall_F,
    xs,
    vs,
    Fs,
    consts_s,
    image_s,
    touch_s,
    perm_s,
    plate_s,
    plate_shift_s,
):
    N = perm.shape[0]
    xs[:, :] = x
    vs[:, :] = v
    Fs[:, :] = F
    for i in range(N):
        consts_s[0, i] = diam[i]
        consts_s[1, i] = mass[i]
        consts_s[2, i] = inv_m[i]
        consts_s[3, i] = Bi[i]
        consts_s[4, i] = bm_a[i]
        consts_s[5, i] = kc_a[i]
        touch_s[i] = touch[i]
        perm_s[i] = perm[i]
    image_s[:, :] = image
    plate_s[0, :] = plate_pos
    plate_s[1, :] = plate_vel
    plate_s[2, :] = wall_F
    plate_shift_s[:, :] = plate_shift


@njit(cache=True)
def _restore_state(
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
    plate_pos,
    plate_vel,
    plate_shift,
    wall_F,
    xs,
    vs,
    Fs,
    consts_s,
    image_s,
    touch_s,
    perm_s,
    plate_s,
    plate_shift_s,
):
    N = perm.shape[0]
    x[:, :] = xs
    v[:, :] = vs
    F[:, :] = Fs
    for i in range(N):
        diam[i] = consts_s[0, i]
        mass[i] = consts_s[1, i]
        inv_m[i] = consts_s[2, i]
        Bi[i] = consts_s[3, i]
        bm_a[i] = consts_s[4, i]
        kc_a[i] = consts_s[5, i]
        touch[i] = touch_s[i]
        perm[i] = perm_s[i]
    image[:, :] = image_s
    plate_pos[:] = plate_s[0, :]
    plate_vel[:] = plate_s[1, :]
    wall_F[:] = plate_s[2, :]
    plate_shift[:, :] = plate_shift_s


@njit(cache=True)
def _prediction_error(x, image, perm, N, L, dim, pred, plate_pos, pred_plate, n_plate):
    """Largest distance between a grain (unwrapped) or the plate and its predicted end point."""
    err2 = 0.0
    for s in range(N):
        g = perm[s]
        d2 = 0.0
        for k in range(dim):
            xk = x[s, k]
            if k != 1:
                xk += image[s, k] * L
            dd = xk - pred[g, k]
            d2 += dd * dd
        if d2 > err2:
            err2 = d2
    if n_plate > 0:
        d2 = 0.0
        for k in range(dim):
            dd = plate_pos[k] - pred_plate[k]
            d2 += dd * dd
        if d2 > err2:
            err2 = d2
    return np.sqrt(err2)


@njit(cache=True)
def fire_record(fire_state, r2, now, hist_every, dt, dt_max, steady):
    """One residual record of :func:`finish_kernel` at check step ``now`` (>= ``fire_state[S_NEXT_HIST]``):
    keep ``r2`` (the residual, p D^(d-1)) with the two before it, and decide by the rule of finish_kernel
    whether FIRE takes over here. Returns -1.0 when the damped dynamics goes on; else the tail's rate lambda
    (1/time; 0.0 without the steady test), with ``fire_state`` set for the attempt (mode, FIRE's dt and alpha,
    the attempt counted, the switch limit lowered to r2 / 10): :func:`fire_begin` then saves the state.
    The one source of this rule for the serial finish and the batched backend's hand-over."""
    fire_state[S_NEXT_HIST] = now + hist_every
    nh = fire_state[S_NHIST]
    r0 = fire_state[S_R0]
    r1 = fire_state[S_R1]
    fire_state[S_R0] = r1
    fire_state[S_R1] = r2
    fire_state[S_NHIST] = nh + 1.0
    if not r2 < fire_state[S_LIMIT]:
        return -1.0
    lam = 0.0
    if steady:
        if nh < 2.0 or not (r2 < r1 and r1 < r0 and r2 > 0.0):
            return -1.0
        l1 = np.log(r1 / r0)
        l2 = np.log(r2 / r1)
        if abs(l1 - l2) > STEADY_TOL * abs(l2):
            return -1.0
        lam = -l2 / (hist_every * dt)
    fire_state[S_MODE] = 1.0
    fire_state[S_DT] = min(dt, dt_max)
    fire_state[S_ALPHA] = FIRE_ALPHA0
    fire_state[S_NPOS] = 0.0
    fire_state[S_LAMBDA] = lam
    fire_state[S_ITER] = 0.0
    fire_state[S_ATTEMPTS] += 1.0
    fire_state[S_LIMIT] = 0.1 * r2
    return lam


@njit(cache=True)
def fire_begin(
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
    plate_pos,
    plate_vel,
    plate_shift,
    wall_F,
    lam,
    xs,
    vs,
    Fs,
    consts_s,
    image_s,
    touch_s,
    perm_s,
    plate_s,
    plate_shift_s,
    pred,
    pred_plate,
):
    """The start of a FIRE attempt after :func:`fire_record` chose it: save the state (restored if the
    attempt is rejected) and, for ``lam`` > 0, predict each grain's (unwrapped, original order) and the
    plate's end point along the tail, x + v / lam (D)."""
    _save_state(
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
        plate_pos,
        plate_vel,
        plate_shift,
        wall_F,
        xs,
        vs,
        Fs,
        consts_s,
        image_s,
        touch_s,
        perm_s,
        plate_s,
        plate_shift_s,
    )
    if lam > 0.0:
        for s in range(N):
            g = perm[s]
            for kk in range(dim):
                xk = x[s, kk]
                if kk != 1:
                    xk += image[s, kk] * L
                pred[g, kk] = xk + v[s, kk] / lam
        for kk in range(dim):
            pred_plate[kk] = plate_pos[kk] + plate_vel[kk] / lam


@njit(cache=True, nogil=True)
def finish_kernel(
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
    switch_F,
    steady,
    hist_every,
    verify_tol,
    dt_max,
    max_fire_iter,
    fire_state,
    xs,
    vs,
    Fs,
    consts_s,
    image_s,
    touch_s,
    perm_s,
    plate_s,
    plate_shift_s,
    pred,
    pred_plate,
    hand_back=False,
):
    """Up to ``n_steps`` steps of the damped dynamics of run_kernel with a FIRE finish; same arguments,
    contract and returns as :func:`~grainshear.engine.kernels.run_kernel`, then those of the finish.

    The damped dynamics runs, bit for bit as in run_kernel, in stretches ending at check steps. Every
    ``hist_every`` steps (a multiple of n_check) the residual r is recorded. With ``steady`` false, FIRE
    takes over as soon as r is below the switch limit (``switch_F`` at first) and its MS state is accepted
    as it is (a preparation needs an MS packing of the ensemble, not the one the damped dynamics reaches).
    With ``steady`` true, FIRE takes over only when also the last three records r0 > r1 > r2 decay steadily
    (ln(r1/r0) and ln(r2/r1) agree to STEADY_TOL): the run is then on the exponential tail of its last
    relaxation, with rate lambda = ln(r1/r2) / (hist_every dt). The state is saved and each grain's (and the
    plate's) end point predicted as x + v / lambda, where the damped dynamics would take it along that tail.
    FIRE's MS state is accepted when every grain and the plate lie within ``verify_tol`` (in D) of it.
    Otherwise (or if FIRE fails, reaches the strain cap, or needs more than ``max_fire_iter`` iterations) the
    saved state is restored, the damped dynamics goes on, and the switch limit becomes a tenth of the
    rejected residual. Every FIRE iteration, accepted or not, counts as a step. ``fire_state`` holds the
    bookkeeping (slots S_*); the other trailing arrays are work space owned by the caller. With
    ``hand_back`` true it returns FIRE_REJECTED right after a rejected attempt's state is restored (the
    batched backend's host part then gives the damped dynamics back to the device).
    """
    n_plate = plate_off.shape[0]
    done = 0
    dmax = 0.0
    for i in range(x.shape[0]):
        dmax = max(dmax, diam[i])
    while done < n_steps:
        step = step0 + done
        if fire_state[S_MODE] != 0.0:
            budget = min(n_steps - done, int(max_fire_iter - fire_state[S_ITER]) + 1)
            status, k, nb_start, nb_j, nb_img = fire_kernel(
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
                x_ref,
                plate_ref,
                nb_start,
                nb_j,
                nb_img,
                budget,
                F_tol,
                plate_check_scale,
                x0_plate,
                y0_plate,
                strain_cap,
                counters,
                dt_max,
                fire_state,
            )
            done += k
            fire_state[S_ITER] += k
            fire_state[S_FIRE_STEPS] += k
            if status == RAN_OUT and fire_state[S_ITER] <= max_fire_iter:
                return RAN_OUT, done, nb_start, nb_j, nb_img
            accept = False
            if status == MS_REACHED:
                if fire_state[S_LAMBDA] > 0.0:
                    err = _prediction_error(x, image, perm, N, L, dim, pred, plate_pos, pred_plate, n_plate)
                    fire_state[S_LAST_ERR] = err
                    accept = err < verify_tol
                else:
                    accept = True
            if accept:
                return MS_REACHED, done, nb_start, nb_j, nb_img
            # rejected: back to the saved state and the damped dynamics
            fire_state[S_REJECTED] += 1.0
            fire_state[S_MODE] = 0.0
            _restore_state(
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
                plate_pos,
                plate_vel,
                plate_shift,
                wall_F,
                xs,
                vs,
                Fs,
                consts_s,
                image_s,
                touch_s,
                perm_s,
                plate_s,
                plate_shift_s,
            )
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
            forces_kernel(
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
            fire_state[S_NHIST] = 0.0
            fire_state[S_NEXT_HIST] = step0 + done + hist_every
            if hand_back:
                return FIRE_REJECTED, done, nb_start, nb_j, nb_img
            continue
        chunk = n_check - step % n_check
        if chunk > n_steps - done:
            chunk = n_steps - done
        status, k, nb_start, nb_j, nb_img = run_kernel(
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
            step,
            chunk,
            n_check,
            F_tol,
            v_tol,
            plate_check_scale,
            x0_plate,
            y0_plate,
            strain_cap,
            counters,
        )
        done += k
        if status != RAN_OUT:
            return status, done, nb_start, nb_j, nb_img
        now = step0 + done
        if now % n_check != 0 or now < fire_state[S_NEXT_HIST]:
            continue
        r2 = residual_kernel(F, N, n_plate, dim, plate_ext, plate_check_scale)
        lam = fire_record(fire_state, r2, now, hist_every, dt, dt_max, steady)
        if lam < 0.0:
            continue
        # on the tail: save, predict the end point, and hand over to FIRE
        fire_begin(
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
            plate_pos,
            plate_vel,
            plate_shift,
            wall_F,
            lam,
            xs,
            vs,
            Fs,
            consts_s,
            image_s,
            touch_s,
            perm_s,
            plate_s,
            plate_shift_s,
            pred,
            pred_plate,
        )
    return RAN_OUT, done, nb_start, nb_j, nb_img
