"""The parameters every geometry shares, defined once: value, check, meaning and unit of each field.

Each field is declared with :func:`param`, which keeps its meaning, unit and allowed range (a rule of
:mod:`grainshear.params.checks`) in the field's metadata; ``ModelParams.__post_init__`` applies the rules, and
the CLI (``grainshear run --help``) writes its help from the same metadata. Units: D = m = p = 1 (simple
shear) or D = m = g' = 1 (riverbed); see :mod:`grainshear.units`.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field
from typing import ClassVar

from ..errors import ParameterError, PhysicsWarning
from ..model.laws import FLOORS, FORCE_LAWS
from .checks import Choice, Int, Real

#: Drag coefficient per grain: B_i = B ("uniform", the spec's choice), B D_i ("diameter") or B m_i ("mass").
DAMPING_MODES = ("uniform", "diameter", "mass")
GEOMETRIES = ("shear", "riverbed")
#: How the plate's force balance enters the MS test: the total net force (the LAMMPS cross-check's rule,
#: default) or the net force per plate particle (the spec's literal wording; looser by L^(d-1)).
PLATE_CHECKS = ("total", "per_particle")
#: How a stage ends: "damped" runs the spec's damped dynamics all the way to MS (the reference); "fire" hands
#: the exponential tail of the last relaxation to the FIRE minimiser and accepts its MS state only where it
#: matches the tail's prediction (:mod:`grainshear.engine.fire`).
FINISHES = ("damped", "fire")
#: The random initial placement: "rsa", random sequential addition (the original; O(N^2), and the 3D mixture
#: cannot be placed above phi0 ~ 0.3); "pushed", random centres pushed apart until no pair overlaps by more
#: than 1/kappa of its contact distance (O(N), up to phi0 = 0.6; :mod:`grainshear.model.placement`).
PLACEMENTS = ("rsa", "pushed")
#: How Sigma is applied to the Sigma = 0 packing: at once ("single", the paper's protocol) or raised in steps
#: of ``sigma_step`` up to ``sigma``, each step run to MS on the previous step's packing ("incremental",
#: the paper's "Sigma increased incrementally in small steps"; :mod:`grainshear.protocols.incremental`).
PROTOCOLS = ("single", "incremental")
#: The default k_t/k_n: 2/7, the ratio of Silbert et al., PRE 64, 051302 (2001), at which a sticking
#: contact's tangential oscillation (with the spheres' rolling) has the normal one's frequency; for disks that
#: ratio is 1/3, so 2/7 is slightly below it in 2D: the time step's stability is set by the normal springs.
KT_RATIO = 2.0 / 7.0


def param(default, help: str, unit: str = "", check=None, **kwargs):  # noqa: A002 - argparse's name
    """A dataclass field with its meaning (``help``), ``unit`` and rule (``check``) kept in its metadata."""
    return field(default=default, metadata={"help": help, "unit": unit, "check": check}, **kwargs)


def describe(f: dataclasses.Field) -> str:
    """One line for a field: meaning, unit, allowed range and default (the CLI's help text)."""
    meta = f.metadata
    text = meta.get("help", f.name) + (f" [{meta['unit']}]" if meta.get("unit") else "")
    parts = [text]
    if meta.get("check") is not None:
        parts.append(meta["check"].describe())
    parts.append(f"default {f.default}")
    return "; ".join(parts)


@dataclass(frozen=True, kw_only=True)
class ModelParams:
    """The fields and checks shared by :class:`~grainshear.params.ShearParams` and
    :class:`~grainshear.params.RiverbedParams` (see those for the geometry's own fields and defaults)."""

    #: the order of the fields in ``to_dict`` (that of the first release); set by each geometry
    FIELD_ORDER: ClassVar[tuple] = ()

    L: int = param(10, "system size: box edge along the periodic axes", "D", Int(2, 4096))
    sigma: float = param(0.0, "driving: Sigma = tau/p (riverbed: Sigma' = B v0/(m g'))", "", Real(0.0, 10.0))
    kappa: float = param(
        1000.0, "contact stiffness K/(p D^(d-1)) (riverbed: K/(m g'))", "", Real(0.0, lo_open=True)
    )
    Gamma: float = param(5.0, "damping B/sqrt(m p D^(d-2)) (riverbed: (B/m)/sqrt(g'/D))", "", Real(0.0))
    dt_factor: float = param(0.1, "time step in units of sqrt(m/K')", "", Real(0.0, 1.0, lo_open=True))
    F_tol: float = param(1e-8, "MS force tolerance", "p D^(d-1) (riverbed: m g')", Real(0.0, lo_open=True))
    v_tol: float | None = param(
        None, "MS speed tolerance (None: F_tol)", "sqrt(p D^d/m)", Real(0.0, lo_open=True, allow_none=True)
    )
    n_check: int = param(100, "steps between MS checks", "", Int(1))
    max_steps_prepare: int = param(
        20_000_000, "step cap of the preparation (the run is prepare_cap when hit)", "", Int(1)
    )
    max_steps_shear: int = param(
        50_000_000, "step cap of the driven stage (censored step_cap when hit)", "", Int(1)
    )
    floor: str = param("frozen_lattice", "floor at y = 0", "", Choice(FLOORS))
    damping: str = param("uniform", "drag per grain: B, B D_i or B m_i", "", Choice(DAMPING_MODES))
    force_law: str = param("inverse", "contact law: Eq. (A3) or App. A2", "", Choice(FORCE_LAWS))
    phi0: float = param(
        0.3, "packing fraction of the random initial placement", "", Real(0.0, 0.6, lo_open=True)
    )
    diameter_ratio: float | None = param(
        None, "large/small diameter ratio (None: the geometry's)", "", Real(1.0, 3.0, allow_none=True)
    )
    skin: float = param(0.2, "Verlet-list skin", "D", Real(0.0, 1.0, lo_open=True))
    finish: str = param(
        "damped", "how a stage's last relaxation ends: damped dynamics or FIRE", "", Choice(FINISHES)
    )
    fire_switch: float = param(
        3e-3,
        "residual below which a driven stage may be handed to FIRE",
        "p D^(d-1)",
        Real(0.0, lo_open=True),
    )
    fire_verify: float = param(
        0.1,
        "largest distance of FIRE's MS state from the damped tail's prediction",
        "D",
        Real(0.0, 1.0, lo_open=True),
    )
    fire_switch_prepare: float = param(
        0.1, "residual below which the preparation is handed to FIRE", "p D^(d-1)", Real(0.0, lo_open=True)
    )
    prepare_dt_factor: float | None = param(
        None, "time step of the preparation in units of sqrt(m/K') (None: dt_factor)", "",
        Real(0.0, 1.0, lo_open=True, allow_none=True),
    )  # fmt: skip
    prepare_finish: str | None = param(
        None, "how the preparation's last relaxation ends (None: finish)", "", Choice((*FINISHES, None)),
    )  # fmt: skip
    placement: str = param(
        "rsa",
        "initial placement: random sequential addition, or random centres pushed apart (O(N), dense)",
        "",
        Choice(PLACEMENTS),
    )
    protocol: str = param(
        "single", "Sigma applied at once (single) or raised in steps of sigma_step (incremental)", "",
        Choice(PROTOCOLS),
    )  # fmt: skip
    sigma_step: float | None = param(
        None, "the step of Sigma in the incremental protocol (sigma is the largest Sigma)", "",
        Real(0.0, 10.0, lo_open=True, allow_none=True),
    )  # fmt: skip

    friction: float = param(
        0.0, "Coulomb friction coefficient mu of every contact (0: frictionless grains)", "",
        Real(0.0, 10.0),
    )  # fmt: skip
    kt_ratio: float = param(
        KT_RATIO, "tangential over normal contact stiffness k_t/k_n (with friction > 0)", "",
        Real(0.0, 1.0, lo_open=True),
    )  # fmt: skip
    rot_drag: float = param(
        1.0, "rotational drag rate over the translational one, (B_rot/I)/(B_i/m_i) (with friction > 0)", "",
        Real(0.0, 100.0),
    )  # fmt: skip

    def __post_init__(self):
        for f in self.checked_fields():
            object.__setattr__(self, f.name, f.metadata["check"](f.name, getattr(self, f.name)))
        self._check_protocol()
        self._check_friction()
        self._warn_regime()

    def _check_protocol(self):
        if self.protocol == "single":
            if self.sigma_step is not None:
                raise ParameterError(
                    f"sigma_step applies only with protocol = 'incremental' (got sigma_step = "
                    f"{self.sigma_step!r} with protocol = 'single')"
                )
            return
        if self.sigma_step is None:
            raise ParameterError("sigma_step must be given (a real number > 0) with protocol = 'incremental'")
        if self.sigma < self.sigma_step * (1 - 1e-9):
            raise ParameterError(
                f"sigma must be >= sigma_step = {self.sigma_step:g} with protocol = 'incremental' (sigma is "
                f"the largest Sigma the run goes to; got {self.sigma!r})"
            )

    def _check_friction(self):
        if self.friction == 0.0:
            for name, default in (("kt_ratio", KT_RATIO), ("rot_drag", 1.0)):
                if getattr(self, name) != default:
                    raise ParameterError(
                        f"{name} applies only with friction > 0 (got {name} = {getattr(self, name)!r} with "
                        f"friction = 0)"
                    )
            return

    @classmethod
    def checked_fields(cls) -> list:
        """The settable fields in ``FIELD_ORDER``, each with its rule (the order checks and the CLI use)."""
        by_name = {f.name: f for f in dataclasses.fields(cls)}
        return [by_name[n] for n in cls.FIELD_ORDER if by_name[n].init and by_name[n].metadata.get("check")]

    def _warn_regime(self):
        # stacklevel 4: warn <- _warn_regime <- __post_init__ <- __init__ <- the caller
        if self.kappa < 200:
            warnings.warn(f"kappa = {self.kappa} < 200 is softer than the paper checked", PhysicsWarning, 4)
        if self.Gamma < 3:
            warnings.warn(f"Gamma = {self.Gamma} < 3 is below the paper's checked damping", PhysicsWarning, 4)

    @property
    def v_tol_value(self) -> float:
        """The MS speed tolerance actually used: ``v_tol``, or ``F_tol`` where it is None."""
        return self.F_tol if self.v_tol is None else self.v_tol

    def preparation(self):
        """The parameters the Sigma = 0 preparation runs with: ``dt_factor`` and ``finish`` replaced by
        ``prepare_dt_factor`` and ``prepare_finish`` where those are given (a preparation of the spec's
        dynamics under a faster drive, say), the two then left at None. Units: D = m = p = 1."""
        if self.prepare_dt_factor is None and self.prepare_finish is None:
            return self
        return self.replace(
            dt_factor=self.dt_factor if self.prepare_dt_factor is None else self.prepare_dt_factor,
            finish=self.finish if self.prepare_finish is None else self.prepare_finish,
            prepare_dt_factor=None, prepare_finish=None,
        )  # fmt: skip

    def replace(self, **changes):
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Every parameter as a JSON-ready dict (the ``ratio`` and ``v_tol`` actually used included)."""
        d = {name: getattr(self, name) for name in self.FIELD_ORDER}
        d["diameter_ratio"] = self.ratio
        d["v_tol"] = self.v_tol_value
        return d

    @property
    def ratio(self) -> float:  # pragma: no cover - every geometry defines its own
        raise NotImplementedError
