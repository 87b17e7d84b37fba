"""Tabulate and fit the friction pilot (issue 19): the sweeps of benchmarks/friction_pilot.sh.

    python benchmarks/friction_pilot.py OUT --results docs/results/friction-pilot

Reads OUT/mu<mu> (one sweep per mu, examples/friction-2d-mu<mu>.toml) and writes, under --results:

- ``points.csv``: per (mu, Sigma, L) the censored ensemble statistics of gamma_ms (ensemble_stats; runs
  with gamma_ms < 0, the plate ending behind its start, are left out and counted);
- ``fits.csv``: per mu the App. B fit (fit_critical, windows X_max in (0.3, 0.5, 1): three sizes leave too few
  points in the paper's windows), with the profile intervals and its warnings;
- ``microstructure.csv``: per (mu, L, stage) phi_ms, z, z_nr (rattlers removed), rattlers, the sliding
  fraction and z_iso: the Sigma = 0 packings re-measured from the sweep's packings/prep files (stage
  ``sigma0``), the MS packings of the driven runs from their kept files where the study kept them (stage
  ``ms``; mu = 0.3, 1) and else from the store's columns (stage ``ms_stored``; the rattlers there by the
  frictionless rule, fewer than d + 1 contacts, and no sliding fraction);
- ``summary.json``: all of it, with the settings.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings

import numpy as np
import pandas as pd

MUS = ("0", "0.1", "0.3", "1")
FIT_KW = {"X_max": (0.3, 0.5, 1.0), "grid": False, "n_bootstrap": 0}


def _fit(df: pd.DataFrame) -> dict:
    from grainshear.analysis import fit_critical

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            f = fit_critical(df, **FIT_KW)
    except Exception as exc:  # noqa: BLE001 - a fit that cannot be made is a row that says why
        return {"note": f"no fit: {exc}"}
    row = {
        "sigma_c": f.sigma_c, "sigma_c_err": f.sigma_c_err, "nu": f.nu, "nu_err": f.nu_err,
        "beta_over_nu": f.beta_over_nu, "beta_over_nu_err": f.beta_over_nu_err, "chi2_per_dof": f.chi2_per_dof,
        "n_points": f.n_points, "reliable": f.reliable, "at_bound": ";".join(map(str, f.at_bound)),
        "window": str(f.windows.attrs.get("primary", "")) if hasattr(f.windows, "attrs") else "",
        "warnings": " | ".join(f.warnings),
    }  # fmt: skip
    for name in ("sigma_c", "nu", "beta_over_nu"):
        lo, hi = f.ci95.get(name, (math.nan, math.nan))
        row[f"{name}_ci95_lo"], row[f"{name}_ci95_hi"] = lo, hi
    return row


def _measure_files(base: str, files, stage: str, mu: float, L: int) -> list[dict]:
    from grainshear.measure import measure_packing
    from grainshear.model.state import Packing

    rows = []
    for rel in files:
        m = measure_packing(Packing.from_npz(os.path.join(base, rel)))
        rows.append({"mu": mu, "L": L, "stage": stage, **m})
    return rows


def _micro(base: str, df: pd.DataFrame, mu: float) -> pd.DataFrame:
    rows = []
    for L, g in df.groupby("L"):
        rows += _measure_files(base, sorted(set(g["init_file"].dropna())), "sigma0", mu, int(L))
        ms = g[g["status"] == "ms"]
        kept = ms["packing_file"].dropna()
        if len(kept):
            rows += _measure_files(base, kept, "ms", mu, int(L))
        else:
            # the store's columns, measured when the run ended: rattlers by the frictionless rule (fewer than
            # d + 1 contacts), which is the rule at mu = 0 and a stricter one with friction
            for _, r in ms.iterrows():
                rows.append({"mu": mu, "L": int(L), "stage": "ms_stored", "phi_ms": r["phi_ms"], "z": r["z"],
                             "z_nr": r["z_nr"], "n_rattlers": r["n_rattlers"]})  # fmt: skip
    t = pd.DataFrame(rows)
    cols = ["phi_ms", "z", "z_nr", "n_rattlers", "sliding_fraction", "z_iso"]
    for c in cols:
        if c not in t:
            t[c] = np.nan
    agg = t.groupby(["mu", "L", "stage"])[cols].agg(["mean", "sem", "count"])
    agg.columns = [f"{a}_{b}" for a, b in agg.columns]
    return agg.reset_index()


def main(argv=None) -> int:
    from grainshear.analysis import ensemble_stats
    from grainshear.sweep import load_results

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="the pilot's directory (holding mu0, mu0.1, mu0.3, mu1)")
    ap.add_argument("--results", default="docs/results/friction-pilot")
    a = ap.parse_args(argv)
    os.makedirs(a.results, exist_ok=True)
    points, fits, micro, runs = [], [], [], []
    for mu in MUS:
        base = os.path.join(a.out, f"mu{mu}")
        if not os.path.exists(os.path.join(base, "sweep.sqlite")):
            print(f"{base}: no sweep yet", file=sys.stderr)
            continue
        df = load_results(base)
        done = df[df["status"].isin(["ms", "strain_cap", "step_cap"])]
        # a run whose plate ends behind its start (gamma_ms < 0: seen at L = 7, Sigma <= 0.12 without friction)
        # is no sample of the positive gamma_ms the analysis takes: left out, and counted
        negative = done["gamma_ms"] < 0
        runs.append({"mu": float(mu), "runs": len(df), "done": len(done), "censored": int(done["censored"].sum()),
                     "negative_left_out": int(negative.sum()),
                     "cpu_seconds": float(df["task_seconds"].fillna(0).sum())})  # fmt: skip
        done = done[~negative]
        p = ensemble_stats(done)
        p.insert(0, "mu", float(mu))
        points.append(p)
        fits.append({"mu": float(mu), **_fit(done)})
        micro.append(_micro(base, done, float(mu)))
    pts, fit, mic = pd.concat(points), pd.DataFrame(fits), pd.concat(micro)
    pts.to_csv(os.path.join(a.results, "points.csv"), index=False)
    fit.to_csv(os.path.join(a.results, "fits.csv"), index=False)
    mic.to_csv(os.path.join(a.results, "microstructure.csv"), index=False)
    summary = {
        "studies": [f"examples/friction-2d-mu{mu}.toml" for mu in MUS],
        "fit_settings": {k: list(v) if isinstance(v, tuple) else v for k, v in FIT_KW.items()},
        "runs": runs,
        "fits": json.loads(fit.to_json(orient="records")),
        "points": json.loads(pts[["mu", "sigma", "L", "n", "n_censored", "mean", "mean_err"]].to_json(orient="records")),
        "microstructure": json.loads(mic.to_json(orient="records")),
    }  # fmt: skip
    with open(os.path.join(a.results, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(pd.DataFrame(runs).to_string(index=False))
        print(fit[[c for c in fit.columns if c != "warnings"]].to_string(index=False))
        print(pts[["mu", "sigma", "L", "n", "n_censored", "mean", "mean_err"]].to_string(index=False))
        print(mic.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
