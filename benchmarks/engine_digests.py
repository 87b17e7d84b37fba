"""Bit-for-bit digests of the engine: fixed-seed runs whose outputs must not change under a refactoring.

    python benchmarks/engine_digests.py [--json OUT.json] [--check REF.json]

Cases (small, a few CPU seconds each once numba has compiled): 2D and 3D simple shear (spec settings), the
riverbed, frictional grains (2D frozen lattice, 2D flat floor, 3D), the FIRE finish and the fast settings.
Each is prepared and driven at one Sigma with ``run_once``; the digest is gamma_ms (or delta_ms) as a hex
float, the step counts, and a SHA-256 of the final positions, velocities and plate state. ``--check`` compares
with a JSON written before and exits 1 on any difference (listing the cases that differ).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time

import numpy as np

from grainshear.errors import ParameterError, SimulationError
from grainshear.params import RiverbedParams, ShearParams, fast_settings
from grainshear.protocols import run_once


def cases() -> dict:
    """name -> (params, seed): the fixed-seed runs."""
    s2 = dict(dim=2, L=6, sigma=0.12)
    return {
        "shear2d": (ShearParams(**s2), 3),
        "shear3d": (ShearParams(dim=3, L=3, sigma=0.10), 2),
        "riverbed": (RiverbedParams(L=8, sigma=0.5, max_steps_shear=30_000), 1),
        "fire2d": (ShearParams(**s2, finish="fire"), 3),
        "fast2d": (ShearParams(**s2, **fast_settings("shear", 2)), 4),
        "fast3d": (ShearParams(dim=3, L=3, sigma=0.10, **fast_settings("shear", 3)), 2),
        # the fast settings' own (biased) preparation: fast2d's digest before --fast kept the spec's preparation
        "fastprep2d": (ShearParams(**s2, **fast_settings("shear", 2, preparation="fast")), 4),
        "friction2d": (ShearParams(**s2, friction=0.5), 3),
        "friction2d_flat": (ShearParams(**s2, friction=0.3, floor="flat_noslip"), 5),
        "friction3d": (ShearParams(dim=3, L=3, sigma=0.10, friction=0.5), 2),
        "riverbed_friction": (RiverbedParams(L=8, sigma=0.5, friction=0.5, max_steps_shear=30_000), 1),
    }


def digest(result) -> dict:
    h = hashlib.sha256()
    f = result.final
    for a in (f.pos, f.vel, f.plate_pos, f.plate_vel, f.image):
        h.update(np.ascontiguousarray(a).tobytes())
    for a in (getattr(f, "omega", None), getattr(f, "theta", None)):
        if a is not None:
            h.update(np.ascontiguousarray(a).tobytes())
    return {
        "value": float(result.value).hex(),
        "steps": int(result.steps),
        "prepare_steps": int(result.prepare_steps),
        "status": str(result.status),
        "state_sha256": h.hexdigest(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--check")
    ap.add_argument("--only", nargs="*")
    args = ap.parse_args(argv)
    out = {}
    for name, (params, seed) in cases().items():
        if args.only and name not in args.only:
            continue
        t = time.process_time()
        try:
            out[name] = digest(run_once(params, seed))
        except (ParameterError, SimulationError) as exc:  # a case the engine refuses is part of its digest
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
        out[name]["cpu_s"] = round(time.process_time() - t, 2)
        print(name, json.dumps(out[name]), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    if args.check:
        with open(args.check) as fh:
            ref = json.load(fh)
        bad = [
            n
            for n in out
            if {k: v for k, v in out[n].items() if k != "cpu_s"}
            != {k: v for k, v in ref.get(n, {}).items() if k != "cpu_s"}
        ]
        print("DIFFER:" if bad else "all cases bit-identical", *bad)
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
