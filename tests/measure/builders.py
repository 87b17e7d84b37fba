"""Hand-built packings with exact answers (crystals) and the path of the cross-check packings."""

import os

import numpy as np

from grainshear.model.state import Packing

CROSSCHECK = os.path.join(os.path.dirname(__file__), "..", "data", "lammps-crosscheck")

#: diameter of the crystals' grains: 0.1 % larger than the lattice spacing 1, so that nearest neighbours
#: overlap (r = 1 < D) and second neighbours (r >= sqrt(2)) do not; K (D - 1) = 1000 * 0.001 = 1 = p.
CRYSTAL_D = 1.001


def packing_from_arrays(pos, diam, L, plate_pos, plate_offsets, floor_pos, meta=None):
    pos = np.asarray(pos, float)
    N, dim = pos.shape
    box = np.zeros(dim)
    box[0] = L
    if dim == 3:
        box[2] = L
    diam = np.broadcast_to(np.asarray(diam, float), (N,)).copy()
    return Packing(
        pos=pos,
        vel=np.zeros((N, dim)),
        diam=diam,
        mass=diam**dim,
        box=box,
        plate_pos=np.asarray(plate_pos, float),
        plate_vel=np.zeros(dim),
        plate_offsets=np.asarray(plate_offsets, float),
        floor_pos=np.asarray(floor_pos, float),
        meta={
            "geometry": "shear",
            "params": {"kappa": 1000.0, "force_law": "inverse", "floor": "frozen_lattice"},
        }
        if meta is None
        else meta,
    )


def lattice_layer(L, dim, y):
    s = np.arange(L) + 0.5
    if dim == 2:
        return np.column_stack([s, np.full(L, float(y))])
    gx, gz = np.meshgrid(s, s, indexing="ij")
    return np.column_stack([gx.ravel(), np.full(L * L, float(y)), gz.ravel()])


def square_crystal(L, n_rows, dim=2):
    """Square (2D) or simple cubic (3D) crystal of spacing 1 stacked on the floor lattice: rows at
    y = 1 .. n_rows above floor particles at y = 0, plate particles at y = n_rows + 1, all in register."""
    layers = [lattice_layer(L, dim, y) for y in range(1, n_rows + 1)]
    pos = np.concatenate(layers)
    plate_y = n_rows + 1.0
    plate_pos = np.zeros(dim)
    plate_pos[1] = plate_y
    return packing_from_arrays(
        pos, CRYSTAL_D, L, plate_pos, lattice_layer(L, dim, 0.0), lattice_layer(L, dim, 0.0)
    )


def hexagonal_crystal(L, n_rows):
    """Triangular crystal of spacing 1 (L grains per row, rows sqrt(3)/2 apart, alternate rows shifted by
    1/2), placed so that the gap h = y_plate - 1 is exactly n_rows sqrt(3)/2 (each row owns one strip of
    height sqrt(3)/2). n_rows must be even."""
    b = np.sqrt(3.0) / 2.0
    y0 = 0.5 + 0.5 * b
    pos = []
    for r in range(n_rows):
        x = np.arange(L) + 0.5 * (r % 2) + 0.25
        pos.append(np.column_stack([x, np.full(L, y0 + r * b)]))
    pos = np.concatenate(pos)
    plate_y = 1.0 + n_rows * b
    # with n_rows even, the bottom (top) row sits 1/4 off the floor (plate) lattice sites in x and
    # 1/2 + sqrt(3)/4 from them in y: each of its grains touches exactly one wall particle (r = 0.966 < 1.0005)
    return packing_from_arrays(
        pos, CRYSTAL_D, L, [0.0, plate_y], lattice_layer(L, 2, 0.0), lattice_layer(L, 2, 0.0)
    )
