"""The riverbed's critical Sigma' under the conventions the paper's text admits.

    python benchmarks/riverbed_conventions.py --reference DIR --out ~/runs/rbconv [--runs 24] [--workers 2] \\
        [--json benchmarks/riverbed_conventions.json]
    python benchmarks/riverbed_conventions.py --reference DIR --out ~/runs/rbconv --analyse-only --json ... \
        [--fits ~/runs/rbfit]

``--reference`` is a riverbed sweep of the spec's convention with enough points for the App. B fit (the medium
study's: ``grainshear reproduce --scale medium --fast --geometry riverbed``, then ``DIR/sweeps/riverbed``).

Two kinds of convention:

- **Relabelings** of Sigma', exact and free. Only v0 / H enters the equations of motion, and Sigma' = B v0 /
  (m g') is a number put on v0. A convention that names another H or another m (B uniform) maps every Sigma'
  to c Sigma' with a constant c, so Sigma'_c and its interval scale by c and nu, beta'/nu do not change (X
  = L^-1 / |Sigma' - Sigma'_c|^nu only changes its amplitude by c^-nu). Here: H = the bed's measured height
  (c = h / 5), H = 5 mean diameters (c = 1.2: N/2 grains of 1 and N/2 of 1.4), the mean grain's mass in
  Sigma' (c = 1 / 1.48, m_i = D_i^2), and both of those.
- **Dynamic** conventions, which change the equations: the drag B_i proportional to D_i (Stokes) or to m_i
  (so that Gamma' is the same for every grain), the inverse contact law of the simple-shear geometry, and
  the frozen-lattice floor. Each is run beside the spec's convention on one design (L = 20, 40, 80,
  Sigma' = 0.34-0.50, ``--runs`` seeds a point, the fast settings, delta cap 50): the fraction of runs that
  flow to the cap, <delta_ms>, and the onset Sigma'_1/2(L) where half the runs flow (linear interpolation in
  Sigma', a 68 % interval from 400 bootstrap resamplings of the seeds). Their ratio to the spec's onset at
  the largest L, times the reference fit's Sigma'_c, estimates the convention's Sigma'_c; marked as an
  estimate (``method = "onset ratio"``), since the App. B fit of a convention would need its own study.

``--fits DIR``: where ``DIR/<convention>/sweep.sqlite`` is a sweep of a dynamic convention on the reference's
own design (the medium riverbed study with the convention's parameters, its Sigma' grid scaled by the onset
ratio), that convention's entry gets the App. B fit of it (``method`` says so; the onset estimate is kept as
``onset_estimate``), as the reference's: Sigma'_c with its interval, nu and beta'/nu.

The JSON has one entry per convention: ``name``, ``kind`` ("relabeling" / "dynamic" / "reference"), the
parameters it sets (``params``; for a relabeling, ``scale``), ``sigma_c``, ``sigma_c_ci95``, ``nu``,
``beta_over_nu``, ``method``, ``runs``, ``core_hours``, and for a dynamic one its ``onset`` per L and its
``points`` (fraction flowing, <delta_ms> per (L, Sigma')).
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import sys
import time

import numpy as np

from grainshear import __version__
from grainshear.analysis import fit_critical
from grainshear.analysis.censored import censored_mean
from grainshear.analysis.consistency import consistency
from grainshear.errors import ParameterError
from grainshear.params import fast_settings
from grainshear.sweep import SweepSpec, load_preps, load_results, run_sweep

PAPER = {"sigma_c": 0.41, "sigma_c_err": 0.015, "nu": 1.75, "nu_err": 0.1, "beta_over_nu": 1.7, "bn_err": 0.2}
H_SPEC = 5.0
#: the bidisperse bed: N/2 grains of diameter 1 and N/2 of 1.4 (masses D^2)
MEAN_D = (1.0 + 1.4) / 2
MEAN_M = (1.0 + 1.4**2) / 2

DESIGN = {"L": [20, 40, 80], "sigma": [0.34, 0.38, 0.42, 0.46, 0.50], "base_seed": 500}
DYNAMIC = {
    "spec": {},
    "drag_per_diameter": {"damping": "diameter"},
    "drag_per_mass": {"damping": "mass"},
    "inverse_law": {"force_law": "inverse"},
    "lattice_floor": {"floor": "frozen_lattice"},
}


def study(name: str, runs: int) -> SweepSpec:
    params = {**fast_settings("riverbed"), "delta_cap": 50.0, **DYNAMIC[name]}
    return SweepSpec.from_dict(
        {
            "name": f"rbconv-{name}",
            "geometry": "riverbed",
            "L": DESIGN["L"],
            "sigma": DESIGN["sigma"],
            "runs": runs,
            "base_seed": DESIGN["base_seed"],
            "params": params,
        }
    )


def _ci(fit, name, level="95"):
    ci = (fit.ci95 if level == "95" else fit.ci68) or {}
    v = ci.get(name)
    return None if v is None else [None if x is None else float(x) for x in v]


def core_hours(sweep_dir: str, runs) -> float:
    """CPU hours of a sweep's runs and preparations (their task seconds)."""
    preps = load_preps(sweep_dir)
    return float((runs.task_seconds.sum() + preps.task_seconds.sum()) / 3600)


