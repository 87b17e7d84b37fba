"""2D/3D boundary-driven simple shear (Sec. II, App. A1): periodic x (and z), a frozen lattice floor (or a
flat no-slip wall) at y = 0, and a rigid top plate of L^(d-1) small particles driven by
F_ext = (tau x_hat - p y_hat)(L D)^(d-1). Units: D = m = p = 1.
"""

from __future__ import annotations

import numpy as np

from ... import units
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


def plate_strain(x0: float, y0: float, x1: float, y1: float) -> float:
    """The strain of the plate from (x0, y0) to (x1, y1): gamma = (x1 - x0) / ((y0 + y1)/2), dimensionless,
    y measured from the floor particles' centres (y = 0). The one source of gamma: the engine compiles this
    function for its strain cap (:mod:`grainshear.engine.kernels.motion`)."""
    return (x1 - x0) / (0.5 * (y0 + y1))


def drag_per_grain(params, diam: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """(N,) B_i for the damping mode: B, B D_i or B m_i (B = Gamma in these units)."""
    B = units.drag_coefficient(params.Gamma)
    if params.damping == "uniform":
        return np.full(diam.shape, B)
    if params.damping == "diameter":
        return B * diam
    return B * mass


class ShearPlate:
    """The simple-shear geometry. ``gamma_ms`` = plate x displacement / mean plate height."""

    name = "shear"
    observable = "gamma_ms"

    def initial_packing(self, params, seed: int) -> Packing:
        dim, L = params.dim, params.L
        rng = np.random.default_rng(seed_sequence(seed, 0, dim, L))
        N = params.N
        diam, mass, h = bidisperse_layer(N, round(N / 3), params.ratio, dim, L, params.phi0, rng)
        # grains between the floor particles' top (y = 1/2) and the plate particles' bottom
        pos = place_grains(params, diam, L, dim, 0.5, 0.5 + h, rng)
        plate_y = float(pos[:, 1].max() + 0.5 * diam.max()) + 0.5
        plate_offsets = lattice_layer(L, dim, 0.0)
        floor = lattice_layer(L, dim, 0.0) if has_floor_particles(params.floor) else np.zeros((0, dim))
        box = np.zeros(dim)
        box[0] = L
        if dim == 3:
            box[2] = L
        plate_pos = np.zeros(dim)
        plate_pos[1] = plate_y
        meta = initial_meta("shear", dim, L, seed, params)
        return Packing(
            pos=pos,
            vel=np.zeros((N, dim)),
            diam=diam,
            mass=mass,
            box=box,
            plate_pos=plate_pos,
            plate_vel=np.zeros(dim),
            plate_offsets=plate_offsets,
            floor_pos=floor,
            meta=meta,
        )

    def engine_config(self, params, packing: Packing, driven: bool) -> SystemDescription:
        dim, L = packing.dim, int(round(packing.L))
        sigma = params.sigma if driven else 0.0
        ext = np.zeros(dim)
        ext[0] = units.shear_stress(sigma)
        ext[1] = -units.p
        ext *= float(L) ** (dim - 1)
        return SystemDescription(
            K=units.spring_constant(params.kappa),
            law=params.force_law,
            floor=params.floor,
            B_i=drag_per_grain(params, packing.diam, packing.mass),
            dt=units.time_step(params.kappa, params.dt_factor),
            skin=params.skin,
            F_tol=params.F_tol,
            v_tol=params.v_tol_value,
            n_check=params.n_check,
            plate_ext=ext,
            plate_B=units.drag_coefficient(params.Gamma),
            plate_check=params.plate_check,
            friction=params.friction,
            kt_ratio=params.kt_ratio,
            rot_drag=params.rot_drag,
        )

    def caps(self, params):
        """(strain cap applied inside the kernel, cap on the order parameter checked between blocks)."""
        return params.strain_cap, None

    def packing_fraction(self, packing: Packing) -> float:
        return phi_ms(packing)

    def extras(self, packing: Packing) -> dict:
        return {"plate_height": float(packing.plate_pos[1])}

    @staticmethod
    def gamma(x0: float, y0: float, x1: float, y1: float) -> float:
        """gamma = (x1 - x0) / ((y0 + y1)/2), y measured from the floor particles' centres (y = 0)."""
        return plate_strain(x0, y0, x1, y1)

    def measure(self, initial: Packing, final: Packing) -> float:
        return self.gamma(initial.plate_pos[0], initial.plate_pos[1], final.plate_pos[0], final.plate_pos[1])

    def progress_value(self, initial: Packing, sim) -> float:
        return self.gamma(initial.plate_pos[0], initial.plate_pos[1], sim.plate_pos[0], sim.plate_pos[1])


def phi_ms(packing: Packing) -> float:
    """Packing fraction: grain volume / (L^(d-1) h), h = y_plate - 1 (the gap between the surfaces of the
    floor and plate particles), the spec's definition. Dimensionless."""
    dim = packing.dim
    h = packing.plate_pos[1] - 1.0
    return float(grain_volume(packing.diam, dim).sum() / (packing.L ** (dim - 1) * h))
