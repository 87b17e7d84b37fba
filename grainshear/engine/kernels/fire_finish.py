"""The FIRE finish's rule and driver (:func:`finish_kernel`): when to hand the damped dynamics over to FIRE
(:func:`fire_record`), the attempt's start (:func:`fire_begin`) and its verification. See :mod:`.fire`."""

import numpy as np
from numba import njit

from . import fire as fr
from .codes import MS_REACHED, RAN_OUT
from .containers import Drive, FireSaved
from .friction import friction_run_kernel
from .frictionless import forces_kernel, run_kernel
from .history import friction_rebuild_kernel
from .neighbours import rebuild_kernel


@njit(cache=True)
def fire_record(fire_state, r2, now, hist_every, dt, dt_max, steady):
    """One residual record of :func:`finish_kernel` at check step ``now`` (>= ``fire_state[S_NEXT_HIST]``):
    keep ``r2`` (the residual, p D^(d-1)) with the two before it, and decide by the rule of finish_kernel
    whether FIRE takes over here. Returns -1.0 when the damped dynamics goes on; else the tail's rate lambda
    (1/time; 0.0 without the steady test), with ``fire_state`` set for the attempt (mode, FIRE's dt and alpha,
    the attempt counted, the switch limit lowered to r2 / 10): :func:`fire_begin` then saves the state.
    The one source of this rule for the serial finish and the batched backend's hand-over."""
    fire_state[fr.S_NEXT_HIST] = now + hist_every
    nh = fire_state[fr.S_NHIST]
    r0 = fire_state[fr.S_R0]
    r1 = fire_state[fr.S_R1]
    fire_state[fr.S_R0] = r1
    fire_state[fr.S_R1] = r2
    fire_state[fr.S_NHIST] = nh + 1.0
    if not r2 < fire_state[fr.S_LIMIT]:
        return -1.0
    lam = 0.0
    if steady:
        if nh < 2.0 or not (r2 < r1 and r1 < r0 and r2 > 0.0):
            return -1.0
        l1 = np.log(r1 / r0)
        l2 = np.log(r2 / r1)
        if abs(l1 - l2) > fr.STEADY_TOL * abs(l2):
            return -1.0
        lam = -l2 / (hist_every * dt)
    fire_state[fr.S_MODE] = 1.0
    fire_state[fr.S_DT] = min(dt, dt_max)
    fire_state[fr.S_ALPHA] = fr.FIRE_ALPHA0
    fire_state[fr.S_NPOS] = 0.0
    fire_state[fr.S_LAMBDA] = lam
    fire_state[fr.S_ITER] = 0.0
    fire_state[fr.S_ATTEMPTS] += 1.0
    fire_state[fr.S_LIMIT] = 0.1 * r2
    return lam


@njit(cache=True)
def torque_residual(g, spin, N):
    """Frictional grains' part of the MS test's residual: max over grains of |T_i| / a_i (a_i = D_i / 2)."""
    r2 = 0.0
    for i in range(N):
        t2 = 0.0
        for k in range(spin.T.shape[1]):
            t2 += spin.T[i, k] * spin.T[i, k]
        a = 0.5 * g.diam[i]
        t2 /= a * a
        if t2 > r2:
            r2 = t2
    return np.sqrt(r2)


@njit(cache=True)
def save_spin(nb, spin, sv):
    """Frictional grains at an attempt's start: their rotations and torques, and the list with every pair's
    stretch, into ``sv`` (its list arrays grown when too small). Returns the FireSaved."""
    N = spin.w.shape[0]
    n = nb.start[N]
    nb_j_s, nb_img_s, hist_s = sv.nb_j_s, sv.nb_img_s, sv.hist_s
    if nb_j_s.shape[0] < n:
        nb_j_s = np.zeros(nb.j.shape[0], nb.j.dtype)
        nb_img_s = np.zeros((nb.j.shape[0], 2), np.int8)
        hist_s = np.zeros((nb.j.shape[0], spin.hist.shape[1]))
    sv.ws[:, :] = spin.w
    sv.thetas[:] = spin.theta
    sv.Ts[:, :] = spin.T
    sv.nb_start_s[:] = nb.start
    nb_j_s[:n] = nb.j[:n]
    nb_img_s[:n] = nb.img[:n]
    hist_s[:n] = spin.hist[:n]
    return FireSaved(
        sv.state, sv.xs, sv.vs, sv.Fs, sv.consts_s, sv.image_s, sv.touch_s, sv.perm_s, sv.plate_s,
        sv.plate_shift_s, sv.pred, sv.pred_plate, sv.ws, sv.thetas, sv.Ts, sv.nb_start_s, nb_j_s, nb_img_s,
        hist_s,
    )  # fmt: skip


@njit(cache=True)
def restore_spin(g, b, nb, spin, sv, N, L, dim, skin):
    """The frictional part of a rejected attempt's undoing (after :func:`.fire.restore_state`): rotations
    and torques back, the saved list and stretches put back as the old list of a rebuild at the restored
    positions, which carries every contact's stretch over (:func:`.history.friction_rebuild_kernel`).
    Returns (nb, spin)."""
    spin.w[:, :] = sv.ws
    spin.theta[:] = sv.thetas
    spin.T[:, :] = sv.Ts
    n = sv.nb_start_s[N]
    nb.start[:] = sv.nb_start_s
    nb.j[:n] = sv.nb_j_s[:n]
    nb.img[:n] = sv.nb_img_s[:n]
    spin.hist[:n] = sv.hist_s[:n]
    return friction_rebuild_kernel(g, b, nb, spin, N, L, dim, skin)


