"""Parameters of the 2D riverbed (Sec. II, Fig. 1c, App. A2). Units: D = m = g' = 1."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..model.laws import FLOORS, FORCE_LAWS
from .base import ModelParams, param
from .checks import Choice, Int, Real


def _help(name: str) -> str:
    """The shared field's meaning, kept when the riverbed changes only its default or range."""
    return ModelParams.__dataclass_fields__[name].metadata["help"]


@dataclass(frozen=True, kw_only=True)
class RiverbedParams(ModelParams):
    """Parameters of the 2D riverbed.

    Parameters
    ----------
    L : int >= 3, width along the periodic x axis, in D; N = 5 L grains (half large, ratio 1.4).
    sigma : float in [0, 10], Sigma' = B v0 / (m g'), the Shields-like number, dimensionless.
    H : float > 0, the height in D at which the flow speed is v0 (default 5, the paper's bed height).
    kappa : float > 0, K/(m g'), default 1000.   Gamma : float > 0, (B/m)/sqrt(g'/D), default 5.
    dt_factor, F_tol (in m g'), v_tol (None: F_tol), n_check, skin : as for ShearParams.
    delta_cap : float > 0, a driven run stops (censored) once |delta_ms| reaches this, in D (default 1000).
    max_steps_prepare, max_steps_shear : int step caps (censored when hit).
    floor : "flat_noslip" (default, as printed) or "frozen_lattice".
    damping : "uniform", "diameter" or "mass".   force_law : "linear" (App. A2, default) or "inverse".
    phi0 : float, packing fraction of the random column the grains sediment from (default 0.3).
    diameter_ratio : float >= 1, default 1.4.
    finish, fire_switch and fire_switch_prepare (in m g'), fire_verify : as for ShearParams.

    The shared fields, their checks and their help live in :class:`~grainshear.params.base.ModelParams`.
    """

    FIELD_ORDER = (
        "L", "sigma", "H", "kappa", "Gamma", "dt_factor", "F_tol", "v_tol", "n_check", "delta_cap",
        "max_steps_prepare", "max_steps_shear", "floor", "damping", "force_law", "phi0", "diameter_ratio",
        "skin", "finish", "fire_switch", "fire_verify", "fire_switch_prepare", "placement", "protocol",
        "sigma_step", "friction", "kt_ratio", "rot_drag", "prepare_dt_factor", "prepare_finish",
        "geometry",
    )  # fmt: skip

    # the shared fields whose default or range differ here (they keep their place and their help)
    L: int = param(40, "bed width along the periodic x axis (N = 5 L grains)", "D", Int(3, 100_000))
    Gamma: float = param(ModelParams.Gamma, _help("Gamma"), "", Real(0.0, lo_open=True))
    floor: str = param("flat_noslip", _help("floor"), "", Choice(FLOORS))
    force_law: str = param("linear", _help("force_law"), "", Choice(FORCE_LAWS))
    # the riverbed's own
    H: float = param(5.0, "height at which the flow speed is v0", "D", Real(0.0, lo_open=True))
    delta_cap: float = param(1000.0, "a driven run stops (censored) once |delta_ms| reaches this", "D",
                             Real(0.0, lo_open=True))  # fmt: skip
    geometry: str = field(default="riverbed", init=False)
    dim: int = field(default=2, init=False)

    @property
    def ratio(self) -> float:
        """Large/small diameter ratio actually used (1.4 unless set)."""
        return 1.4 if self.diameter_ratio is None else self.diameter_ratio

    @property
    def N(self) -> int:
        """Number of grains, 5 L."""
        return 5 * self.L

    @property
    def v0(self) -> float:
        """Flow speed at y = H, in sqrt(g' D): v0 = Sigma' m g' / B."""
        return self.sigma / self.Gamma
