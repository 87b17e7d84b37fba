"""The FIRE finish of a stage, around :func:`grainshear.engine.fire.finish_kernel`.

:class:`FireFinish` owns the finish's bookkeeping and work space for one :class:`~.integrate.Simulation`
and advances it like ``Simulation.run`` does. See :mod:`grainshear.engine.fire` for the rule.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SimulationError
from . import fire as fk
from .integrate import ERROR_TEXT
from .kernels import containers as kc
from .kernels.fire_finish import finish_kernel, fire_begin

#: the arrays that are the whole mutable state of a :class:`FireFinish` (its bookkeeping and saved states)
STATE_ARRAYS = (
    "state",
    "xs",
    "vs",
    "Fs",
    "consts_s",
    "image_s",
    "touch_s",
    "perm_s",
    "plate_s",
    "plate_shift_s",
    "pred",
    "pred_plate",
)


class FireFinish:
    """Damped dynamics with a verified FIRE finish for ``sim`` (units of the simulation: D = m = p = 1).

    Parameters
    ----------
    sim : Simulation, advanced in place.
    switch_F : float > 0, residual (p D^(d-1)) below which the stage may be handed to FIRE.
    steady : bool, hand over only on a steadily decaying tail and verify FIRE's end point against the
        tail's prediction (the driven stage); False: hand over at once, accept FIRE's MS state (preparation).
    verify_tol : float > 0, largest distance (D) between FIRE's end point and the tail's prediction.
    hist_every : int, steps between the residual records that detect the tail (rounded up to n_check).
    dt_max : float, FIRE's largest time step in units of sqrt(m/K') (m the small grain's mass, K' the pair
        stiffness; default 0.5, five times the spec's MD step), and never below the MD step.
    max_fire_iter : int, iterations after which an attempt is abandoned.
    """

    def __init__(
        self,
        sim,
        switch_F: float = 3e-3,
        steady: bool = True,
        verify_tol: float = 0.1,
        hist_every: int = 1000,
        dt_max: float = 0.5,
        max_fire_iter: int = 200_000,
    ):
        self.sim = sim
        n_check = sim.config.n_check
        self.hist_every = int(-(-max(int(hist_every), n_check) // n_check) * n_check)
        self.switch_F = float(switch_F)
        self.steady = bool(steady)
        self.verify_tol = float(verify_tol)
        self.dt_max = max(sim.config.dt, float(dt_max) * math.sqrt(1.0 / sim.config.K))
        self.max_fire_iter = int(max_fire_iter)
        N, dim, n_all = sim.N, sim.dim, sim.x.shape[0]
        self.state = np.zeros(fk.FIRE_STATE_LEN)
        self.state[fk.S_LIMIT] = self.switch_F
        self.state[fk.S_NEXT_HIST] = sim.step
        self.xs = np.zeros((n_all, dim))
        self.vs = np.zeros((N, dim))
        self.Fs = np.zeros((n_all, dim))
        self.consts_s = np.zeros((6, N))
        self.image_s = np.zeros_like(sim.image)
        self.touch_s = np.zeros(N, dtype=np.bool_)
        self.perm_s = np.zeros(N, dtype=np.int64)
        self.plate_s = np.zeros((3, dim))
        self.plate_shift_s = np.zeros_like(sim.plate_shift)
        self.pred = np.zeros((N, dim))
        self.pred_plate = np.zeros(dim)

    def run(
        self,
        n_steps: int,
        x0_plate: float = 0.0,
        y0_plate: float = 1.0,
        strain_cap: float = 0.0,
        hand_back: bool = False,
    ) -> int:
        """Advance up to ``n_steps`` steps (FIRE iterations included); return the status as Simulation.run.

        ``hand_back``: return :data:`~.fire.FIRE_REJECTED` as soon as an attempt is rejected (the saved state
        restored, F = F(x), the records restarted), where the serial finish goes on with damped steps."""
        s = self.sim
        g, b, nb, m = s.containers()
        d = kc.drive_of(s.step, n_steps, x0_plate, y0_plate, strain_cap)
        rule = kc.FireRule(
            self.switch_F,
            self.steady,
            self.hist_every,
            self.verify_tol,
            self.dt_max,
            self.max_fire_iter,
            bool(hand_back),
        )
        status, done, nb = finish_kernel(g, b, nb, m, d, rule, self.saved())
        s.take_verlet(nb)
        s.step += int(done)
        if status < 0:
            raise SimulationError(ERROR_TEXT[status], s.step)
        return int(status)

    def saved(self) -> kc.FireSaved:
        """The finish's bookkeeping and saved state as the kernels take it (its own arrays)."""
        return kc.FireSaved(*(getattr(self, name) for name in STATE_ARRAYS))

    def get_state(self) -> dict[str, np.ndarray]:
        """The finish's mutable state, ``{name: array}`` (:data:`STATE_ARRAYS`), as copies."""
        return {name: np.array(getattr(self, name), copy=True) for name in STATE_ARRAYS}

    def set_state(self, state: dict) -> None:
        """Restore a state of :meth:`get_state`; ValueError when an array is missing or does not fit."""
        for name in STATE_ARRAYS:
            old = getattr(self, name)
            new = np.asarray(state[name]) if name in state else None
            if new is None or new.dtype != old.dtype or new.shape != old.shape:
                raise ValueError(f"FIRE state array {name!r} is missing or does not fit")
        for name in STATE_ARRAYS:
            setattr(self, name, np.array(state[name], copy=True))

    def begin_attempt(self, state: np.ndarray, lam: float) -> None:
        """Take over a finish whose bookkeeping ``state`` (length FIRE_STATE_LEN, as :attr:`state`) has just
        chosen, at ``sim``'s current step, a FIRE attempt with tail rate ``lam`` (1/time; 0: no prediction):
        :func:`~.fire.fire_record` returned ``lam`` on it. Saves the simulation's state and predicts the end
        point as finish_kernel does there; :meth:`run` then goes on as finish_kernel would have."""
        s = self.sim
        self.state = np.array(state, dtype=np.float64, copy=True)
        g, b, _nb, _m = s.containers()
        fire_begin(g, b, s.N, s.L, s.dim, float(lam), self.saved())

    @property
    def stats(self) -> dict:
        """Attempts, rejections, FIRE iterations, and the last attempt's distance from its prediction (D)."""
        return fire_stats(self.state)


def fire_stats(state: np.ndarray) -> dict:
    """The statistics of a finish's bookkeeping ``state``: attempts, rejections, FIRE iterations (steps),
    and the last attempt's distance from its prediction (D)."""
    return {
        "fire_attempts": int(state[fk.S_ATTEMPTS]),
        "fire_rejected": int(state[fk.S_REJECTED]),
        "fire_steps": int(state[fk.S_FIRE_STEPS]),
        "fire_last_error": float(state[fk.S_LAST_ERR]),
    }
