"""Extended XYZ (OVITO, ASE): one line per particle with the columns OVITO maps to its standard properties.

Columns: ``id:I:1`` (Particle Identifier, from 1), ``type:I:1`` (Particle Type, 1 small, 2 large, 3 plate,
4 floor), ``pos:R:3``, ``radius:R:1``, ``velo:R:3``, ``force:R:3`` (net contact force), ``force_sum:R:1``,
``n_neighb:I:1`` (OVITO's Coordination: contacts), ``rattler:I:1``. The comment line carries ``Lattice``,
``Origin``, ``pbc`` and the packing's dim, L, Sigma, step. No species column: ASE would read it as chemical
symbols, and OVITO takes the particle type from ``type`` (the ``types`` key names them).
"""

from __future__ import annotations

import numpy as np

from .particles import TYPES, ParticleTable

PROPERTIES = "id:I:1:type:I:1:pos:R:3:radius:R:1:velo:R:3:force:R:3:force_sum:R:1:n_neighb:I:1:rattler:I:1"


def _fmt(v: float) -> str:
    return repr(float(v))


def extxyz_text(table: ParticleTable, info: dict | None = None) -> str:
    """The extended XYZ text of one frame.

    Parameters
    ----------
    table : ParticleTable.
    info : dict or None, extra key=value pairs for the comment line (numbers or strings without quotes).

    Returns
    -------
    str, ending in a newline.
    """
    bx, by, bz = table.box
    ox, oy, oz = table.origin
    lattice = f"{_fmt(bx)} 0 0 0 {_fmt(by)} 0 0 0 {_fmt(bz)}"
    pbc = " ".join("T" if p else "F" for p in table.pbc)
    types = " ".join(f"{k + 1}:{t}" for k, t in enumerate(TYPES))
    head = [
        f'Lattice="{lattice}"',
        f'Origin="{_fmt(ox)} {_fmt(oy)} {_fmt(oz)}"',
        f"Properties={PROPERTIES}",
        f'pbc="{pbc}"',
        f'types="{types}"',
        f"dim={table.dim}",
    ]
    for k, v in (info or {}).items():
        head.append(f"{k}={v}" if isinstance(v, (int, float, np.integer, np.floating)) else f'{k}="{v}"')
    lines = [str(table.M), " ".join(head)]
    for m in range(table.M):
        x, y, z = table.pos[m]
        vx, vy, vz = table.vel[m]
        fx, fy, fz = table.force[m]
        lines.append(
            f"{m + 1} {table.type_id[m] + 1} {_fmt(x)} {_fmt(y)} {_fmt(z)} {_fmt(table.radius[m])} "
            f"{_fmt(vx)} {_fmt(vy)} {_fmt(vz)} {_fmt(fx)} {_fmt(fy)} {_fmt(fz)} "
            f"{_fmt(table.force_sum[m])} {table.n_contacts[m]} {table.rattler[m]}"
        )
    return "\n".join(lines) + "\n"


def write_extxyz(path, tables, infos=None) -> None:
    """Write one or more frames (a trajectory: frames back to back) to ``path``."""
    infos = infos or [None] * len(tables)
    with open(path, "w") as fh:
        fh.writelines(extxyz_text(t, info) for t, info in zip(tables, infos))
