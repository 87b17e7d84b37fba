"""``grainshear measure``: the microstructure of one packing file (Sec. III B).

    grainshear measure runs/x/final.npz            # one "name = value" line per column
    grainshear measure runs/x/final.npz --json     # one JSON object (nan written as null)

The columns are those of :func:`grainshear.measure.measure_packing`: phi_ms, z (with and without rattlers),
the stress (Eq. 8) and fabric (Eq. 9) tensors, lambda, rho, Sigma_i and theta'.
"""

from __future__ import annotations

import json
import math
import os
import sys

from ..errors import ParameterError
from .args import add_json_flag

#: the line of ``grainshear --help`` that names ``grainshear measure``
SUMMARY = "packing fraction, contacts, stress and fabric tensors of a packing"


def add_arguments(p) -> None:
    p.add_argument(
        "packing",
        metavar="PACKING.npz",
        help="a packing written by 'grainshear run' (or the LAMMPS cross-check's layout)",
    )
    add_json_flag(p, "print one JSON object")
    p.add_argument(
        "--min-force",
        type=float,
        default=0.0,
        metavar="F",
        help="count only contacts carrying more than F (p D^(d-1)); e.g. 1e-6 = 100 F_tol leaves out "
        "the contacts of a few F_tol that depend on how the relaxation ended (default 0)",
    )


def load_packing(path: str):
    """Read a packing file, turning every way it can be unreadable into a ParameterError (exit 2)."""
    from ..io import load_packing as read_packing

    if os.path.isdir(path):
        raise ParameterError(
            f"PACKING.npz {path!r} is a directory; give a packing file (.npz from grainshear run)"
        )
    try:
        return read_packing(path)  # checks that it is an .npz archive before numpy reads it
    except ParameterError as exc:
        raise ParameterError(f"PACKING.npz: {exc}") from None


def run(args) -> int:
    from ..measure import measure_packing

    packing = load_packing(args.packing)
    if packing.N == 0:
        raise ParameterError(f"PACKING.npz {args.packing!r} holds no grains")
    if not (math.isfinite(args.min_force) and args.min_force >= 0.0):
        raise ParameterError(f"--min-force must be a finite number >= 0 (got {args.min_force!r})")
    values = measure_packing(packing, min_force=args.min_force)
    if args.json:
        clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in values.items()}
        print(json.dumps(clean, allow_nan=False))
    else:
        width = max(map(len, values))
        for k, v in values.items():
            sys.stdout.write(f"{k:<{width}} = {v:.10g}\n")
    return 0
