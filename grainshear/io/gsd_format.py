"""GSD (HOOMD-blue's format; OVITO reads it): positions, diameters, type ids and names, velocities, and
the contact forces as per-particle log quantities.

HOOMD's box is centred on the origin, so positions are shifted by -(origin + box/2); that vector's negative
is stored as the log quantity ``grainshear/offset``: GSD position + offset = grainshear's position. 2D packings are written
with dimensions = 2, Lz = 0 and z = 0. Positions are float32, as GSD stores them.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from .particles import TYPES, ParticleTable


def import_gsd_hoomd():
    """The ``gsd.hoomd`` module, or ParameterError naming the optional dependency when gsd is not installed."""
    try:
        import gsd.hoomd
    except ImportError as exc:  # gsd is an optional dependency
        raise ParameterError(
            "writing GSD needs the gsd package: pip install gsd (or pip install "
            "'grainshear[io]'); extxyz and vtk need nothing extra"
        ) from exc
    return gsd.hoomd


def gsd_offset(table: ParticleTable) -> np.ndarray:
    """(3,) GSD position + this = grainshear position: the cell's lower corner plus half its edges (z: 0 in
    2D, where HOOMD wants z = 0), in D."""
    half = 0.5 * table.box
    if table.dim == 2:
        half[2] = 0.0
    return table.origin + half


def write_gsd(path, tables, steps=None) -> None:
    """Write one or more frames to a new GSD file at ``path``.

    Raises
    ------
    ParameterError
        If the gsd package is not installed (checked before the file is created).
    """
    hoomd = import_gsd_hoomd()
    steps = steps or list(range(len(tables)))
    with hoomd.open(name=path, mode="w") as traj:
        for t, step in zip(tables, steps):
            f = hoomd.Frame()
            f.configuration.step = int(step)
            f.configuration.dimensions = t.dim
            Lz = t.box[2] if t.dim == 3 else 0.0
            f.configuration.box = [float(t.box[0]), float(t.box[1]), float(Lz), 0.0, 0.0, 0.0]
            offset = gsd_offset(t)
            f.particles.N = t.M
            f.particles.types = list(TYPES)
            f.particles.typeid = t.type_id.astype(np.uint32)
            f.particles.position = (t.pos - offset[None, :]).astype(np.float32)
            f.particles.diameter = (2.0 * t.radius).astype(np.float32)
            f.particles.velocity = t.vel.astype(np.float32)
            f.log["particles/net_force"] = t.force.astype(np.float64)
            f.log["particles/force_sum"] = t.force_sum.astype(np.float64)
            f.log["particles/n_contacts"] = t.n_contacts.astype(np.int64)
            f.log["particles/rattler"] = t.rattler.astype(np.int64)
            f.log["grainshear/offset"] = offset.astype(np.float64)
            traj.append(f)
