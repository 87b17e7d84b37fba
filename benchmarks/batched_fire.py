"""The batched backend's FIRE finish and batched preparation with the fast settings (not in CI: a minute or two).

    python benchmarks/batched_fire.py [--L 10 14] [--sigma 0.1] [--seeds 8] [--device cpu] [--json FILE]

Per 2D point: the Sigma = 0 packings of seeds 0 .. n-1 from ``prepare_batch`` and from ``prepare_packing``
(steps equal, phi_ms), then the driven runs of the batched packings with ``shear_batch`` and ``shear_to_ms``:
the steps run on the device and on the host (``host_steps``, after the hand-over to FIRE), and run by run
whether the status, the hand-over step (the serial run's steps less its FIRE steps, where its first attempt
was accepted) and the attempt counts are the serial ones, and gamma_ms's relative difference. Units: D = m =
p = 1; the step counts are integration steps (FIRE iterations counted as steps, as the serial finish does).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from grainshear.params import ShearParams, fast_settings
from grainshear.protocols import prepare_packing, shear_to_ms
from grainshear.protocols.batched import prepare_batch, shear_batch


def point(L: int, sigma: float, n: int, device: str) -> dict:
    """One 2D point: the preparation and driven-stage comparison of the module docstring."""
    p = ShearParams(dim=2, L=L, sigma=sigma, **fast_settings("shear", 2))
    seeds = list(range(n))
    t = time.perf_counter()
    prep_b = prepare_batch(p, seeds, device=device)
    t_prep = time.perf_counter() - t
    prep_s = [prepare_packing(p, s) for s in seeds]
    packings = [r.packing for r in prep_b]
    t = time.perf_counter()
    runs_b = shear_batch(packings, p, device=device)
    t_shear = time.perf_counter() - t
    runs_s = [shear_to_ms(q, p) for q in packings]
    rows = []
    for b, s in zip(runs_b, runs_s, strict=True):
        serial_start = s.steps - s.extras["fire_steps"] if s.extras["fire_attempts"] == 1 else None
        rows.append(
            {
                "seed": b.seed,
                "status": [str(b.status), str(s.status)],
                "steps": [b.steps, s.steps],
                "host_steps": b.extras["host_steps"],
                "handover_step": [b.extras.get("handover_step"), serial_start],
                "fire_attempts": [b.extras["fire_attempts"], s.extras["fire_attempts"]],
                "fire_rejected": [b.extras["fire_rejected"], s.extras["fire_rejected"]],
                "gamma_rel_diff": abs(b.gamma_ms / s.gamma_ms - 1.0) if s.gamma_ms else 0.0,
            }
        )
    total = sum(r.steps for r in runs_b)
    host = sum(r.extras["host_steps"] for r in runs_b)
    return {
        "L": L,
        "sigma": sigma,
        "seeds": n,
        "device": device,
        "prepare": {
            "seconds_batched": t_prep,
            "steps_batched": [r.steps for r in prep_b],
            "steps_serial": [r.steps for r in prep_s],
            "same_steps": sum(a.steps == b.steps for a, b in zip(prep_b, prep_s, strict=True)),
            "phi_max_rel_diff": max(abs(a.phi / b.phi - 1.0) for a, b in zip(prep_b, prep_s, strict=True)),
        },
        "shear": {
            "seconds_batched": t_shear,
            "steps": total,
            "host_steps": host,
            "host_fraction": host / max(total, 1),
            "same_status": sum(r["status"][0] == r["status"][1] for r in rows),
            "same_handover_step": sum(r["handover_step"][0] == r["handover_step"][1] for r in rows),
            "max_gamma_rel_diff": max(r["gamma_rel_diff"] for r in rows),
            "runs": rows,
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, nargs="+", default=[10, 14])
    ap.add_argument("--sigma", type=float, default=0.1)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    out = []
    for L in args.L:
        res = point(L, args.sigma, args.seeds, args.device)
        out.append(res)
        sh, pr = res["shear"], res["prepare"]
        print(
            f"L={L} sigma={args.sigma}: prepare same steps {pr['same_steps']}/{args.seeds}, phi to "
            f"{pr['phi_max_rel_diff']:.1e}; shear host steps {sh['host_steps']} of {sh['steps']} "
            f"({100 * sh['host_fraction']:.1f} %), same status {sh['same_status']}, same hand-over step "
            f"{sh['same_handover_step']}, gamma_ms to {sh['max_gamma_rel_diff']:.1e}",
            flush=True,
        )
        if args.json:
            with open(args.json, "w") as fh:
                json.dump({"points": out, "numpy": np.__version__}, fh, indent=1)


if __name__ == "__main__":
    main()
