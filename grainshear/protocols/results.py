"""Frozen result objects of the protocols."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from ..model.state import Packing
from ..status import RunStatus


@dataclass(frozen=True)
class Progress:
    """One block of a running stage: step count, order parameter so far, largest net force, largest speed.

    ``snapshot()`` returns the current state as a Packing (a copy; call it only when a frame is wanted).
    """

    stage: str
    step: int
    value: float
    residual: float
    max_speed: float
    steps_per_second: float
    done: bool = False
    snapshot: Callable | None = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class PrepareResult:
    """Outcome of preparing a Sigma = 0 MS packing.

    converged : bool, False when the step cap was hit (the packing is then not MS).
    steps : int; wall_seconds : float; phi : float, packing fraction (dimensionless).
    resumed_from : int or None, the step a checkpoint restored the preparation to (None: not resumed).
    """

    packing: Packing = field(repr=False)
    converged: bool
    steps: int
    wall_seconds: float
    phi: float
    resumed_from: int | None = None


@dataclass(frozen=True)
class RunResult:
    """Outcome of one driven run from an MS packing to the next (or to a cap).

    Attributes
    ----------
    geometry, dim, L, sigma, seed : the run's identity (sigma is Sigma = tau/p, or Sigma' in the riverbed).
    observable : "gamma_ms" or "delta_ms"; value : its value (strain, or displacement in D) when MS was
        reached, or the value reached so far when censored.
    gamma_ms, delta_ms : the same value under its own name (the other is None).
    censored : bool, True when a strain or step cap stopped the run (``value`` is then a lower bound);
        ``status.censored``.
    converged : bool, True when the final state is MS.
    status : a :class:`~grainshear.status.RunStatus`: MS, STRAIN_CAP, STEP_CAP (or PREPARE_CAP from
        :func:`~grainshear.protocols.run_once`, whose preparation never reached MS).
    steps : int, steps of the driven stage; prepare_steps : steps of the preparation (0 when given a packing).
    wall_seconds : float, of the driven stage; prepare_seconds likewise.
    plate_initial, plate_final : (dim,) plate reference points (simple shear), else empty.
    phi_ms : packing fraction of the final packing (dimensionless).
    params : dict, every model parameter.
    initial, final : Packing, the two states (save with ``to_npz``).
    extras : dict, geometry-specific scalars of the final packing (plate_height; riverbed: bed_height, in D).
    resumed_from : int or None, the step a checkpoint restored the driven stage to (None: not resumed).
    """

    geometry: str
    dim: int
    L: int
    sigma: float
    seed: int | None
    observable: str
    value: float
    censored: bool
    converged: bool
    status: RunStatus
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
    resumed_from: int | None = None

    @property
    def gamma_ms(self):
        return self.value if self.observable == "gamma_ms" else None

    @property
    def delta_ms(self):
        return self.value if self.observable == "delta_ms" else None

    def __post_init__(self):
        object.__setattr__(self, "status", RunStatus(self.status))

    def to_dict(self) -> dict:
        """JSON-ready dict of every field but the packings, with gamma_ms / delta_ms under their names."""
        d = asdict(self)
        d.pop("initial")
        d.pop("final")
        d["plate_initial"] = [float(v) for v in self.plate_initial]
        d["plate_final"] = [float(v) for v in self.plate_final]
        d["gamma_ms"] = self.gamma_ms
        d["delta_ms"] = self.delta_ms
        d["status"] = str(self.status)
        return d


def identity_fields(params, geom, seed: int | None, status, initial: Packing, final: Packing) -> dict:
    """The fields a run's result (:class:`RunResult`, or an incremental path's) takes from what was run: the
    parameters' geometry, dim, L, Sigma and every value, the seed, the geometry's observable, the status
    (with ``censored`` and ``converged``: MS) and the two states.

    Parameters
    ----------
    params : ShearParams or RiverbedParams
        The parameters of the run.
    geom : Geometry
        ``get_geometry(params.geometry)``.
    seed : int or None
        The seed recorded in the result.
    status : RunStatus or str
        How the run ended.
    initial, final : Packing
        The state the run started from and the state it ended in.
    """
    status = RunStatus(status)
    return {
        "geometry": params.geometry,
        "dim": params.dim,
        "L": params.L,
        "sigma": params.sigma,
        "seed": seed,
        "observable": geom.observable,
        "status": status,
        "censored": status.censored,
        "converged": status is RunStatus.MS,
        "params": params.to_dict(),
        "initial": initial,
        "final": final,
    }
