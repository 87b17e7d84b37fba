"""Export packings to the files of other tools: extended XYZ (OVITO, ASE), GSD (HOOMD-blue, OVITO) and
legacy VTK (ParaView).

Every format holds all particles (grains, then plate, then floor particles, with a type to tell them apart),
their radii, velocities and contact forces. Units: D = m = p = 1 (lengths in D, forces in p D^(d-1)).

Recorded runs: :func:`record_run` (:mod:`.record`) drives a run writing frames and a log into a run
directory, laid out and read back by :mod:`.runs` (:func:`read_run`, :func:`read_log`). They are loaded on
first use, so that ``import grainshear.io`` does not load the engine.
"""

from __future__ import annotations

import os

from ..atomic import atomic_path
from ..errors import ParameterError
from ..model.state import Packing
from .particles import TYPES, ParticleTable, particle_table

#: Formats and the suffixes that name them.
FORMATS = {"extxyz": (".xyz", ".extxyz"), "gsd": (".gsd",), "vtk": (".vtk",)}

__all__ = [
    "FORMATS",
    "TYPES",
    "ParticleTable",
    "RunFrames",
    "export_packing",
    "export_run",
    "format_from_path",
    "load_packing",
    "particle_table",
    "read_log",
    "read_run",
    "record_run",
]

_LAZY = {"record_run": ".record", "read_run": ".runs", "read_log": ".runs", "RunFrames": ".runs"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def format_from_path(out) -> str:
    """The format a file name's suffix names (.xyz/.extxyz, .gsd, .vtk).

    Raises
    ------
    ParameterError
        For any other suffix.
    """
    ext = os.path.splitext(os.fspath(out))[1].lower()
    for fmt, suffixes in FORMATS.items():
        if ext in suffixes:
            return fmt
    raise ParameterError(
        f"cannot tell the format from {os.fspath(out)!r}: give fmt (one of {sorted(FORMATS)}) "
        "or a file ending in .xyz, .extxyz, .gsd or .vtk"
    )


def load_packing(path) -> Packing:
    """Read a Packing file, turning every failure into a ParameterError that names the file."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ParameterError(f"no such packing file {path!r}")
    with open(path, "rb") as fh:
        if fh.read(4) != b"PK\x03\x04":  # every .npz is a zip archive
            raise ParameterError(f"{path!r} is not a grainshear packing (.npz archive from grainshear run)")
    try:
        return Packing.from_npz(path)
    except Exception as exc:
        raise ParameterError(
            f"cannot read {path!r} as a grainshear packing (.npz from grainshear run): "
            f"{type(exc).__name__}: {exc}"
        ) from exc


def _check_fmt(fmt, out) -> str:
    if fmt is None:
        return format_from_path(out)
    if fmt not in FORMATS:
        raise ParameterError(f"fmt must be one of {sorted(FORMATS)} (got {fmt!r})")
    return fmt


def _info(packing: Packing) -> dict:
    meta = packing.meta
    info = {"L": float(packing.L), "sigma": float(meta.get("sigma", 0.0) or 0.0)}
    for key in ("step", "steps", "frame"):
        if isinstance(meta.get(key), (int, float)) and not isinstance(meta.get(key), bool):
            info[key] = meta[key]
    if meta.get("geometry"):
        info["geometry"] = str(meta["geometry"])
    return info


def _atomic_write(out: str, write) -> str:
    """Call write(tmp) and move the result into place (nothing half-written is left at ``out``)."""
    d = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(d):
        raise ParameterError(f"the directory of {out!r} does not exist")
    with atomic_path(out) as tmp:
        write(tmp)
    return out


def export_packing(path_or_packing, out, fmt: str | None = None) -> str:
    """Write one packing as extended XYZ, GSD or legacy VTK.

    Parameters
    ----------
    path_or_packing : Packing, or the path of a Packing .npz file.
    out : path of the file to write (its directory must exist; an existing file is replaced).
    fmt : "extxyz", "gsd", "vtk", or None to take it from the suffix of ``out``.

    Returns
    -------
    str, the path written.

    Raises
    ------
    ParameterError
        For an unknown format, an unreadable packing file, a missing directory, invalid contact parameters in
        the packing's meta, or (gsd) a missing gsd package; nothing is written then.

    Notes
    -----
    Particles: the N grains, then the plate particles (x wrapped into [0, L)), then the floor particles,
    with radius D_i/2 and type small / large / plate / floor. The force columns are the net contact force on
    each particle and the sum of its contact force magnitudes (p D^(d-1)). extxyz and vtk keep full double
    precision; GSD stores float32 positions in HOOMD's centred box (see :mod:`grainshear.io.gsd_format`).

    Examples
    --------
    >>> export_packing("runs/x/final.npz", "final.xyz", "extxyz")  # doctest: +SKIP
    'final.xyz'
    """
    out = os.fspath(out)
    fmt = _check_fmt(fmt, out)
    packing = path_or_packing if isinstance(path_or_packing, Packing) else load_packing(path_or_packing)
    if fmt == "gsd":
        from .gsd_format import import_gsd_hoomd

        import_gsd_hoomd()  # fail before anything is computed or written
    table = particle_table(packing)
    return _write([table], [packing], out, fmt)


def _write(tables, packings, out, fmt) -> str:
    if fmt == "extxyz":
        from .extxyz import write_extxyz

        return _atomic_write(out, lambda p: write_extxyz(p, tables, [_info(pk) for pk in packings]))
    if fmt == "gsd":
        from .gsd_format import write_gsd

        steps = [int(pk.meta.get("step", pk.meta.get("steps", k)) or 0) for k, pk in enumerate(packings)]
        return _atomic_write(out, lambda p: write_gsd(p, tables, steps))
    from .vtk import write_vtk

    pk = packings[0]
    title = f"grainshear {pk.dim}D L={pk.L:g} N={pk.N} Sigma={float(pk.meta.get('sigma', 0.0) or 0.0):g}"
    return _atomic_write(out, lambda p: write_vtk(p, tables[0], title))


def export_run(run_dir, out, fmt: str | None = None) -> str:
    """Write every frame of a recorded run (see :func:`grainshear.io.record_run`) as one trajectory file.

    Parameters
    ----------
    run_dir : path of a run directory with frames.
    out : path; fmt : "extxyz" or "gsd" (multi-frame formats), or None for the suffix of ``out``.

    Returns
    -------
    str, the path written.

    Raises
    ------
    ParameterError
        For "vtk" (one file per packing: export the frame files one by one), a directory without frames, or
        the reasons of :func:`export_packing`.
    """
    from .runs import read_run

    out = os.fspath(out)
    fmt = _check_fmt(fmt, out)
    if fmt == "vtk":
        raise ParameterError(
            "legacy VTK holds one packing per file: export the frames/frame_*.npz files one by "
            "one, or use extxyz or gsd for a trajectory"
        )
    if fmt == "gsd":
        from .gsd_format import import_gsd_hoomd

        import_gsd_hoomd()
    frames = read_run(run_dir)
    packings = [frames.packing(k) for k in range(len(frames))]
    tables = [particle_table(pk) for pk in packings]
    if len({t.M for t in tables}) != 1:  # cannot happen for one run; guards hand-edited directories
        raise ParameterError("the frames of a trajectory must all have the same particles")
    return _write(tables, packings, out, fmt)
