"""One table of every particle of a packing (grains, plate, floor) with the columns the file formats write.

Rows: the N grains in their order, then the plate particles, then the floor particles (diameter 1 each).
Positions have x (and z) wrapped into [0, L); 2D packings get z = 0. Units: D = m = p = 1, so lengths in D,
forces in p D^(d-1), velocities in sqrt(p D / m) (2D: sqrt(p/m) D^0; see :mod:`grainshear.units`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..measure.contacts import Contacts, find_contacts, net_contact_forces
from ..measure.coordination import find_rattlers

#: Type names, in the order of the type ids (0-based here; extended XYZ writes id + 1, as OVITO counts).
TYPES = ("small", "large", "plate", "floor")


@dataclass(frozen=True)
class ParticleTable:
    """Every particle of one packing, as columns.

    Attributes
    ----------
    pos : (M, 3) float64, centres in D (z = 0 in 2D).
    radius : (M,) float64, in D.
    type_id : (M,) int64, index into :data:`TYPES`.
    vel : (M, 3) float64, velocities (floor particles: 0; plate particles: the plate's).
    force : (M, 3) float64, net contact force on the particle, p D^(d-1): on a grain the sum over its
        contacts (below F_tol at an MS packing), on a plate or floor particle the force the grains exert on it.
    force_sum : (M,) float64, sum of the contact force magnitudes on the particle, p D^(d-1) (the quantity
        to colour force chains by).
    n_contacts : (M,) int64, contacts of the particle (grain-grain plus grain-wall).
    rattler : (M,) int64, 1 for rattlers (fewer than d + 1 contacts, removed iteratively), else 0.
    box : (3,) float64, edges of the cell: L, the y extent of the particles (bottom of the floor to the top
        of the plate), and L in 3D (1 in 2D, a unit-thick cell).
    origin : (3,) float64, the cell's lower corner: (0, y_min, 0).
    dim : int; pbc : (3,) bool, periodic axes (x, and z in 3D).
    """

    pos: np.ndarray
    radius: np.ndarray
    type_id: np.ndarray
    vel: np.ndarray
    force: np.ndarray
    force_sum: np.ndarray
    n_contacts: np.ndarray
    rattler: np.ndarray
    box: np.ndarray
    origin: np.ndarray
    dim: int
    pbc: np.ndarray

    @property
    def M(self) -> int:
        return int(self.pos.shape[0])


def _to3(a: np.ndarray) -> np.ndarray:
    out = np.zeros((a.shape[0], 3))
    out[:, : a.shape[1]] = a
    return out


def particle_table(packing, contacts: Contacts | None = None) -> ParticleTable:
    """Build the :class:`ParticleTable` of a packing (contacts found here unless given).

    Parameters
    ----------
    packing : Packing.
    contacts : Contacts or None.

    Returns
    -------
    ParticleTable.
    """
    c = find_contacts(packing) if contacts is None else contacts
    N, dim, L = packing.N, packing.dim, packing.L
    plate = packing.plate_particles
    floor = packing.floor_pos
    n_p, n_f = plate.shape[0], floor.shape[0]
    M = N + n_p + n_f
    pos = np.concatenate([packing.pos, plate, floor]).astype(float)
    for k in range(0, dim, 2):
        x = np.mod(pos[:, k], L)
        x[x >= L] -= L
        pos[:, k] = x
    pos = _to3(pos)
    diam = np.concatenate([packing.diam, np.ones(n_p + n_f)])
    large = packing.diam > packing.diam.min() * (1.0 + 1e-6) if N else np.zeros(0, bool)
    type_id = np.concatenate([large.astype(np.int64), np.full(n_p, 2), np.full(n_f, 3)]).astype(np.int64)
    vel = np.concatenate([packing.vel, np.tile(packing.plate_vel, (n_p, 1)), np.zeros((n_f, dim))])

    force = np.zeros((M, dim))
    force[:N] = net_contact_forces(c)
    fsum = np.zeros(M)
    ncon = np.zeros(M, dtype=np.int64)
    g = c.grain
    mag = np.sqrt((g.force**2).sum(axis=1))
    fsum[:N] += np.bincount(g.i, mag, N) + np.bincount(g.j, mag, N)
    ncon[:N] += np.bincount(g.i, minlength=N) + np.bincount(g.j, minlength=N)
    for grp, offset in ((c.plate, N), (c.floor, N + n_p)):
        if grp.n == 0:
            continue
        mag = np.sqrt((grp.force**2).sum(axis=1))
        fsum[:N] += np.bincount(grp.i, mag, N)
        ncon[:N] += np.bincount(grp.i, minlength=N)
        wall = grp.j >= 0  # the flat wall (j = -1) has no particle
        if wall.any():
            jj = offset + grp.j[wall]
            for k in range(dim):
                force[:, k] -= np.bincount(jj, grp.force[wall, k], M)
            fsum += np.bincount(jj, mag[wall], M)
            ncon += np.bincount(jj, minlength=M)
    rattler = np.zeros(M, dtype=np.int64)
    rattler[:N] = find_rattlers(c).astype(np.int64)

    r = 0.5 * diam
    y_min = float((pos[:, 1] - r).min()) if M else 0.0
    y_max = float((pos[:, 1] + r).max()) if M else 1.0
    box = np.array([L, y_max - y_min, L if dim == 3 else 1.0])
    origin = np.array([0.0, y_min, 0.0])
    pbc = np.array([True, False, dim == 3])
    return ParticleTable(
        pos=pos,
        radius=r,
        type_id=type_id,
        vel=_to3(vel),
        force=_to3(force),
        force_sum=fsum,
        n_contacts=ncon,
        rattler=rattler,
        box=box,
        origin=origin,
        dim=dim,
        pbc=pbc,
    )