def _paper_test(fit, scale: float = 1.0) -> dict:
    """The data at the paper's three values held fixed, Sigma'_c read under a relabeling by ``scale``."""
    values = {k: PAPER[k] for k in ("sigma_c", "nu", "beta_over_nu")}
    values["sigma_c"] /= scale
    try:
        test = consistency(fit, values)
    except ParameterError as exc:  # the design holds no point near the paper's Sigma'_c
        return {"error": str(exc)}
    return {
        "chi2_per_dof": float(test.chi2_per_dof),
        "p_value": float(test.p_value),
        "inside_joint_95": None if test.inside_joint_95 is None else bool(test.inside_joint_95),
        "delta_chi2": None if test.delta_chi2 is None else float(test.delta_chi2),
    }


def reference_fit(ref_dir: str, relabel_by_bed_height: bool = False) -> dict:
    """The App. B fit of a sweep (and its test at the paper's values); with ``relabel_by_bed_height``, also
    both under H = the bed's measured height (Sigma' x h / 5, h at the sweep's largest L)."""
    table = load_results(ref_dir)
    table = table[(table.status != "failed") & (table.delta_ms >= 0)]
    fit = fit_critical(table, n_bootstrap=200, seed=0)
    paper_test = _paper_test(fit)
    extra = {}
    if relabel_by_bed_height:
        heights = bed_height(ref_dir)
        c = heights[max(heights)]["mean"] / H_SPEC
        lo, hi = _ci(fit, "sigma_c") or [None, None]
        extra["with_H_bed_height"] = {
            "scale": float(c),
            "sigma_c": float(fit.sigma_c) * c,
            "sigma_c_ci95": [None if lo is None else lo * c, None if hi is None else hi * c],
            "paper_values_test": _paper_test(fit, c),
        }
    return {
        **extra,
        "sigma_c": float(fit.sigma_c),
        "sigma_c_ci95": _ci(fit, "sigma_c"),
        "sigma_c_ci68": _ci(fit, "sigma_c", "68"),
        "nu": float(fit.nu),
        "nu_ci95": _ci(fit, "nu"),
        "beta_over_nu": float(fit.beta_over_nu),
        "beta_over_nu_ci95": _ci(fit, "beta_over_nu"),
        "chi2_per_dof": float(fit.chi2_per_dof),
        "window": {"X_max": float(fit.X_max), "L_min": float(fit.L_min)},
        "reliable": bool(fit.reliable),
        "paper_values_test": paper_test,
        "warnings": list(getattr(fit, "warnings", []) or []),
        "runs": int(len(table)),
        "core_hours": core_hours(ref_dir, table),
    }


def bed_height(ref_dir: str, most: int = 60) -> dict:
    """Mean height of the sedimented beds of the reference sweep (its stored Sigma' = 0 packings), in D."""
    from grainshear.model.geometry import get_geometry
    from grainshear.model.state import Packing

    geom = get_geometry("riverbed")
    by_L: dict[int, list[float]] = {}
    for f in sorted(glob.glob(os.path.join(ref_dir, "packings", "prep", "*.npz"))):
        p = Packing.from_npz(f)
        L = int(p.L)
        if len(by_L.setdefault(L, [])) < most:
            by_L[L].append(float(geom.bed_height(p)))
    return {int(L): {"mean": float(np.mean(v)), "sem": float(np.std(v, ddof=1) / math.sqrt(len(v))), "n": len(v)}
            for L, v in sorted(by_L.items()) if len(v) > 1}  # fmt: skip


