"""The FIRE finish's rule and driver (:func:`finish_kernel`): when to hand the damped dynamics over to FIRE
(:func:`fire_record`), the attempt's start (:func:`fire_begin`) and its verification. See :mod:`.fire`."""

import numpy as np
from numba import njit

from . import fire as fr
from .codes import MS_REACHED, RAN_OUT
from .containers import Drive
from .frictionless import forces_kernel, run_kernel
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
def fire_begin(g, b, N, L, dim, lam, sv):
    """The start of a FIRE attempt after :func:`fire_record` chose it: save the state into ``sv`` (restored
    if the attempt is rejected) and, for ``lam`` > 0, predict each grain's (unwrapped, original order) and
    the plate's end point along the tail, x + v / lam (D)."""
    fr.save_state(g, b, sv)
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


@njit(cache=True, nogil=True)
def finish_kernel(g, b, nb, m, d, rule, sv):
    """Up to ``d.n_steps`` steps of the damped dynamics of run_kernel with a FIRE finish; same containers,
    contract and returns as :func:`.frictionless.run_kernel`, then the finish's ``rule`` (FireRule) and its
    bookkeeping and saved state ``sv`` (FireSaved).

    The damped dynamics runs, bit for bit as in run_kernel, in stretches ending at check steps. Every
    ``hist_every`` steps (a multiple of n_check) the residual r is recorded. With ``steady`` false, FIRE
    takes over as soon as r is below the switch limit (``switch_F`` at first) and its MS state is accepted
    as it is (a preparation needs an MS packing of the ensemble, not the one the damped dynamics reaches).
    With ``steady`` true, FIRE takes over only when also the last three records r0 > r1 > r2 decay steadily
    (ln(r1/r0) and ln(r2/r1) agree to fr.STEADY_TOL): the run is then on the exponential tail of its last
    relaxation, with rate lambda = ln(r1/r2) / (hist_every dt). The state is saved and each grain's (and the
    plate's) end point predicted as x + v / lambda, where the damped dynamics would take it along that tail.
    FIRE's MS state is accepted when every grain and the plate lie within ``verify_tol`` (in D) of it.
    Otherwise (or if FIRE fails, reaches the strain cap, or needs more than ``max_fire_iter`` iterations) the
    saved state is restored, the damped dynamics goes on, and the switch limit becomes a tenth of the
    rejected residual. Every FIRE iteration, accepted or not, counts as a step. With ``hand_back`` true it
    returns fr.FIRE_REJECTED right after a rejected attempt's state is restored (the batched backend's host part
    then gives the damped dynamics back to the device).
    """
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
            status, k, nb = fr.fire_kernel(g, b, nb, m, sub, rule.dt_max, fire_state)
            done += k
            fire_state[fr.S_ITER] += k
            fire_state[fr.S_FIRE_STEPS] += k
            if status == RAN_OUT and fire_state[fr.S_ITER] <= rule.max_fire_iter:
                return RAN_OUT, done, nb
            accept = False
            if status == MS_REACHED:
                if fire_state[fr.S_LAMBDA] > 0.0:
                    err = fr.prediction_error(g, b, N, L, dim, sv, n_plate)
                    fire_state[fr.S_LAST_ERR] = err
                    accept = err < rule.verify_tol
                else:
                    accept = True
            if accept:
                return MS_REACHED, done, nb
            # rejected: back to the saved state and the damped dynamics
            fire_state[fr.S_REJECTED] += 1.0
            fire_state[fr.S_MODE] = 0.0
            fr.restore_state(g, b, sv)
            nb = rebuild_kernel(g, b, nb, N, L, dim, m.skin, dmax)
            forces_kernel(g, b, nb, m, False)
            fire_state[fr.S_NHIST] = 0.0
            fire_state[fr.S_NEXT_HIST] = d.step0 + done + hist_every
            if rule.hand_back:
                return fr.FIRE_REJECTED, done, nb
            continue
        chunk = m.n_check - step % m.n_check
        if chunk > d.n_steps - done:
            chunk = d.n_steps - done
        sub = Drive(step, chunk, d.x0_plate, d.y0_plate, d.strain_cap)
        status, k, nb = run_kernel(g, b, nb, m, sub)
        done += k
        if status != RAN_OUT:
            return status, done, nb
        now = d.step0 + done
        if now % m.n_check != 0 or now < fire_state[fr.S_NEXT_HIST]:
            continue
        r2 = fr.residual_kernel(g.F, N, n_plate, dim, m.plate_ext, m.plate_check_scale)
        lam = fire_record(fire_state, r2, now, hist_every, m.dt, rule.dt_max, rule.steady)
        if lam < 0.0:
            continue
        # on the tail: save, predict the end point, and hand over to FIRE
        fire_begin(g, b, N, L, dim, lam, sv)
    return RAN_OUT, done, nb
