"""Parameters of 2D/3D boundary-driven simple shear (Sec. II, App. A1). Units: D = m = p = 1."""

from __future__ import annotations

from dataclasses import dataclass, field

from .base import PLATE_CHECKS, ModelParams, param
from .checks import Choice, Int, Real


@dataclass(frozen=True, kw_only=True)
class ShearParams(ModelParams):
    """Parameters of 2D/3D boundary-driven simple shear at fixed Sigma = tau/p (Sec. II, App. A1).

    Parameters
    ----------
    dim : int, 2 or 3
    L : int >= 2, box edge along the periodic x (and z) axes, in D. N = L^dim grains.
    sigma : float in [0, 10], Sigma = tau / p, dimensionless.
    kappa : float > 0, K / (p D^(d-1)), default 1000.
    Gamma : float >= 0, B / sqrt(m p D^(d-2)), default 5.
    dt_factor : float in (0, 1], dt = dt_factor sqrt(m / K'), default 0.1.
    F_tol : float > 0, MS force tolerance in p D^(d-1), default 1e-8.
    v_tol : float > 0 or None, MS speed tolerance in sqrt(p D^d / m); None means F_tol (see Notes).
    n_check : int >= 1, steps between MS checks, default 100.
    strain_cap : float > 0, a shear run stops (censored) at this strain, default 10.
    max_steps_prepare, max_steps_shear : int >= 1, step caps of the two stages (censored when hit).
    floor : "frozen_lattice" (spec default) or "flat_noslip".
    damping : "uniform" (spec default), "diameter" or "mass".
    force_law : "inverse" (Eq. A3, spec default for shear) or "linear".
    phi0 : float in (0, 0.6], packing fraction of the random initial placement, default 0.3.
    diameter_ratio : float >= 1 or None (None: 1.4 in 2D, 1.2 in 3D).
    skin : float > 0, Verlet-list skin in D, default 0.2.
    plate_check : "total" (default) or "per_particle", see PLATE_CHECKS.
    finish : "damped" (default: the spec's damped dynamics to MS) or "fire" (FIRE finishes the last
        relaxation of each stage, preparation included; see FINISHES and :mod:`grainshear.engine.fire`).
    fire_switch : float > 0, residual force in p D^(d-1) below which a steadily decaying driven stage may be
        handed to FIRE (default 3e-3).
    fire_verify : float in (0, 1], largest distance in D between FIRE's MS state and the damped tail's
        predicted end point for FIRE's result to be accepted in the driven stage (default 0.1).
    fire_switch_prepare : float > 0, residual below which the preparation is handed to FIRE, whose MS state
        is then taken as it is (default 0.1).

    The shared fields, their checks and their help live in :class:`~grainshear.params.base.ModelParams`.

    Notes
    -----
    The spec writes v_tol = F_tol / B; the LAMMPS cross-check (``tests/data/lammps-crosscheck``) and the
    packings it ships use max speed < 1e-8 = F_tol. We default to F_tol so that the step counts of the
    cross-check are reproduced; ``v_tol = F_tol / Gamma`` gives the spec's literal rule.
    """

    FIELD_ORDER = (
        "dim", "L", "sigma", "kappa", "Gamma", "dt_factor", "F_tol", "v_tol", "n_check", "strain_cap",
        "max_steps_prepare", "max_steps_shear", "floor", "damping", "force_law", "phi0", "diameter_ratio",
        "skin", "plate_check", "finish", "fire_switch", "fire_verify", "fire_switch_prepare", "placement", "protocol",
        "sigma_step", "friction", "kt_ratio", "rot_drag", "prepare_dt_factor", "prepare_finish",
        "geometry",
    )  # fmt: skip

    dim: int = param(2, "dimension", "", Int(2, 3))
    strain_cap: float = param(
        10.0, "a driven run stops (censored) at this strain", "", Real(0.0, lo_open=True)
    )
    plate_check: str = param("total", "plate force balance in the MS test: total or per plate particle", "",
                             Choice(PLATE_CHECKS))  # fmt: skip
    geometry: str = field(default="shear", init=False)

    @property
    def ratio(self) -> float:
        """Large/small diameter ratio actually used."""
        if self.diameter_ratio is not None:
            return self.diameter_ratio
        return 1.4 if self.dim == 2 else 1.2

    @property
    def N(self) -> int:
        """Number of grains, L^dim."""
        return self.L**self.dim