def relabelings(ref: dict, h: float) -> list[dict]:
    out = []
    for name, c, what in (
        ("H_bed_height", h / H_SPEC, f"H = the bed's measured height, {h:.2f} D (Sigma' scales by h / 5)"),
        ("H_5_mean_diameters", MEAN_D, "H = 5 mean diameters = 6 D (Sigma' scales by 1.2)"),
        ("mean_grain_mass", 1 / MEAN_M, "m in Sigma' the mean grain's, 1.48 m (Sigma' scales by 1 / 1.48)"),
        ("H_5_mean_diameters_and_mean_mass", MEAN_D / MEAN_M, "both (Sigma' scales by 1.2 / 1.48)"),
    ):
        ci = ref["sigma_c_ci95"]
        out.append(
            {
                "name": name,
                "kind": "relabeling",
                "what": what,
                "params": {},
                "scale": c,
                "sigma_c": ref["sigma_c"] * c,
                "sigma_c_ci95": None if ci is None else [None if x is None else x * c for x in ci],
                "nu": ref["nu"],
                "beta_over_nu": ref["beta_over_nu"],
                "method": "exact relabeling of the reference fit",
                "runs": 0,
                "core_hours": 0.0,
            }
        )
    return out


def _onset(sig, frac):
    """Sigma' where the flowing fraction first crosses 1/2 (linear interpolation), None if it does not."""
    for k in range(1, len(sig)):
        if frac[k - 1] < 0.5 <= frac[k]:
            return sig[k - 1] + (0.5 - frac[k - 1]) * (sig[k] - sig[k - 1]) / (frac[k] - frac[k - 1])
    return None  # the crossing lies below or above the grid


def points_and_onsets(df, n_boot: int = 400, seed: int = 0) -> tuple[list, dict]:
    df = df[df.status != "failed"]
    points = []
    onsets = {}
    rng = np.random.default_rng(seed)
    for L, g in df.groupby("L"):
        sig = sorted(g.sigma.unique())
        frac = []
        for s in sig:
            q = g[g.sigma == s]
            m, e, _ = censored_mean(q.delta_ms.to_numpy(float), q.censored.to_numpy(bool))
            f = float(q.censored.mean())
            frac.append(f)
            points.append({"L": int(L), "sigma": float(s), "n": int(len(q)), "flowing_fraction": f,
                           "mean_delta_ms": m, "mean_delta_ms_err": e})  # fmt: skip
        best = _onset(sig, frac)
        seeds = sorted(g.seed.unique())
        flow = g.pivot_table(index="seed", columns="sigma", values="censored", aggfunc="first").reindex(seeds)
        boots = []
        for _ in range(n_boot):
            pick = rng.choice(len(seeds), len(seeds))
            fr = flow.iloc[pick].mean(axis=0).reindex(sig).to_numpy(float)
            o = _onset(sig, fr)
            boots.append(np.nan if o is None else o)
        boots = np.asarray(boots)
        ok = boots[np.isfinite(boots)]
        onsets[int(L)] = {
            "onset": None if best is None else float(best),
            "ci68": [float(np.percentile(ok, 16)), float(np.percentile(ok, 84))] if len(ok) > 10 else None,
            "bootstrap_defined": float(len(ok) / n_boot),
        }
    return points, onsets


