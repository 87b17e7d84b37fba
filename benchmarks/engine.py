"""Engine speed: ns per grain-step on jammed packings under shear, and the cost of one gamma_ms sample.

    python benchmarks/engine.py [--json OUT.json] [--quick] [--no-lammps]
    python benchmarks/engine.py --json benchmarks/engine-friction.json    # all of it, frictional cases last
    python benchmarks/engine.py --friction-only --json OUT.json           # the frictional cases alone

The full run ends with the frictional cases (``friction_cases``: mu = 0.3 beside mu = 0 on the same packing,
at 2D N = 100, 400, 1600 and 3D N = 512, 4096), so that one JSON holds both engines and LAMMPS; ``--friction-only``
times those alone.

Cases: 2D N = 100, 196, 400, 1600 (L = 10, 14, 20, 40), 3D N = 512, 4096 (L = 8, 16), and the riverbed at
N = 200, 1600 (L = 40, 320), compared with simple shear at about the same N. Each packing is prepared by
uniaxial compression with a loose force tolerance (1e-4: a jammed packing, much cheaper to make than a full MS
one; 3D N = 4096 is 8 tiled copies of an N = 512 packing), then sheared at Sigma = 0.12 for a fixed number of steps with the MS test switched off; the time of
those steps over (N * steps) is the figure (CPU time of the thread, best of 9). Single thread (numba kernels are serial). Then gamma_ms samples
at (2D, L = 10, Sigma = 0.12): median steps and seconds over several seeds, for the preparation and the
driven stage separately, with the spec's settings and with ``fast_settings`` (FIRE finish, phi0
0.45; benchmarks/steps.py compares the two run by run on 50 seeds at L = 10 and 20).

LAMMPS on the same states (``benchmarks/lammps_side.py``), when the optional ``lammps`` wheel is installed
(``pip install lammps mpich`` into this environment; this script installs nothing): each simple-shear packing
above, exactly as grainshear gets it, is loaded into LAMMPS with the same model (tabulated contact law, drag,
rigid plate by fix aveforce, frozen floor), checked against grainshear (step-0 forces, and positions after 100
steps with LAMMPS integrating the spec's scheme step by step), then timed over the same warm-up and steps with
``fix viscous`` (explicit drag), one MPI rank, one thread, the same clock (thread CPU time, best of 9).
Without the wheel (or with ``--no-lammps``) the JSON records ``"lammps": null`` and the reason. The riverbed
has no LAMMPS counterpart here (its no-slip flat floor is not a stock LAMMPS wall).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

from grainshear import __version__
from grainshear.engine.integrate import Simulation
from grainshear.model.geometry import get_geometry
from grainshear.model.packing import lattice_layer
from grainshear.model.state import Packing
from grainshear.params import RiverbedParams, ShearParams, fast_settings
from grainshear.protocols import prepare_packing, shear_to_ms

try:  # run as a script (benchmarks/ on sys.path) or imported as benchmarks.engine
    import lammps_side
except ImportError:  # pragma: no cover
    from benchmarks import lammps_side

#: the LAMMPS-grainshear checks must pass these before a LAMMPS figure is trusted: step-0 forces (absolute, in
#: p D^(d-1)) and positions after the check steps with the spec's drag (relative to the largest displacement)
CHECK_FORCE_ABS = 1e-10
CHECK_POS_REL = 1e-9
CHECK_STEPS = 100


def machine() -> dict:
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        # the machine's load when the results are written (1, 5 and 15 minutes): other processes share
        # the cores, and the CPU-time figures above are the best of 9 under that load
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def _timed(sim, steps: int, repeats: int = 9) -> tuple[float, float]:
    """(best CPU seconds of this thread, wall seconds of that repeat) for ``steps`` steps.

    CPU time of the thread, not wall time, is the cost of a step: on a shared machine the wall clock also
    counts the time the scheduler gives to other processes.
    """
    best, wall = np.inf, np.inf
    for _ in range(repeats):
        t, w = time.thread_time(), time.perf_counter()
        sim.run(steps, check=False)
        t, w = time.thread_time() - t, time.perf_counter() - w
        if t < best:
            best, wall = t, w
    return best, wall


def tiled(packing: Packing, n: int) -> Packing:
    """Tile a packing n times along x (and z) and n times along y: a dense packing of edge n L.

    The copies stacked in y lose their floor and plate (the plate goes on top). Seams are ~1 D loose, which
    does not matter for the cost of a step, and the compression that would make such a packing from a dilute
    start takes minutes at N = 4096 in 3D.
    """
    dim, L = packing.dim, packing.L
    shifts = []
    h = packing.plate_pos[1]  # stacking period: the removed plate and floor layers leave a gap of ~1 D
    for iy in range(n):
        for ix in range(n):
            for iz in range(n if dim == 3 else 1):
                s = np.zeros(dim)
                s[0], s[1] = ix * L, iy * h
                if dim == 3:
                    s[2] = iz * L
                shifts.append(s)
    pos = np.vstack([packing.pos + s for s in shifts])
    rep = len(shifts)
    big = int(round(n * L))
    params = ShearParams(dim=dim, L=big)
    floor = lattice_layer(big, dim, 0.0)
    out = Packing(
        pos=pos,
        vel=np.zeros_like(pos),
        diam=np.tile(packing.diam, rep),
        mass=np.tile(packing.mass, rep),
        box=packing.box * n,
        plate_pos=np.zeros(dim),
        plate_vel=np.zeros(dim),
        plate_offsets=lattice_layer(big, dim, 0.0),
        floor_pos=floor,
        meta={"geometry": "shear", "params": params.to_dict()},
    )
    out.plate_pos[1] = packing.plate_pos[1] + (n - 1) * h
    return out


def engine_case(dim: int, L: int, steps: int, seed: int = 1, tile: int = 1, lammps: bool = False) -> dict:
    params = ShearParams(dim=dim, L=L // tile, sigma=0.12, F_tol=1e-4)
    prep = prepare_packing(params, seed)
    packing = prep.packing if tile == 1 else tiled(prep.packing, tile)
    params = params.replace(L=L)
    config = get_geometry("shear").engine_config(params, packing, driven=True)
    sim = Simulation(packing, config)
    warmup = min(2000, steps)
    sim.run(warmup, check=False)  # warm-up (and numba load)
    best, wall = _timed(sim, steps)
    N = packing.N
    out = {
        "name": f"{dim}D N={N} (L={L}) under shear",
        "dim": dim,
        "N": N,
        "L": L,
        "ns_per_grain_step": best / (steps * N) * 1e9,
        "steps": steps,
        "seconds": wall,
        "rebuilds_per_1000_steps": 1000 * sim.rebuilds / (steps * 4 + warmup),
    }
    if lammps:
        out.update(lammps_figures(packing, config, steps, warmup, out["ns_per_grain_step"]))
    return out


def friction_case(dim: int, L: int, steps: int, mu: float = 0.3, seed: int = 1, tile: int = 1) -> dict:
    """The frictional engine beside the frictionless one on the same jammed packing under shear, timed back
    to back (friction mu, the default k_t/k_n and rotational drag; the packing prepared without friction;
    ``tile`` as :func:`engine_case`'s)."""
    import dataclasses

    from grainshear.engine.friction import FrictionalSimulation

    params = ShearParams(dim=dim, L=L // tile, sigma=0.12, F_tol=1e-4)
    packing = prepare_packing(params, seed).packing
    if tile > 1:
        packing = tiled(packing, tile)
    params = params.replace(L=L)
    config = get_geometry("shear").engine_config(params, packing, driven=True)
    out = {"name": f"{dim}D N={packing.N} (L={L}) under shear, mu = {mu}", "dim": dim, "N": packing.N, "L": L,
           "mu": mu, "steps": steps}  # fmt: skip
    for key, sim in (
        ("frictionless", Simulation(packing, config)),
        ("frictional", FrictionalSimulation(packing, dataclasses.replace(config, friction=mu))),
    ):
        sim.run(min(2000, steps), check=False)  # warm-up (and numba load)
        best, _wall = _timed(sim, steps)
        out[f"{key}_ns_per_grain_step"] = best / (steps * packing.N) * 1e9
    out["ratio"] = out["frictional_ns_per_grain_step"] / out["frictionless_ns_per_grain_step"]
    return out


def lammps_figures(packing, config, steps: int, warmup: int, ns_grainshear: float) -> dict:
    """LAMMPS on the same packing and model: the cross-check, then ns per grain-step timed as grainshear's."""
    check = lammps_side.crosscheck(packing, config, CHECK_STEPS)
    spec, pert = check["spec"], check["perturbed"]
    ok = bool(
        max(
            spec["force_max_abs_diff"],
            spec["plate_force_abs_diff"],
            pert["force_max_abs_diff"],
            pert["plate_force_abs_diff"],
        )
        < CHECK_FORCE_ABS
        and spec["pos_rel_diff"] < CHECK_POS_REL
        and spec["plate_y_rel_diff"] < CHECK_POS_REL
        and spec["plate_x_rel_diff"] < CHECK_POS_REL
    )
    if not ok:
        print(f"  WARNING: LAMMPS and grainshear disagree on this state: {json.dumps(check)}", flush=True)
    t = lammps_side.lammps_case(packing, config, steps, warmup)
    ns = t["ns_per_grain_step"]
    return {
        "lammps_ns_per_grain_step": ns,
        "lammps_steps": t["steps"],
        "lammps_seconds": t["seconds"],
        "lammps_over_grainshear": ns / ns_grainshear,
        "lammps_check_ok": ok,
        "lammps_check": check,
    }


def riverbed_case(L: int, steps: int, seed: int = 1) -> dict:
    """ns per grain-step of a sedimented bed (N = 5L) under flow at Sigma' = 0.35, as engine_case does."""
    params = RiverbedParams(L=L, sigma=0.35, F_tol=1e-4)
    packing = prepare_packing(params, seed).packing
    sim = Simulation(packing, get_geometry("riverbed").engine_config(params, packing, driven=True))
    sim.run(min(2000, steps), check=False)
    best, wall = _timed(sim, steps)
    N = packing.N
    return {
        "name": f"riverbed N={N} (L={L}) under flow",
        "dim": 2,
        "N": N,
        "L": L,
        "geometry": "riverbed",
        "ns_per_grain_step": best / (steps * N) * 1e9,
        "steps": steps,
        "seconds": wall,
    }


def sample_case(dim: int, L: int, sigma: float, seeds, fast: bool = False) -> dict:
    """Median steps and seconds of the preparation and the driven stage over ``seeds``, plainly (the spec)
    or with :func:`grainshear.params.fast_settings` (``fast``). benchmarks/steps.py compares the two run by
    run on 50 seeds."""
    prep_steps, prep_s, steps, secs, statuses = [], [], [], [], []
    params = ShearParams(dim=dim, L=L, sigma=sigma, **(fast_settings("shear", dim) if fast else {}))
    for seed in seeds:
        prep = prepare_packing(params, seed)
        res = shear_to_ms(prep.packing, params, seed=seed)
        prep_steps.append(prep.steps)
        prep_s.append(prep.wall_seconds)
        steps.append(res.steps)
        secs.append(res.wall_seconds)
        statuses.append(res.status)
    return {
        "name": f"gamma_ms sample {dim}D L={L} Sigma={sigma}" + (" fast" if fast else ""),
        "dim": dim,
        "settings": fast_settings("shear", dim) if fast else "spec",
        "N": L**dim,
        "L": L,
        "sigma": sigma,
        "seeds": len(seeds),
        "steps": statistics.median(steps),
        "seconds": statistics.median(secs),
        "prepare_steps": statistics.median(prep_steps),
        "prepare_seconds": statistics.median(prep_s),
        "censored": sum(s != "ms" for s in statuses),
    }


def lammps_setup() -> dict:
    return {
        "version": lammps_side.version(),
        "module": "benchmarks/lammps_side.py",
        "pair_style": f"table spline {lammps_side.NTABLE}, K (D_ij/r - 1) for r < D_ij, one table per"
        " type pair",
        "neighbor": "0.2 bin, neigh_modify delay 0 every 1 check yes, plate/floor pairs excluded",
        "fixes": "nve + viscous B (grains, plate), aveforce F_ext/n_plate (plate), floor unintegrated"
        " (+ enforce2d in 2D)",
        "drag": "fix viscous: explicit (lags dt/2 in one half kick); grainshear: half explicit, half"
        " implicit",
        "timer": "time.thread_time() around `run N pre no post no`, best of 9, after the same warm-up",
        "ranks": 1,
        "threads": 1,
        "check": {"steps": CHECK_STEPS, "force_abs_tol": CHECK_FORCE_ABS, "pos_rel_tol": CHECK_POS_REL},
    }


def _line(c: dict) -> str:
    s = (
        f"{c['name']:<34s} {c['ns_per_grain_step']:7.1f} ns/grain-step  ({c['steps']} steps, "
        f"{c['seconds']:.2f} s)"
    )
    if c.get("lammps_ns_per_grain_step") is not None:
        s += (
            f"  LAMMPS {c['lammps_ns_per_grain_step']:7.1f} ns/grain-step"
            f" (x{c['lammps_over_grainshear']:.2f}; check {'ok' if c['lammps_check_ok'] else 'FAILED'})"
        )
    return s


def friction_cases(quick: bool) -> list[dict]:
    """The frictional engine beside the frictionless one (:func:`friction_case`) at 2D N = 100, 400, 1600 and
    3D N = 512, 4096 (tiled), each pair timed back to back on the same packing; printed as they come."""
    fcases = []
    friction_case(2, 10, 2000)  # warm-up, discarded (see main)
    for dim, L, steps, tile in [
        (2, 10, 20000, 1),
        (2, 20, 5000, 1),
        (2, 40, 2000, 1),
        (3, 8, 3000, 1),
        (3, 16, 500, 2),
    ]:
        fcases.append(friction_case(dim, L, steps // (10 if quick else 1), tile=tile))
        c = fcases[-1]
        print(
            f"{c['name']:<44s} {c['frictional_ns_per_grain_step']:7.1f} ns/grain-step, frictionless "
            f"{c['frictionless_ns_per_grain_step']:6.1f} (x{c['ratio']:.2f})",
            flush=True,
        )
    return fcases


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument("--quick", action="store_true", help="fewer steps and seeds (a smoke check)")
    ap.add_argument(
        "--no-lammps", action="store_true", help="skip the LAMMPS side even where it is installed"
    )
    ap.add_argument(
        "--friction-only",
        action="store_true",
        help="time only the frictional engine beside the frictionless one (the full run ends with the same "
        "cases; benchmarks/engine-friction.json is such a full run)",
    )
    args = ap.parse_args(argv)
    q = args.quick
    if args.friction_only:
        fcases = friction_cases(q)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(
                    {"friction_cases": fcases, "machine": machine(), "version": __version__}, fh, indent=1
                )
        return 0
    if args.no_lammps:
        lmp_info, lmp_reason = None, "skipped (--no-lammps)"
    else:
        cls, lmp_reason = lammps_side.load()
        lmp_info = lammps_setup() if cls is not None else None
    if lmp_info is None:
        print(f"LAMMPS: not run ({lmp_reason})", flush=True)
    else:
        print(f"LAMMPS {lmp_info['version']}: timed on the same states (one rank, one thread)", flush=True)
    cases = []
    # warm-up, discarded: the first case timed after an idle spell came out 20-70 % slow in 2 of 3 runs here
    # (the same case alone, or later in the run, does not)
    engine_case(2, 10, 40000 // (10 if q else 1), tile=1, lammps=False)
    for dim, L, steps, tile in [
        (2, 10, 40000, 1),
        (2, 14, 30000, 1),
        (2, 20, 20000, 1),
        (2, 40, 5000, 1),
        (3, 8, 10000, 1),
        (3, 16, 2000, 2),
    ]:
        cases.append(engine_case(dim, L, steps // (10 if q else 1), tile=tile, lammps=lmp_info is not None))
        c = cases[-1]
        if lmp_info is None:
            c["lammps_ns_per_grain_step"] = None
        print(_line(c), flush=True)
    for L, steps in [(40, 20000), (320, 5000)]:
        cases.append(riverbed_case(L, steps // (10 if q else 1)))
        c = cases[-1]
        c["lammps_ns_per_grain_step"] = None
        c["lammps_reason"] = "no LAMMPS counterpart: the riverbed's no-slip flat floor is not set up there"
        ref = min(
            (x for x in cases if x.get("geometry") is None and x["dim"] == 2),
            key=lambda x: abs(x["N"] - c["N"]),
        )
        c["vs_shear_same_N"] = c["ns_per_grain_step"] / ref["ns_per_grain_step"]
        print(
            f"{c['name']:<34s} {c['ns_per_grain_step']:7.1f} ns/grain-step  ({c['steps']} steps, "
            f"{c['seconds']:.2f} s; x{c['vs_shear_same_N']:.2f} of shear at N={ref['N']})",
            flush=True,
        )
    for fast in (False, True):
        s = sample_case(2, 10, 0.12, range(1, 4 if q else 10), fast=fast)
        cases.append(s)
        print(
            f"{s['name']:<34s} median {s['steps']:.0f} steps, {s['seconds']:.2f} s per sample "
            f"(preparation: {s['prepare_steps']:.0f} steps, {s['prepare_seconds']:.2f} s; "
            f"{s['censored']} censored of {s['seeds']})",
            flush=True,
        )
    out = {"cases": cases, "machine": machine(), "version": __version__, "lammps": lmp_info}
    out["friction_cases"] = friction_cases(q)
    if lmp_info is None:
        out["lammps_reason"] = lmp_reason
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
