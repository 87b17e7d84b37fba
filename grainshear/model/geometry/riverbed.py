"""2D riverbed (Sec. II, Fig. 1c, App. A2): a sediment bed of N = 5L bidisperse grains, periodic in x, free
top, no-slip floor at y = 0, gravity -m_i g' y_hat and the drag of a linear flow profile
B_i (v0 y_i / H x_hat - v_i). Units: D = m = g' = 1, so forces are in m g' and time in sqrt(D/g').

Dimensionless groups: kappa' = K/(m g') = 1000, Gamma' = (B/m)/sqrt(g'/D) = 5, Sigma' = B v0/(m g'), so
v0 = Sigma' / Gamma' and only v0/H enters the equations (Sigma'_c(H) = Sigma'_c(5) H/5 exactly).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..._version import __version__
from ...engine.integrate import EngineConfig
from ...params import check_int, check_model_fields, check_real
from ..packing import (
    bidisperse_diameters,
    grain_volume,
    lattice_layer,
    packing_height_for,
    random_sequential_addition,
    seed_sequence,
)
from ..state import Packing
from . import register
from .shear_plate import drag_per_grain


@dataclass(frozen=True)
class RiverbedParams:
    """Parameters of the 2D riverbed.

    Parameters
    ----------
    L : int >= 3, width along the periodic x axis, in D; N = 5 L grains (half large, ratio 1.4).
    sigma : float in [0, 10], Sigma' = B v0 / (m g'), the Shields-like number, dimensionless.
    H : float > 0, the height in D at which the flow speed is v0 (default 5, the paper's bed height).
    kappa : float > 0, K/(m g'), default 1000.   Gamma : float >= 0, (B/m)/sqrt(g'/D), default 5.
    dt_factor, F_tol (in m g'), v_tol (None: F_tol), n_check, skin : as for ShearParams.
    delta_cap : float > 0, a driven run stops (censored) once |delta_ms| reaches this, in D (default 1000).
    max_steps_prepare, max_steps_shear : int step caps (censored when hit).
    floor : "flat_noslip" (default, as printed) or "frozen_lattice".
    damping : "uniform", "diameter" or "mass".   force_law : "linear" (App. A2, default) or "inverse".
    phi0 : float, packing fraction of the random column the grains sediment from (default 0.3).
    diameter_ratio : float >= 1, default 1.4.
    finish, fire_switch and fire_switch_prepare (in m g'), fire_verify : as for ShearParams.
    """

    L: int = 40
    sigma: float = 0.0
    H: float = 5.0
    kappa: float = 1000.0
    Gamma: float = 5.0
    dt_factor: float = 0.1
    F_tol: float = 1e-8
    v_tol: float | None = None
    n_check: int = 100
    delta_cap: float = 1000.0
    max_steps_prepare: int = 20_000_000
    max_steps_shear: int = 50_000_000
    floor: str = "flat_noslip"
    damping: str = "uniform"
    force_law: str = "linear"
    phi0: float = 0.3
    diameter_ratio: float | None = None
    skin: float = 0.2
    finish: str = "damped"
    fire_switch: float = 3e-3
    fire_verify: float = 0.1
    fire_switch_prepare: float = 0.1
    geometry: str = field(default="riverbed", init=False)
    dim: int = field(default=2, init=False)

    def __post_init__(self):
        s = object.__setattr__
        s(self, "L", check_int("L", self.L, 3, 100_000))
        s(self, "sigma", check_real("sigma", self.sigma, 0.0, 10.0))
        s(self, "H", check_real("H", self.H, 0.0, lo_open=True))
        s(self, "delta_cap", check_real("delta_cap", self.delta_cap, 0.0, lo_open=True))
        check_model_fields(self, gamma_positive=True)

    @property
    def ratio(self) -> float:
        return 1.4 if self.diameter_ratio is None else self.diameter_ratio

    @property
    def N(self) -> int:
        return 5 * self.L

    @property
    def v_tol_value(self) -> float:
        return self.F_tol if self.v_tol is None else self.v_tol

    @property
    def v0(self) -> float:
        """Flow speed at y = H, in sqrt(g' D): v0 = Sigma' m g' / B."""
        return self.sigma / self.Gamma

    def replace(self, **changes) -> "RiverbedParams":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "dim"}
        d["diameter_ratio"] = self.ratio
        d["v_tol"] = self.v_tol_value
        return d


class Riverbed:
    """The riverbed geometry; its order parameter is delta_ms, the grains' mean x displacement in D."""

    name = "riverbed"
    observable = "delta_ms"

    def initial_packing(self, params: RiverbedParams, seed: int) -> Packing:
        L = params.L
        rng = np.random.default_rng(seed_sequence(seed, 1, 2, L))
        N = params.N
        diam = bidisperse_diameters(N, N // 2, params.ratio, rng)
        mass = diam**2
        h = packing_height_for(float(grain_volume(diam, 2).sum()), L, 2, params.phi0)
        y_lo = 0.5 if params.floor == "frozen_lattice" else 0.0
        pos = random_sequential_addition(diam, L, 2, y_lo, y_lo + h, rng)
        floor = lattice_layer(L, 2, 0.0) if params.floor == "frozen_lattice" else np.zeros((0, 2))
        meta = {
            "geometry": "riverbed",
            "dim": 2,
            "L": L,
            "sigma": 0.0,
            "seed": int(seed),
            "params": params.to_dict(),
            "version": __version__,
        }
        return Packing(
            pos=pos,
            vel=np.zeros((N, 2)),
            diam=diam,
            mass=mass,
            box=np.array([float(L), 0.0]),
            plate_pos=np.zeros(2),
            plate_vel=np.zeros(2),
            plate_offsets=np.zeros((0, 2)),
            floor_pos=floor,
            meta=meta,
        )

    def engine_config(self, params: RiverbedParams, packing: Packing, driven: bool) -> EngineConfig:
        v0 = params.v0 if driven else 0.0
        return EngineConfig(
            K=params.kappa,
            law=params.force_law,
            floor=params.floor,
            B_i=drag_per_grain(params, packing.diam, packing.mass),
            dt=params.dt_factor * np.sqrt(1.0 / params.kappa),
            skin=params.skin,
            F_tol=params.F_tol,
            v_tol=params.v_tol_value,
            n_check=params.n_check,
            plate_ext=np.zeros(2),
            plate_B=0.0,
            gravity=1.0,
            flow_rate=v0 / params.H,
        )

    def caps(self, params):
        """(kernel strain cap, cap on the order parameter checked between blocks)."""
        return 0.0, params.delta_cap

    def measure(self, initial: Packing, final: Packing) -> float:
        """delta_ms: mean over grains of the unwrapped x displacement, in D."""
        return float((final.unwrapped_pos()[:, 0] - initial.unwrapped_pos()[:, 0]).mean())

    def progress_value(self, initial: Packing, sim) -> float:
        # a mean over grains: the engine's slot order (sorted by cell) does not matter
        x = sim.x[: sim.N, 0] + sim.image[:, 0] * sim.L
        return float(x.mean() - initial.unwrapped_pos()[:, 0].mean())

    @staticmethod
    def bed_height(packing: Packing) -> float:
        """Height of the bed's top surface, max_i (y_i + D_i/2), in D."""
        return float((packing.pos[:, 1] + 0.5 * packing.diam).max())

    def packing_fraction(self, packing: Packing) -> float:
        """Whole-bed packing fraction: grain area / (L * bed height), dimensionless (below the bulk value,
        since the rough free surface counts)."""
        return float(grain_volume(packing.diam, 2).sum() / (packing.L * self.bed_height(packing)))

    def extras(self, packing: Packing) -> dict:
        return {"bed_height": self.bed_height(packing)}


register(Riverbed)