@njit(cache=True)
def fire_begin(g, b, nb, spin, N, L, dim, lam, sv):
    """The start of a FIRE attempt after :func:`fire_record` chose it: save the state into ``sv`` (restored
    if the attempt is rejected; with frictional grains, ``spin`` not None, also their rotations and the
    stretches) and, for ``lam`` > 0, predict each grain's (unwrapped, original order) and the plate's end
    point along the tail, x + v / lam (D). Returns the FireSaved (new list arrays when they grew)."""
    fr.save_state(g, b, sv)
    if spin is not None:
        sv = save_spin(nb, spin, sv)
    if lam > 0.0:
        for s in range(N):
            gi = g.perm[s]
            for kk in range(dim):
                xk = g.x[s, kk]
                if kk != 1:
                    xk += g.image[s, kk] * L
                sv.pred[gi, kk] = xk + g.v[s, kk] / lam
        for kk in range(dim):
            sv.pred_plate[kk] = b.plate_pos[kk] + b.plate_vel[kk] / lam
    return sv


@njit(cache=True, nogil=True)
def finish_kernel(g, b, nb, m, d, rule, sv, spin, tan):
    """Up to ``d.n_steps`` steps of the damped dynamics of run_kernel with a FIRE finish; same containers,
    contract and returns as :func:`.frictionless.run_kernel`, then the finish's ``rule`` (FireRule) and its
    bookkeeping and saved state ``sv`` (FireSaved).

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
    rejected residual. Every FIRE iteration, accepted or not, counts as a step. With ``hand_back`` true it
    returns FIRE_REJECTED right after a rejected attempt's state is restored (the batched backend's host part
    then gives the damped dynamics back to the device).

    Frictional grains: ``spin`` (Spin) and ``tan`` (Tangential), else None. The damped dynamics is then
    :func:`.friction.friction_run_kernel`, FIRE moves the rotations too (:func:`.fire.fire_kernel`), the
    residual includes |T_i| / a_i, and an attempt saves and restores the rotations and every stretch.
    Returns (status, steps, nb, spin, sv): the list, the Spin and the FireSaved may hold new arrays.
    """
    sp = spin  # ``spin`` itself is not rebound, so that numba drops the frictional branches where it is None
    N, L, dim = m.N, m.L, len(m.plate_ext)
    n_plate = b.plate_off.shape[0]
    fire_state = sv.state
    hist_every = rule.hist_every
    done = 0
    dmax = 0.0
    for i in range(g.x.shape[0]):
        dmax = max(dmax, g.diam[i])
    while done < d.n_steps:
        step = d.step0 + done
        if fire_state[fr.S_MODE] != 0.0:
            budget = min(d.n_steps - done, int(rule.max_fire_iter - fire_state[fr.S_ITER]) + 1)
            sub = Drive(step, budget, d.x0_plate, d.y0_plate, d.strain_cap)
            status, k, nb, sp = fr.fire_kernel(g, b, nb, m, sub, rule.dt_max, fire_state, sp, tan)
            done += k
            fire_state[fr.S_ITER] += k
            fire_state[fr.S_FIRE_STEPS] += k
            if status == RAN_OUT and fire_state[fr.S_ITER] <= rule.max_fire_iter:
                return RAN_OUT, done, nb, sp, sv
            accept = False
            if status == MS_REACHED:
                if fire_state[fr.S_LAMBDA] > 0.0:
                    err = fr.prediction_error(g, b, N, L, dim, sv, n_plate)
                    fire_state[fr.S_LAST_ERR] = err
                    accept = err < rule.verify_tol
                else:
                    accept = True
            if accept:
                return MS_REACHED, done, nb, sp, sv
            # rejected: back to the saved state and the damped dynamics
            fire_state[fr.S_REJECTED] += 1.0
            fire_state[fr.S_MODE] = 0.0
            fr.restore_state(g, b, sv)
            if spin is None:
                nb = rebuild_kernel(g, b, nb, N, L, dim, m.skin, dmax)
                forces_kernel(g, b, nb, m, False)
            else:
                nb, sp = restore_spin(g, b, nb, sp, sv, N, L, dim, m.skin)
            fire_state[fr.S_NHIST] = 0.0
            fire_state[fr.S_NEXT_HIST] = d.step0 + done + hist_every
            if rule.hand_back:
                return fr.FIRE_REJECTED, done, nb, sp, sv
            continue
        chunk = m.n_check - step % m.n_check
        if chunk > d.n_steps - done:
            chunk = d.n_steps - done
        sub = Drive(step, chunk, d.x0_plate, d.y0_plate, d.strain_cap)
        if spin is None:
            status, k, nb = run_kernel(g, b, nb, m, sub)
        else:
            status, k, nb, sp = friction_run_kernel(g, b, nb, sp, m, tan, sub)
        done += k
        if status != RAN_OUT:
            return status, done, nb, sp, sv
        now = d.step0 + done
        if now % m.n_check != 0 or now < fire_state[fr.S_NEXT_HIST]:
            continue
        r2 = fr.residual_kernel(g.F, N, n_plate, dim, m.plate_ext, m.plate_check_scale)
        if spin is not None:
            r2 = max(r2, torque_residual(g, sp, N))
        lam = fire_record(fire_state, r2, now, hist_every, m.dt, rule.dt_max, rule.steady)
        if lam < 0.0:
            continue
        # on the tail: save, predict the end point, and hand over to FIRE
        sv = fire_begin(g, b, nb, sp, N, L, dim, lam, sv)
    return RAN_OUT, done, nb, sp, sv
