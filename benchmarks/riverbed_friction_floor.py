r"""Does friction move the riverbed's onset? delta_ms on the flat no-slip floor at mu = 0 and mu > 0.

    python benchmarks/riverbed_friction_floor.py --L 20 --seeds 6 --sigma 0.35 0.40 0.45 0.50 0.60 0.80 1.00 \
        --json benchmarks/riverbed_friction_floor.json

For each mu and seed one bed is sedimented (RiverbedParams defaults: flat no-slip floor, H = 5, linear law)
and driven from it at each Sigma' to the next MS packing or to |delta_ms| = delta_cap (a flowing run,
censored). Prints, per (mu, Sigma'), the runs that reached MS and the median delta_ms (capped runs counted
at the cap), and writes every run to --json. Serial, one core.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from grainshear.params import RiverbedParams
from grainshear.protocols import prepare_packing, shear_to_ms


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--mu", type=float, nargs="+", default=[0.0, 0.3])
    ap.add_argument("--sigma", type=float, nargs="+", default=[0.35, 0.40, 0.45, 0.50])
    ap.add_argument("--delta-cap", type=float, default=50.0)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    rows = []
    t0 = time.time()
    for mu in a.mu:
        base = RiverbedParams(L=a.L, friction=mu, delta_cap=a.delta_cap)
        for seed in range(1, a.seeds + 1):
            prep = prepare_packing(base, seed)
            for sigma in a.sigma:
                res = shear_to_ms(prep.packing, base.replace(sigma=sigma), seed)
                rows.append({"mu": mu, "sigma": sigma, "seed": seed, "prep_converged": bool(prep.converged),
                             "status": res.status, "delta_ms": float(res.delta_ms), "steps": int(res.steps)})  # fmt: skip
    print(f"L = {a.L}, {a.seeds} seeds, delta_cap {a.delta_cap:g} D, {time.time() - t0:.0f} s")
    print("mu     Sigma'  at MS   median delta_ms [D]")
    for mu in a.mu:
        for sigma in a.sigma:
            sel = [r for r in rows if r["mu"] == mu and r["sigma"] == sigma]
            ms = sum(r["status"] == "ms" for r in sel)
            med = float(np.median([min(abs(r["delta_ms"]), a.delta_cap) for r in sel]))
            print(f"{mu:<6g} {sigma:<7.2f} {ms}/{len(sel):<5} {med:.2f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"settings": vars(a), "seconds": time.time() - t0, "runs": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
