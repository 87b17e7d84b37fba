"""2D riverbed (Sec. II, Fig. 1c, App. A2): a sediment bed of N = 5L bidisperse grains, periodic in x, free
top, no-slip floor at y = 0, gravity -m_i g' y_hat and the drag of a linear flow profile
B_i (v0 y_i / H x_hat - v_i). Units: D = m = g' = 1, so forces are in m g' and time in sqrt(D/g').

Dimensionless groups: kappa' = K/(m g') = 1000, Gamma' = (B/m)/sqrt(g'/D) = 5, Sigma' = B v0/(m g'), so
v0 = Sigma' / Gamma' and only v0/H enters the equations (Sigma'_c(H) = Sigma'_c(5) H/5 exactly).
"""

from __future__ import annotations

import numpy as np

from ..description import SystemDescription
from ..laws import has_floor_particles
from ..packing import (
    bidisperse_layer,
    grain_volume,
    initial_meta,
    lattice_layer,
    seed_sequence,
)
from ..placement import place_grains
from ..state import Packing
from . import register
from .shear_plate import drag_per_grain

__all__ = ["Riverbed"]


class Riverbed:
    """The riverbed geometry; its order parameter is delta_ms, the grains' mean x displacement in D.

    ``params`` is any object with the fields of :class:`grainshear.params.RiverbedParams` (L, N, ratio,
    phi0, floor, kappa, Gamma, v0, H, ...): the model layer does not import the parameter sets."""

    name = "riverbed"
    observable = "delta_ms"

    def initial_packing(self, params, seed: int) -> Packing:
        L = params.L
        rng = np.random.default_rng(seed_sequence(seed, 1, 2, L))
        N = params.N
        diam, mass, h = bidisperse_layer(N, N // 2, params.ratio, 2, L, params.phi0, rng)
        frozen = has_floor_particles(params.floor)
        y_lo = 0.5 if frozen else 0.0
        pos = place_grains(params, diam, L, 2, y_lo, y_lo + h, rng)
        floor = lattice_layer(L, 2, 0.0) if frozen else np.zeros((0, 2))
        meta = initial_meta("riverbed", 2, L, seed, params)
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

    def engine_config(self, params, packing: Packing, driven: bool) -> SystemDescription:
        v0 = params.v0 if driven else 0.0
        return SystemDescription(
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
            friction=params.friction,
            kt_ratio=params.kt_ratio,
            rot_drag=params.rot_drag,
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
