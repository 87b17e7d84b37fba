"""Legacy ASCII VTK (ParaView, VisIt): an unstructured grid of one vertex cell per particle, with its radius
as point data. (An unstructured grid of vertices rather than POLYDATA: the same picture in ParaView, and
readable by meshio and other VTK readers that lack POLYDATA.)

Point data: ``radius`` (D), ``type`` (0 small, 1 large, 2 plate, 3 floor), ``force`` (net contact force,
vector), ``force_sum``, ``n_contacts``, ``rattler``, ``velocity``. In ParaView, a Glyph filter with a
sphere source, scale array ``radius`` and scale factor 2 draws the grains to scale.
"""

from __future__ import annotations

from .particles import ParticleTable


def _f(v) -> str:
    return repr(float(v))


def vtk_text(table: ParticleTable, title: str = "grainshear packing") -> str:
    """The legacy VTK text of one packing."""
    M = table.M
    out = [
        "# vtk DataFile Version 3.0",
        title.replace("\n", " ")[:255],
        "ASCII",
        "DATASET UNSTRUCTURED_GRID",
        f"POINTS {M} double",
    ]
    out += [f"{_f(x)} {_f(y)} {_f(z)}" for x, y, z in table.pos]
    out.append(f"CELLS {M} {2 * M}")
    out += [f"1 {m}" for m in range(M)]
    out.append(f"CELL_TYPES {M}")
    out += ["1"] * M  # VTK_VERTEX
    out.append(f"POINT_DATA {M}")

    def scalars(name, values, kind):
        out.append(f"SCALARS {name} {kind} 1")
        out.append("LOOKUP_TABLE default")
        out.extend(_f(v) if kind == "double" else str(int(v)) for v in values)

    def vectors(name, values):
        out.append(f"VECTORS {name} double")
        out.extend(f"{_f(a)} {_f(b)} {_f(c)}" for a, b, c in values)

    scalars("radius", table.radius, "double")
    scalars("type", table.type_id, "int")
    scalars("force_sum", table.force_sum, "double")
    scalars("n_contacts", table.n_contacts, "int")
    scalars("rattler", table.rattler, "int")
    vectors("force", table.force)
    vectors("velocity", table.vel)
    return "\n".join(out) + "\n"


def write_vtk(path, table: ParticleTable, title: str = "grainshear packing") -> None:
    """Write one packing to ``path`` (legacy VTK, ASCII)."""
    with open(path, "w") as fh:
        fh.write(vtk_text(table, title))
