"""Does the frictional engine gain from grains in cell order? The same packing, as prepared (random order)
and put in the cell order the frictionless engine sorts into, timed back to back under shear.

    python benchmarks/friction_order.py [--json OUT.json]

Cases: 2D L = 20 and 40 (N = 400, 1600), 3D L = 16 tiled from L = 8 (N = 4096); mu = 0.3, Sigma = 0.12.
Each order is timed twice, alternating, as ``engine.py``'s ``friction_case`` times (best thread CPU time of
repeats, after a warm-up); ns per grain-step. The frictional engine keeps its grains' order through a run, so
the cell order of its start is the order it keeps for the few hundred steps timed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys

import numpy as np
from engine import _timed, tiled

from grainshear.engine.friction import FrictionalSimulation
from grainshear.engine.integrate import Simulation
from grainshear.model.geometry import get_geometry
from grainshear.params import ShearParams
from grainshear.protocols import prepare_packing

CASES = ((2, 20, 4000, 1), (2, 40, 1500, 1), (3, 16, 300, 2))


def in_cell_order(packing, config):
    """The packing with its grains in the frictionless engine's cell order (that engine's ``perm``)."""
    o = np.asarray(Simulation(packing, config).perm).copy()
    return dataclasses.replace(
        packing, pos=packing.pos[o], vel=packing.vel[o], diam=packing.diam[o], mass=packing.mass[o],
        image=packing.image[o],
    )  # fmt: skip


def order_case(dim: int, L: int, steps: int, tile: int, mu: float = 0.3, seed: int = 1) -> dict:
    """ns per grain-step of the frictional engine on one packing, unsorted and in cell order, twice each."""
    params = ShearParams(dim=dim, L=L // tile, sigma=0.12, F_tol=1e-4)
    packing = prepare_packing(params, seed).packing
    if tile > 1:
        packing = tiled(packing, tile)
    config = get_geometry("shear").engine_config(params.replace(L=L), packing, driven=True)
    fconfig = dataclasses.replace(config, friction=mu)
    orders = {"unsorted": packing, "cell_order": in_cell_order(packing, config)}
    out: dict = {
        "dim": dim,
        "L": L,
        "N": packing.N,
        "mu": mu,
        "steps": steps,
        "unsorted": [],
        "cell_order": [],
    }
    for _ in range(2):
        for name, pk in orders.items():
            sim = FrictionalSimulation(pk, fconfig)
            sim.run(min(2000, steps), check=False)
            best, _wall = _timed(sim, steps)
            out[name].append(best / (steps * pk.N) * 1e9)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    rows = []
    for case in CASES:
        r = order_case(*case)
        rows.append(r)
        fmt = ", ".join(f"{v:.1f}" for v in r["unsorted"]), ", ".join(f"{v:.1f}" for v in r["cell_order"])
        print(
            f"{r['dim']}D N = {r['N']}: unsorted {fmt[0]}, cell order {fmt[1]} ns per grain-step", flush=True
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"cases": rows, "load": os.getloadavg()[0]}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
