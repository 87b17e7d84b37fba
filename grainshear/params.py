"""Model and protocol parameters, checked when built.

Every parameter of ``../shared/spec/model.md`` is a field with the spec's default. Units: D = m = p = 1
(simple shear) or D = m = g' = 1 (riverbed); see :mod:`grainshear.units`. Invalid values raise
:class:`~grainshear.errors.ParameterError` naming the parameter, the allowed range and the value.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import warnings
from dataclasses import dataclass, field

from .errors import ParameterError, PhysicsWarning

#: Contact laws: "inverse" is Eq. (A3), F = K (D_ij/r - 1); "linear" is App. A2, F = K (1 - r/D_ij).
FORCE_LAWS = ("inverse", "linear")
#: Drag coefficient per grain: B_i = B ("uniform", the spec's choice), B D_i ("diameter") or B m_i ("mass").
DAMPING_MODES = ("uniform", "diameter", "mass")
#: Floors: a frozen copy of the plate lattice at y = 0, or a flat mirror wall with no-slip for touching grains.
FLOORS = ("frozen_lattice", "flat_noslip")
GEOMETRIES = ("shear", "riverbed")
#: How the plate's force balance enters the MS test: the total net force (the LAMMPS cross-check's rule,
#: default) or the net force per plate particle (the spec's literal wording; looser by L^(d-1)).
PLATE_CHECKS = ("total", "per_particle")


def _is_number(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def check_real(name: str, value, lo=None, hi=None, lo_open=False, hi_open=False, allow_none=False):
    """Return ``float(value)`` after checking it is a finite real number in the stated range."""
    if value is None and allow_none:
        return None
    if not _is_number(value) or not math.isfinite(float(value)):
        raise ParameterError(f"{name} must be a finite real number (got {value!r})")
    v = float(value)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ParameterError(f"{name} must be {'>' if lo_open else '>='} {lo} (got {value!r})")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ParameterError(f"{name} must be {'<' if hi_open else '<='} {hi} (got {value!r})")
    return v


def check_int(name: str, value, lo=None, hi=None, allow_none=False):
    """Return ``int(value)`` after checking it is an integer (an integral float is refused) in range."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{name} must be an integer (got {value!r})")
    v = int(value)
    if lo is not None and v < lo:
        raise ParameterError(f"{name} must be an integer >= {lo} (got {value!r})")
    if hi is not None and v > hi:
        raise ParameterError(f"{name} must be an integer <= {hi} (got {value!r})")
    return v


def check_choice(name: str, value, choices):
    if value not in choices:
        raise ParameterError(f"{name} must be one of {', '.join(map(repr, choices))} (got {value!r})")
    return value


def check_model_fields(params, gamma_positive: bool) -> None:
    """Check (and normalise in place) the fields every geometry's frozen params share.

    kappa > 0; Gamma >= 0 (> 0 where ``gamma_positive``: the riverbed's flow speed is Sigma'/Gamma'); dt_factor
    in (0, 1]; F_tol > 0; v_tol > 0 or None; n_check >= 1; step caps >= 1; floor, damping and force_law from
    their lists; phi0 in (0, 0.6]; diameter_ratio in [1, 3] or None; skin in (0, 1]. Warns (PhysicsWarning)
    for kappa < 200 or Gamma < 3, outside the regime the paper checked.
    """
    s = object.__setattr__
    s(params, "kappa", check_real("kappa", params.kappa, 0.0, lo_open=True))
    s(params, "Gamma", check_real("Gamma", params.Gamma, 0.0, lo_open=gamma_positive))
    s(params, "dt_factor", check_real("dt_factor", params.dt_factor, 0.0, 1.0, lo_open=True))
    s(params, "F_tol", check_real("F_tol", params.F_tol, 0.0, lo_open=True))
    s(params, "v_tol", check_real("v_tol", params.v_tol, 0.0, lo_open=True, allow_none=True))
    s(params, "n_check", check_int("n_check", params.n_check, 1))
    s(params, "max_steps_prepare", check_int("max_steps_prepare", params.max_steps_prepare, 1))
    s(params, "max_steps_shear", check_int("max_steps_shear", params.max_steps_shear, 1))
    check_choice("floor", params.floor, FLOORS)
    check_choice("damping", params.damping, DAMPING_MODES)
    check_choice("force_law", params.force_law, FORCE_LAWS)
    s(params, "phi0", check_real("phi0", params.phi0, 0.0, 0.6, lo_open=True))
    s(params, "diameter_ratio", check_real("diameter_ratio", params.diameter_ratio, 1.0, 3.0, allow_none=True))
    s(params, "skin", check_real("skin", params.skin, 0.0, 1.0, lo_open=True))
    if params.kappa < 200:
        warnings.warn(f"kappa = {params.kappa} < 200 is softer than the paper checked", PhysicsWarning, 4)
    if params.Gamma < 3:
        warnings.warn(f"Gamma = {params.Gamma} < 3 is below the paper's checked damping", PhysicsWarning, 4)


@dataclass(frozen=True)
class ShearParams:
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

    Notes
    -----
    The spec writes v_tol = F_tol / B; the LAMMPS cross-check (``shared/reference/lammps-crosscheck``) and the
    packings it ships use max speed < 1e-8 = F_tol. We default to F_tol so that the step counts of the
    cross-check are reproduced; ``v_tol = F_tol / Gamma`` gives the spec's literal rule.
    """

    dim: int = 2
    L: int = 10
    sigma: float = 0.0
    kappa: float = 1000.0
    Gamma: float = 5.0
    dt_factor: float = 0.1
    F_tol: float = 1e-8
    v_tol: float | None = None
    n_check: int = 100
    strain_cap: float = 10.0
    max_steps_prepare: int = 20_000_000
    max_steps_shear: int = 50_000_000
    floor: str = "frozen_lattice"
    damping: str = "uniform"
    force_law: str = "inverse"
    phi0: float = 0.3
    diameter_ratio: float | None = None
    skin: float = 0.2
    plate_check: str = "total"
    geometry: str = field(default="shear", init=False)

    def __post_init__(self):
        s = object.__setattr__
        s(self, "dim", check_int("dim", self.dim, 2, 3))
        s(self, "L", check_int("L", self.L, 2, 4096))
        s(self, "sigma", check_real("sigma", self.sigma, 0.0, 10.0))
        s(self, "strain_cap", check_real("strain_cap", self.strain_cap, 0.0, lo_open=True))
        check_choice("plate_check", self.plate_check, PLATE_CHECKS)
        check_model_fields(self, gamma_positive=False)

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

    @property
    def v_tol_value(self) -> float:
        return self.F_tol if self.v_tol is None else self.v_tol

    def replace(self, **changes) -> "ShearParams":
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Every parameter as a JSON-ready dict (the ``ratio`` actually used included)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["diameter_ratio"] = self.ratio
        d["v_tol"] = self.v_tol_value
        return d


def params_from_dict(d: dict):
    """Build ShearParams or RiverbedParams from a dict such as ``to_dict()`` wrote (unknown keys refused)."""
    d = dict(d)
    geometry = d.pop("geometry", "shear")
    check_choice("geometry", geometry, GEOMETRIES)
    if geometry == "shear":
        cls = ShearParams
    else:
        from .model.geometry.riverbed import RiverbedParams as cls  # noqa: N813
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ParameterError(f"unknown parameter(s) for geometry {geometry!r}: {', '.join(unknown)}")
    return cls(**d)