def dynamic_entries(out: str, ref: dict) -> list[dict]:
    frames = {}
    for name in DYNAMIC:
        d = os.path.join(out, name)
        if os.path.isfile(os.path.join(d, "sweep.sqlite")):
            frames[name] = load_results(d)
    if "spec" not in frames:
        return []
    _, spec_on = points_and_onsets(frames["spec"])
    entries = []
    for name, df in frames.items():
        pts, on = points_and_onsets(df)
        common = [L for L in on if on[L]["onset"] is not None and spec_on.get(L, {}).get("onset") is not None]
        if common:
            Lmax = max(common)
            ratio = on[Lmax]["onset"] / spec_on[Lmax]["onset"]
            sigma_c, method = (
                ref["sigma_c"] * ratio,
                (f"onset ratio at L = {Lmax} ({ratio:.3f}) x the reference fit's Sigma'_c"),
            )
        else:
            low = min(DESIGN["sigma"])
            below = all(f["flowing_fraction"] >= 0.5 for f in pts if f["sigma"] == low)
            sigma_c = None
            method = (
                f"no onset in the grid: half or more of the runs flow at Sigma' = {low} at every L"
                if below
                else "no onset in the grid"
            )
        entries.append(
            {
                "name": name if name != "spec" else "spec_same_design",
                "kind": "dynamic" if name != "spec" else "reference",
                "params": DYNAMIC[name],
                "sigma_c": sigma_c,
                "sigma_c_ci95": None,
                "nu": None,
                "beta_over_nu": None,
                "method": method,
                "onset": on,
                "onset_ratio_to_spec": {
                    int(L): (on[L]["onset"] / spec_on[L]["onset"])
                    if on[L]["onset"] and spec_on.get(L, {}).get("onset")
                    else None
                    for L in on
                },
                "points": pts,
                "runs": int(len(df)),
                "core_hours": core_hours(os.path.join(out, name), df),
            }
        )
    return entries


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--reference", required=True, help="a riverbed sweep of the spec's convention (see above)"
    )
    ap.add_argument("--out", required=True, help="directory of the dynamic conventions' sweeps")
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", nargs="+", choices=list(DYNAMIC), default=list(DYNAMIC))
    ap.add_argument("--analyse-only", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--fits", default=None, help="directory of full-design sweeps of dynamic conventions")
    a = ap.parse_args(argv)
    if not a.analyse_only:
        for name in a.only:
            t0 = time.time()
            s = run_sweep(study(name, a.runs), os.path.join(a.out, name), workers=a.workers)
            print(f"[{time.strftime('%H:%M:%S')}] {name}: {s} ({time.time() - t0:.0f} s)", flush=True)
    ref = reference_fit(a.reference)
    heights = bed_height(a.reference)
    h = heights[max(heights)]["mean"]
    entries = [
        {
            "name": "spec",
            "kind": "reference",
            "what": "the spec: H = 5 D, D, m, B of the small grain, B_i = B, linear law, flat no-slip floor",
            "params": {},
            "method": "App. B fit (grainshear.analysis.fit_critical, 200 bootstrap refits)",
            **ref,
        }
    ]
    entries += relabelings(ref, h)
    entries += dynamic_entries(a.out, ref)
    if a.fits:
        for e in entries:
            d = os.path.join(os.path.expanduser(a.fits), e["name"])
            if e["kind"] == "dynamic" and os.path.isfile(os.path.join(d, "sweep.sqlite")):
                table = load_results(d, include_pending=True)
                if (table.status == "pending").any():  # a sweep under way: its fit would be of a part
                    print(
                        f"{e['name']}: {d} is not finished ({(table.status == 'pending').sum()} runs to go)"
                    )
                    e["fit_pending"] = {"done": int((table.status != "pending").sum()), "runs": len(table)}
                    continue
                estimate = {"sigma_c": e["sigma_c"], "method": e["method"]}
                sigmas = sorted(table.sigma.unique())
                try:
                    e.update(reference_fit(d, relabel_by_bed_height=True))
                except ParameterError as exc:  # too few usable points about its Sigma'_c: say what is missing
                    print(f"{e['name']}: no App. B fit of {d}: {exc}")
                    e["fit_error"] = str(exc)
                    continue
                e["onset_estimate"] = estimate
                e["fit_design"] = {"sigma": [float(v) for v in sigmas], "study": f"{e['name']}.toml"}
                e["method"] = (
                    "App. B fit (grainshear.analysis.fit_critical, 200 bootstrap refits) of the reference's "
                    f"design under this convention, Sigma' = {sigmas[0]:.3g}-{sigmas[-1]:.3g}"
                )
    result = {
        "version": __version__,
        "paper": PAPER,
        "bed_height": heights,
        "design": DESIGN,
        "conventions": entries,
    }
    for e in entries:
        ci = e.get("sigma_c_ci95")
        ci_s = (
            ""
            if not ci
            else f" [{ci[0] if ci[0] is None else round(ci[0], 3)}, {ci[1] if ci[1] is None else round(ci[1], 3)}]"
        )
        nu = "" if e.get("nu") is None else f", nu {e['nu']:.2f}, beta'/nu {e['beta_over_nu']:.2f}"
        sc = "n/a" if e.get("sigma_c") is None else f"{e['sigma_c']:.3f}"
        print(f"{e['name']:36s} Sigma'_c {sc}{ci_s}{nu}  ({e['method']}; {e['runs']} runs)")
        for L, o in (e.get("onset") or {}).items():
            print(f"    L = {L}: onset {o['onset']}, 68 % {o['ci68']}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(result, fh, indent=1)
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
