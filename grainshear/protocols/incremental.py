"""The incremental protocol: Sigma raised in small steps on one packing, each step run to MS.

The paper (Sec. II) prepares each packing at Sigma = 0, applies one Sigma and runs to MS, and adds: "We find
similar results when Sigma is increased incrementally in small steps." This is that second protocol. From the
Sigma = 0 MS packing, Sigma is raised to Sigma_1 = sigma_step and the system run to MS (the same MS test and
the same caps as a single-step run, :func:`~grainshear.protocols.shear_to_ms`); then raised to Sigma_2 on the
packing reached, and so on up to ``params.sigma`` (S), or until a step flows to its strain or step cap: that
step's increment is censored and the path ends there (a packing that flows at Sigma_k is not driven further).

Each step k records the strain increment delta_gamma_ms (the plate's strain from the packing at Sigma_{k-1}
to the one at Sigma_k, the single-step definition applied to the step) and the cumulative strain gamma_ms
(the plate's strain from the Sigma = 0 packing to the one at Sigma_k: the single-step definition applied to
the whole path). Riverbed: delta_ms of the step and from Sigma' = 0, in D. Units: D = m = p = 1 (riverbed
D = m = g' = 1); strains dimensionless.

The steps are Sigma_k = k sigma_step (rounded to 12 decimals, so that 0.01 k is 0.03, not
0.030000000000000002) for k = 1, 2, ... below S, and S itself last. With ``sigma_step = sigma`` there is one
step, and the run is the single-step run bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..model.geometry import get_geometry
from ..model.state import Packing
from ..status import RunStatus
from .prepare import prepare_packing
from .results import RunResult, identity_fields
from .shear_to_ms import iter_shear
from .stages import drain

#: relative tolerance of the step grid (S within this of a multiple of sigma_step is that multiple)
GRID_RTOL = 1e-9


def sigma_steps(sigma: float, sigma_step: float) -> list:
    """The Sigma of each step: k sigma_step (k = 1, 2, ...) below ``sigma``, then ``sigma`` (dimensionless).

    Raises ParameterError for sigma_step <= 0, a non-finite value, or sigma below the first step.

    Examples
    --------
    >>> sigma_steps(0.05, 0.01)
    [0.01, 0.02, 0.03, 0.04, 0.05]
    >>> sigma_steps(0.025, 0.01), sigma_steps(0.1, 0.1)
    ([0.01, 0.02, 0.025], [0.1])
    """
    for name, v in (("sigma", sigma), ("sigma_step", sigma_step)):
        if not isinstance(v, (int, float, np.floating)) or not math.isfinite(float(v)):
            raise ParameterError(f"{name} must be a finite real number (got {v!r})")
    if not sigma_step > 0:
        raise ParameterError(f"sigma_step must be > 0 (got {sigma_step!r})")
    if sigma < sigma_step * (1 - GRID_RTOL):
        raise ParameterError(
            f"sigma must be >= sigma_step = {sigma_step:g} (the largest Sigma of the path; got {sigma!r})"
        )
    n = math.ceil(sigma / sigma_step - GRID_RTOL)
    return [round(k * sigma_step, 12) for k in range(1, n)] + [float(sigma)]


def on_grid(values, sigma_step: float) -> list:
    """The ``values`` (Sigma) that are not k sigma_step for an integer k >= 1 (empty when all are)."""
    return [
        v
        for v in values
        if v < sigma_step * (1 - GRID_RTOL) or abs(v / sigma_step - round(v / sigma_step)) > 1e-6
    ]


@dataclass(frozen=True)
class StepResult:
    """One step of an incremental path.

    Attributes
    ----------
    k : int, the step's index (1 for the first step, at Sigma = sigma_step).
    sigma : float, the Sigma of the step (riverbed Sigma'), dimensionless.
    delta_value : float, the step's increment of the observable (delta_gamma_ms, or delta_ms in D); a lower
        bound when censored.
    value : float, the cumulative observable from the Sigma = 0 packing to this step's end state.
    status : RunStatus of the step (MS, STRAIN_CAP, STEP_CAP).
    steps : int, integration steps of the step; wall_seconds : float.
    phi_ms : float, packing fraction of the step's end state.
    final : Packing, the step's end state (MS at this Sigma when status is MS).
    """

    k: int
    sigma: float
    delta_value: float
    value: float
    status: RunStatus
    steps: int
    wall_seconds: float
    phi_ms: float
    final: Packing = field(repr=False)
    extras: dict = field(default_factory=dict)

    @property
    def censored(self) -> bool:
        return RunStatus(self.status).censored

    def to_dict(self, observable: str = "gamma_ms") -> dict:
        """JSON-ready: sigma, delta_<observable>, <observable> (cumulative), status, steps, wall_seconds, phi_ms."""
        return {
            "k": self.k,
            "sigma": self.sigma,
            f"delta_{observable}": self.delta_value,
            observable: self.value,
            "status": str(self.status),
            "censored": self.censored,
            "steps": self.steps,
            "wall_seconds": self.wall_seconds,
            "phi_ms": self.phi_ms,
            **self.extras,
        }


def step_params(params, sigma_k: float):
    """The single-step parameters of one step: ``params`` at Sigma_k with protocol "single"."""
    return params.replace(sigma=sigma_k, protocol="single", sigma_step=None)


def shear_step(
    current: Packing,
    initial: Packing,
    params,
    k: int,
    sigma_k: float,
    seed=None,
    progress=None,
    checkpoint=None,
):
    """Raise Sigma to ``sigma_k`` on ``current`` (the MS packing of step k - 1) and run to MS or a cap.

    ``initial`` is the path's Sigma = 0 packing (for the cumulative value). ``checkpoint``: a
    :class:`~.checkpoint.Checkpoint` of this step, or None (as :func:`~.shear_to_ms.shear_to_ms` takes it).
    Returns (StepResult, RunResult): the step's record and the single-step result it is (``shear_to_ms`` of
    ``current`` at ``sigma_k``).
    """
    res = drain(iter_shear(current, step_params(params, sigma_k), seed=seed, checkpoint=checkpoint), progress)
    return _record(initial, params, k, sigma_k, res), res


def _record(initial: Packing, params, k: int, sigma_k: float, res: RunResult) -> StepResult:
    final = res.final
    final.meta.update(protocol="incremental", step=int(k), sigma_step=params.sigma_step)
    return StepResult(
        k=int(k),
        sigma=float(sigma_k),
        delta_value=float(res.value),
        value=float(get_geometry(params.geometry).measure(initial, final)),
        status=res.status,
        steps=int(res.steps),
        wall_seconds=float(res.wall_seconds),
        phi_ms=float(res.phi_ms),
        final=final,
        extras=dict(res.extras),
    )


@dataclass(frozen=True)
class IncrementalResult:
    """Outcome of an incremental path from the Sigma = 0 packing up to ``sigma`` or the first step that flows.

    Attributes
    ----------
    geometry, dim, L, sigma (S, the largest Sigma asked), sigma_step, seed, observable : the path's identity.
    increments : tuple of StepResult, one per step run (the last one censored when the path flowed).
    status : RunStatus of the last step run: MS when every step up to S reached MS.
    value : the cumulative observable at the last step's end state (a lower bound when censored).
    censored, converged : of the last step. sigma_reached : the Sigma of the last step run.
    sigma_flow : the Sigma of the step that flowed (NaN when none did).
    steps, wall_seconds : summed over the steps; prepare_steps, prepare_seconds : of the preparation.
    phi_ms : packing fraction of the final state; plate_initial, plate_final : plate reference points.
    params : dict; initial, final : Packing (the Sigma = 0 packing and the last step's end state).
    """

    geometry: str
    dim: int
    L: int
    sigma: float
    sigma_step: float
    seed: int | None
    observable: str
    increments: tuple
    status: RunStatus
    value: float
    censored: bool
    converged: bool
    steps: int
    wall_seconds: float
    prepare_steps: int
    prepare_seconds: float
    plate_initial: np.ndarray
    plate_final: np.ndarray
    phi_ms: float
    params: dict
    initial: Packing = field(repr=False)
    final: Packing = field(repr=False)
    extras: dict = field(default_factory=dict)

    @property
    def sigma_reached(self) -> float:
        return self.increments[-1].sigma if self.increments else 0.0

    @property
    def sigma_flow(self) -> float:
        last = self.increments[-1] if self.increments else None
        return last.sigma if last is not None and last.censored else math.nan

    @property
    def gamma_ms(self):
        return self.value if self.observable == "gamma_ms" else None

    @property
    def delta_ms(self):
        return self.value if self.observable == "delta_ms" else None

    def to_dict(self) -> dict:
        """JSON-ready summary with ``increments`` (one dict per step), without the packings."""
        return {
            "protocol": "incremental",
            "geometry": self.geometry,
            "dim": self.dim,
            "L": self.L,
            "sigma": self.sigma,
            "sigma_step": self.sigma_step,
            "seed": self.seed,
            "observable": self.observable,
            "value": self.value,
            self.observable: self.value,
            "status": str(self.status),
            "censored": self.censored,
            "converged": self.converged,
            "sigma_reached": self.sigma_reached,
            "sigma_flow": None if math.isnan(self.sigma_flow) else self.sigma_flow,
            "steps": self.steps,
            "wall_seconds": self.wall_seconds,
            "prepare_steps": self.prepare_steps,
            "prepare_seconds": self.prepare_seconds,
            "plate_initial": [float(v) for v in self.plate_initial],
            "plate_final": [float(v) for v in self.plate_final],
            "phi_ms": self.phi_ms,
            "params": self.params,
            "extras": self.extras,
            "increments": [s.to_dict(self.observable) for s in self.increments],
        }


def _check(params) -> list:
    if getattr(params, "protocol", "single") != "incremental":
        raise ParameterError(f"protocol must be 'incremental' here (got {params.protocol!r})")
    return sigma_steps(params.sigma, params.sigma_step)


def iter_incremental(packing: Packing, params, seed: int | None = None, prepare_steps=0, prepare_seconds=0.0):
    """Generator form of :func:`incremental_to_ms`: yields the Progress of every block of every step,
    returns an IncrementalResult."""
    grid = _check(params)
    current, steps = packing, []
    for k, s in enumerate(grid, start=1):
        res = yield from iter_shear(current, step_params(params, s), seed=seed)
        steps.append(_record(packing, params, k, s, res))
        current = res.final
        if res.status is not RunStatus.MS:  # flowed to a cap: censored, and the path ends here
            break
    return path_result(packing, params, seed, steps, prepare_steps, prepare_seconds)


def path_result(initial, params, seed, steps, prepare_steps=0, prepare_seconds=0.0) -> IncrementalResult:
    """The IncrementalResult of a path from its Sigma = 0 packing and its steps (StepResults, in order)."""
    geom = get_geometry(params.geometry)
    last = steps[-1]
    plate = initial.plate_offsets.shape[0]
    seed = seed if seed is not None else initial.meta.get("seed")
    return IncrementalResult(
        **identity_fields(params, geom, seed, last.status, initial, last.final),
        sigma_step=params.sigma_step,
        increments=tuple(steps),
        value=last.value,
        steps=sum(s.steps for s in steps),
        wall_seconds=sum(s.wall_seconds for s in steps),
        prepare_steps=prepare_steps,
        prepare_seconds=prepare_seconds,
        plate_initial=initial.plate_pos.copy() if plate else np.zeros(0),
        plate_final=last.final.plate_pos.copy() if plate else np.zeros(0),
        phi_ms=last.phi_ms,
        extras=dict(last.extras),
    )


def incremental_to_ms(packing: Packing, params, seed: int | None = None, progress=None) -> IncrementalResult:
    """Raise Sigma in steps of ``params.sigma_step`` up to ``params.sigma`` on the MS packing ``packing``.

    Parameters
    ----------
    packing : Packing, an MS packing at Sigma = 0 (from :func:`prepare_packing` or a file).
    params : ShearParams or RiverbedParams with ``protocol = "incremental"``, ``sigma_step`` > 0 (the step of
        Sigma, dimensionless) and ``sigma`` >= sigma_step (S, the largest Sigma); ``strain_cap`` (riverbed
        ``delta_cap``) and ``max_steps_shear`` are the caps of each step.
    seed : int or None, recorded in the result (default: the packing's meta).
    progress : callable(Progress) or None, called after every block of every step.

    Returns
    -------
    IncrementalResult; ``increments`` holds one StepResult per step run.
    """
    return drain(iter_incremental(packing, params, seed=seed), progress)


def run_incremental(params, seed: int, progress=None):
    """Prepare the Sigma = 0 packing of ``seed`` and run the incremental path of ``params`` from it.

    A preparation that hits its step cap gives the single-step ``prepare_cap`` RunResult (no path).
    """
    _check(params)
    prep = prepare_packing(params, seed, progress)
    if not prep.converged:
        from .shear_to_ms import unprepared_result

        return unprepared_result(params, seed, prep)
    return drain(
        iter_incremental(
            prep.packing, params, seed=seed, prepare_steps=prep.steps, prepare_seconds=prep.wall_seconds
        ),
        progress,
    )


__all__ = [
    "IncrementalResult",
    "RunResult",
    "StepResult",
    "incremental_to_ms",
    "iter_incremental",
    "on_grid",
    "path_result",
    "run_incremental",
    "shear_step",
    "sigma_steps",
    "step_params",
]
