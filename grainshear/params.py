"""Model and protocol parameters, checked when built.

Every parameter of the model (``docs/model.md``) is a field with its default there. Units: D = m = p = 1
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
#: How a stage ends: "damped" runs the spec's damped dynamics all the way to MS (the reference); "fire" hands
#: the exponential tail of the last relaxation to the FIRE minimiser and accepts its MS state only where it
#: matches the tail's prediction (:mod:`grainshear.engine.fire`).
FINISHES = ("damped", "fire")
#: fields added after the first release, with the defaults that leave a run as it was: ids of runs (sweep
#: task and preparation ids) omit them at these values, so that existing sweeps resume unchanged
LATER_FIELDS = {"finish": "damped", "fire_switch": 3e-3, "fire_verify": 0.1, "fire_switch_prepare": 0.1}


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
    their lists; phi0 in (0, 0.6]; diameter_ratio in [1, 3] or None; skin in (0, 1]; finish from FINISHES;
    fire_switch > 0; fire_verify in (0, 1]. Warns (PhysicsWarning)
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
    s(
        params,
        "diameter_ratio",
        check_real("diameter_ratio", params.diameter_ratio, 1.0, 3.0, allow_none=True),
    )
    s(params, "skin", check_real("skin", params.skin, 0.0, 1.0, lo_open=True))
    check_choice("finish", params.finish, FINISHES)
    s(params, "fire_switch", check_real("fire_switch", params.fire_switch, 0.0, lo_open=True))
    s(params, "fire_verify", check_real("fire_verify", params.fire_verify, 0.0, 1.0, lo_open=True))
    s(
        params,
        "fire_switch_prepare",
        check_real("fire_switch_prepare", params.fire_switch_prepare, 0.0, lo_open=True),
    )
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
    finish : "damped" (default: the spec's damped dynamics to MS) or "fire" (FIRE finishes the last
        relaxation of each stage, preparation included; see FINISHES and :mod:`grainshear.engine.fire`).
    fire_switch : float > 0, residual force in p D^(d-1) below which a steadily decaying driven stage may be
        handed to FIRE (default 3e-3).
    fire_verify : float in (0, 1], largest distance in D between FIRE's MS state and the damped tail's
        predicted end point for FIRE's result to be accepted in the driven stage (default 0.1).
    fire_switch_prepare : float > 0, residual below which the preparation is handed to FIRE, whose MS state
        is then taken as it is (default 0.1).

    Notes
    -----
    The spec writes v_tol = F_tol / B; the LAMMPS cross-check (``tests/data/lammps-crosscheck``) and the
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
    finish: str = "damped"
    fire_switch: float = 3e-3
    fire_verify: float = 0.1
    fire_switch_prepare: float = 0.1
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


def fast_settings(geometry: str = "shear", dim: int = 2, larger_dt: bool = False) -> dict:
    """The fast settings of a geometry, as parameter overrides.

    - ``finish = "fire"``: FIRE relaxes the exponential tail of each stage. In the driven stage it leaves
      each run's value as the damped dynamics gives it (measured: 100 runs of 2D L = 10 and 20 at Sigma =
      0.12, 32 at L = 10, Sigma = 0.06 and 0.17, 20 of 3D L = 6, 12 riverbed runs at L = 20: none changed
      by more than 3e-7 relative);
    - ``phi0 = 0.45`` in 2D simple shear, a denser random start (less compression to do; random sequential
      addition placed every one of 60 seeds at L = 3-10 and 15 at L = 20, where 0.5 failed at L = 6; phi_ms
      and z without rattlers of the Sigma = 0 ensemble unchanged within errors). 3D keeps 0.3: random
      sequential addition of the 3D mixture does not reach 0.35 reliably. The riverbed keeps 0.3: a bed
      sedimented from a column at 0.45 is denser (bed packing fraction 0.7432 +- 0.0025 against
      0.7297 +- 0.0031 at L = 20, 40 seeds), whereas the FIRE finish leaves it as it was.

    ``larger_dt`` adds ``dt_factor = 0.4``: four times fewer steps again, stable (a run at 0.9 still reaches
    MS, one at 1.0 does not), and in 2D at Sigma = 0.12 every gamma_ms agreed with dt_factor 0.1 to 3e-7.
    But a run whose path passes close to a branch point goes elsewhere: 1 of 16 at 2D L = 10, Sigma = 0.17,
    3 of 20 in 3D L = 6 (2 of which also change, by 1.7 and 6.5 %, when dt is halved instead: the spec's
    dt is not converged for them either), and most flowing riverbed runs (which are chaotic: halving dt changes 9 of
    12 at L = 20, Sigma' = 0.45). So it is for ensembles, and is not part of the default fast settings.

    Examples
    --------
    >>> sorted(fast_settings("shear", 2).items())
    [('finish', 'fire'), ('phi0', 0.45)]
    >>> fast_settings("shear", 3, larger_dt=True)["dt_factor"]
    0.4
    """
    check_choice("geometry", geometry, GEOMETRIES)
    out = {"finish": "fire"}
    if geometry == "shear" and dim == 2:
        out["phi0"] = 0.45
    if larger_dt:
        out["dt_factor"] = 0.4
    return out
