"""Batched backend speed: ns per grain-step of R replicas advanced together, beside the serial engine.

    python benchmarks/batched.py [--json OUT.json] [--quick] [--device cpu|cuda:0]

Cases: 2D L = 10, 20, 40 and 3D L = 8 (N = L^dim), with 1, 64 and 1024 replicas. Each packing is prepared as in
benchmarks/engine.py (uniaxial compression to a loose force tolerance, 1e-4: jammed, cheap to make); every
replica of a case starts from that packing (the cost of a step does not depend on which jammed packing it is),
sheared at Sigma = 0.12 for a fixed number of steps ending on one MS test. The figure is the thread's CPU time
(on a GPU: wall time, after a synchronisation) of those steps over (R * N * steps); the serial numba engine
on the same packing, one core, ``Simulation.run(check=False)``, 5e6 grain-steps; the two are timed one after
the other 5 times and the best of each kept (on a shared machine load then slows both alike). The steps per
case are chosen for about 2e7 grain-steps (at least 20): fewer for the largest cases on the CPU, recorded as
``steps`` in each case. The JSON's ``gpu`` is the device's name, or null with the reason.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

from grainshear import __version__
from grainshear.engine.batched.stepper import BatchedShear, default_device, warp_module
from grainshear.engine.integrate import Simulation
from grainshear.model.geometry import get_geometry
from grainshear.params import ShearParams
from grainshear.protocols import prepare_packing
from grainshear.protocols.batched import batch_config

CASES = [(2, 10), (2, 20), (2, 40), (3, 8)]
REPLICAS = (1, 64, 1024)
GRAIN_STEPS = 2e7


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
    }


def _packing(dim: int, L: int):
    params = ShearParams(dim=dim, L=L, sigma=0.12, F_tol=1e-4)
    prep = prepare_packing(params, 1)
    return params, prep.packing


def timed_pair(params, packing, R: int, steps: int, s_steps: int, device: str, repeats: int = 5):
    """(batched ns per grain-step, serial ns per grain-step, rebuilds of replica 0): R replicas advanced
    ``steps`` steps and the serial engine ``s_steps`` steps, timed one after the other ``repeats`` times, best
    of each (on a shared machine a spell of load then slows both alike, and the best is the least disturbed)."""
    wp = warp_module()
    c = get_geometry("shear").engine_config(params, packing, driven=True)
    sim = Simulation(packing, c)
    sim.run(min(2000, s_steps), check=False)
    config = batch_config(c, packing, max_steps=10**9, strain_cap=0.0)
    eng = BatchedShear(packing, config, R, device, float(packing.plate_pos[1]) + 2.0)
    for r in range(R):
        eng.load(r, packing, c.B_i)
    eng.start()
    eng.advance(min(100, steps))
    gpu = not wp.get_device(device).is_cpu
    clock = time.perf_counter if gpu else time.thread_time
    best_b = best_s = np.inf
    for _ in range(repeats):
        t = time.thread_time()
        sim.run(s_steps, check=False)
        best_s = min(best_s, time.thread_time() - t)
        wp.synchronize_device(device)
        t = clock()
        eng.advance(steps)
        wp.synchronize_device(device)
        best_b = min(best_b, clock() - t)
    rebuilds = int(eng.rebuilds.numpy()[0])
    return (
        best_b / (steps * packing.N * R) * 1e9,
        best_s / (s_steps * packing.N) * 1e9,
        rebuilds,
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", metavar="OUT", help="write the figures here")
    ap.add_argument("--quick", action="store_true", help="2D L = 10 only, 1 and 64 replicas")
    ap.add_argument("--device", default=None, help="a Warp device (default: a GPU when there is one)")
    args = ap.parse_args(argv)
    wp = warp_module()
    device = args.device or default_device()
    n_gpu = wp.get_cuda_device_count()
    gpu = wp.get_device("cuda:0").name if n_gpu else None
    cases = [(2, 10)] if args.quick else CASES
    replicas = (1, 64) if args.quick else REPLICAS
    out: dict = {
        "version": __version__,
        "machine": machine(),
        "warp": wp.config.version,
        "device": device,
        "gpu": gpu,
        "method": "thread CPU time (GPU: wall after synchronize) of a fixed number of steps with one MS test at "
        "the end, over (replicas * N * steps); serial: Simulation.run(check=False) on the same packing, a "
        "quarter of the grain-steps; the two timed one after the other 5 times, best of each; every replica "
        "starts from the case's packing",
        "cases": [],
        "note": "every requested replica count ran, on the CPU with fewer steps for the larger ones (about 2e7 "
        "grain-steps per timing, at least 20 steps: `steps` per case); `rebuilds_replica0` counts the first "
        "build too, so 1 means the timed steps held no list rebuild and the figure leaves out their cost "
        "(in the 1-replica cases, a rebuild every 1000-10000 steps)",
    }
    if gpu is None:
        out["gpu_reason"] = (
            "no NVIDIA GPU on this machine (Warp sees none), and none was lent to this task: the GPU figures "
            "are owed"
        )
    t_first = True
    for dim, L in cases:
        params, packing = _packing(dim, L)
        N = packing.N
        s_steps = max(2000, int(GRAIN_STEPS / 4 / N))
        if t_first:  # the first case timed after an idle spell runs slow (benchmarks/engine.py): discard one
            timed_pair(params, packing, 1, 200, s_steps // 4, device, repeats=1)
            t_first = False
        for R in replicas:
            steps = max(20, int(GRAIN_STEPS / (N * R)))
            steps = min(steps, 20000)
            ns, ser, rebuilds = timed_pair(params, packing, R, steps, s_steps, device)
            case = {
                "name": f"{dim}D L={L} x {R}",
                "dim": dim,
                "L": L,
                "N": N,
                "replicas": R,
                "device": device,
                "steps": steps,
                "ns_per_grain_step": ns,
                "serial_ns_per_grain_step": ser,
                "batched_over_serial": ns / ser,
                "rebuilds_replica0": rebuilds,
            }
            out["cases"].append(case)
            print(
                f"{case['name']:>18}: {ns:8.1f} ns/grain-step on {device} ({steps} steps), serial {ser:6.1f}, "
                f"ratio {ns / ser:5.2f}",
                flush=True,
            )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
            fh.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
