"""Steps per gamma_ms sample and per preparation: the plain damped dynamics against the FIRE finish and the
fast settings, run by run on the same packings.

    python benchmarks/steps.py [--json OUT.json] [--L 10 20] [--seeds 50] [--extra-prep-seeds 150]
                               [--workers 2] [--quick]

For each L (2D, Sigma = 0.12) and seed:
- the Sigma = 0 packing is prepared three times: plainly (the spec: phi0 = 0.3, damped dynamics, dt_factor
  0.1), with :func:`grainshear.params.fast_settings` without ``larger_dt`` (the pushed placement at phi0
  0.6, FIRE) and with them and ``larger_dt`` (dt_factor 0.4 as well: the default fast settings of 2D); the
  steps, phi_ms, z and z without rattlers of each are recorded;
- the plain packing is sheared three times: plain ("damped"), with the fast settings' driven stage, the
  FIRE finish ("fire"), and with the FIRE finish and dt_factor 0.4 ("fire_dt04"); gamma_ms, steps and the
  CPU seconds of each, and the relative change of gamma_ms against plain.
``--extra-prep-seeds`` more seeds get the fast preparation only, for the tail of its step counts (the
plain preparation creeps near a saddle for 10^6-10^7 steps about once in a hundred at L = 20).

Steps are deterministic; seconds are CPU seconds of the worker (``time.process_time``), honest on a loaded
machine. Nothing is installed; runs use ``--workers`` processes.

    python benchmarks/steps.py --preparations [--json benchmarks/steps.json] [--workers 2] [--quick]

compares the Sigma = 0 preparations of simple shear instead (3D L = 5, 6, 8 and 2D L = 20): the spec's
("spec": random sequential addition at phi0 0.3, damped dynamics), the fast preparation before the pushed
placement ("fast_before": random sequential addition at phi0 0.45 in 2D and 0.3 in 3D, FIRE from a residual
of 0.1) and the fast settings as they are ("fast", :func:`grainshear.params.fast_settings`). Per L: the
median steps of each and their ratios, and the Sigma = 0 ensemble of "fast" against "fast_before" (phi_ms,
z without rattlers, the fabric anisotropy Sigma_i_fabric): means +- SEM, the difference over its standard
error, two-sample Kolmogorov-Smirnov and Anderson-Darling p-values. The result goes under the key
"preparations" of the JSON file (the rest of an existing file is kept).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from grainshear import __version__
from grainshear.measure import measure_packing
from grainshear.params import ShearParams, fast_settings
from grainshear.protocols import prepare_packing, shear_to_ms

SIGMA = 0.12


def _prep(params, seed):
    t = time.process_time()
    r = prepare_packing(params, seed)
    cpu = time.process_time() - t
    m = measure_packing(r.packing)
    return r, {
        "steps": r.steps,
        "converged": r.converged,
        "cpu_s": round(cpu, 3),
        "phi_ms": m["phi_ms"],
        "z": m["z"],
        "z_nr": m["z_nr"],
    }


def one_seed(args) -> dict:
    L, seed, drive = args
    plain = ShearParams(dim=2, L=L, sigma=SIGMA)
    fast = fast_settings("shear", 2, larger_dt=False)
    out = {"L": L, "seed": seed}
    if drive:
        prep, out["prepare_plain"] = _prep(plain, seed)
    _, out["prepare_fast"] = _prep(plain.replace(**fast), seed)
    if not drive or not prep.converged:
        return out
    _, out["prepare_fast_dt04"] = _prep(plain.replace(**fast_settings("shear", 2, larger_dt=True)), seed)
    modes = {
        "damped": plain,
        "fire": plain.replace(finish="fire"),
        "fire_dt04": plain.replace(finish="fire", dt_factor=0.4),
    }
    ref = None
    for name, p in modes.items():
        t = time.process_time()
        r = shear_to_ms(prep.packing, p)
        cpu = time.process_time() - t
        row = {"gamma_ms": r.value, "steps": r.steps, "status": r.status, "cpu_s": round(cpu, 3)}
        if name == "damped":
            ref = r.value
        else:
            row["rel_change"] = abs(r.value - ref) / abs(ref) if ref else None
            row.update(
                {k: r.extras[k] for k in ("fire_attempts", "fire_rejected", "fire_steps") if k in r.extras}
            )
        out[name] = row
    return out


def _mean_sem(v):
    v = np.asarray(v, float)
    return {
        "mean": float(v.mean()),
        "sem": float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None,
        "n": int(len(v)),
    }


def summarise(rows: list[dict], L: int) -> dict:
    rows = [r for r in rows if r["L"] == L]
    driven = [r for r in rows if "damped" in r]
    s = {"L": L, "sigma": SIGMA, "seeds": len(driven)}
    med = {}
    for mode in ("damped", "fire", "fire_dt04"):
        steps = [r[mode]["steps"] for r in driven]
        cpu = [r[mode]["cpu_s"] for r in driven]
        med[mode] = statistics.median(steps)
        s[mode] = {
            "median_steps": med[mode],
            "median_cpu_s": statistics.median(cpu),
            "gamma_ms": _mean_sem([r[mode]["gamma_ms"] for r in driven]),
            "all_ms": all(r[mode]["status"] == "ms" for r in driven),
        }
        if mode != "damped":
            rel = [r[mode]["rel_change"] for r in driven]
            s[mode].update(
                max_rel_change=max(rel),
                n_rel_change_over_1e4=sum(x > 1e-4 for x in rel),
                median_steps_over_damped=med[mode] / med["damped"],
                fire_rejected=sum(r[mode].get("fire_rejected", 0) for r in driven),
                fire_attempts=sum(r[mode].get("fire_attempts", 0) for r in driven),
            )
            s[mode]["mean_change_over_sem"] = (
                abs(s[mode]["gamma_ms"]["mean"] - s["damped"]["gamma_ms"]["mean"])
                / s["damped"]["gamma_ms"]["sem"]
            )
    for prep in ("prepare_plain", "prepare_fast", "prepare_fast_dt04"):
        rr = [r[prep] for r in rows if prep in r]
        steps = [x["steps"] for x in rr]
        s[prep] = {
            "n": len(rr),
            "median_steps": statistics.median(steps),
            "max_steps": max(steps),
            "n_over_1e6": sum(x > 1_000_000 for x in steps),
            "n_over_1e7": sum(x > 10_000_000 for x in steps),
            "median_cpu_s": statistics.median(x["cpu_s"] for x in rr),
            "all_converged": all(x["converged"] for x in rr),
            **{k: _mean_sem([x[k] for x in rr]) for k in ("phi_ms", "z", "z_nr")},
        }
    pp = s["prepare_plain"]
    for name in ("prepare_fast", "prepare_fast_dt04"):
        pf = s[name]
        pf["median_steps_over_plain"] = pf["median_steps"] / pp["median_steps"]
        for k in ("phi_ms", "z", "z_nr"):
            diff = pf[k]["mean"] - pp[k]["mean"]
            se = float(np.hypot(pf[k]["sem"], pp[k]["sem"]))
            pf[f"{k}_change_over_se"] = diff / se if se else None
    # a whole sample (preparation + drive), the way a sweep pays for it
    s["sample_median_steps"] = {
        "plain": statistics.median(r["prepare_plain"]["steps"] + r["damped"]["steps"] for r in driven),
        "fast": statistics.median(r["prepare_fast"]["steps"] + r["fire"]["steps"] for r in driven),
        "fast_larger_dt": statistics.median(
            r["prepare_fast_dt04"]["steps"] + r["fire_dt04"]["steps"] for r in driven
        ),
    }
    return s


#: (dim, L, seeds of the spec's preparation, seeds of each fast preparation): the spec's is the slowest and
#: serves only the step ratio; the ensembles compared are the two fast ones
PREP_CASES = ((3, 5, 30, 30), (3, 6, 10, 80), (3, 8, 6, 50), (2, 20, 6, 50))
PREP_QUICK = ((3, 4, 4, 6), (2, 8, 4, 6))
ENSEMBLE_KEYS = ("phi_ms", "z_nr", "Sigma_i_fabric")


def prep_variants(dim: int) -> dict:
    """The three preparations compared, as parameter overrides of ShearParams."""
    return {
        "spec": {},
        "fast_before": {"finish": "fire", "phi0": 0.45 if dim == 2 else 0.3},
        "fast": fast_settings("shear", dim),
    }


def one_prep(args) -> dict:
    dim, L, name, seed = args
    p = ShearParams(dim=dim, L=L, **prep_variants(dim)[name])
    t = time.process_time()
    r = prepare_packing(p, seed)
    cpu = time.process_time() - t
    m = measure_packing(r.packing)
    return {
        "dim": dim,
        "L": L,
        "variant": name,
        "seed": seed,
        "steps": r.steps,
        "converged": r.converged,
        "cpu_s": round(cpu, 3),
        **{k: m[k] for k in ("phi_ms", "z", *ENSEMBLE_KEYS)},
    }


def _two_sample(a, b) -> dict:
    from scipy import stats

    a, b = np.asarray(a, float), np.asarray(b, float)
    ma, mb = _mean_sem(a), _mean_sem(b)
    se = float(np.hypot(ma["sem"], mb["sem"]))
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # AD's p-value is clipped to [0.001, 0.25] (it says so)
            ad = stats.anderson_ksamp([a, b]).pvalue
    return {
        "fast": mb,
        "fast_before": ma,
        "change_over_se": (mb["mean"] - ma["mean"]) / se if se else None,
        "ks_p": float(stats.ks_2samp(a, b).pvalue),
        "ad_p": float(ad),
    }


def summarise_preps(rows: list[dict], dim: int, L: int) -> dict:
    rows = [r for r in rows if r["dim"] == dim and r["L"] == L]
    by = {v: [r for r in rows if r["variant"] == v] for v in prep_variants(dim)}
    s = {"dim": dim, "L": L, "settings": prep_variants(dim)}
    for v, rr in by.items():
        s[v] = {
            "n": len(rr),
            "median_steps": statistics.median(r["steps"] for r in rr),
            "max_steps": max(r["steps"] for r in rr),
            "median_cpu_s": statistics.median(r["cpu_s"] for r in rr),
            "all_converged": all(r["converged"] for r in rr),
        }
    spec = s["spec"]["median_steps"]
    for v in ("fast_before", "fast"):
        s[v]["median_steps_over_spec"] = s[v]["median_steps"] / spec
    s["fast"]["median_steps_over_fast_before"] = s["fast"]["median_steps"] / s["fast_before"]["median_steps"]
    s["ensemble"] = {
        k: _two_sample([r[k] for r in by["fast_before"]], [r[k] for r in by["fast"]]) for k in ENSEMBLE_KEYS
    }
    return s


def main_preparations(a) -> int:
    cases = PREP_QUICK if a.quick else PREP_CASES
    jobs = []
    for dim, L, n_spec, n_fast in cases:
        jobs += [(dim, L, "spec", s) for s in range(n_spec)]
        jobs += [(dim, L, v, s) for v in ("fast_before", "fast") for s in range(n_fast)]
    t0 = time.time()
    rows = []
    with ProcessPoolExecutor(a.workers) as ex:
        for k, row in enumerate(ex.map(one_prep, jobs), 1):
            rows.append(row)
            if k % 20 == 0 or k == len(jobs):
                print(
                    f"  {k}/{len(jobs)} preparations, {time.time() - t0:.0f} s", file=sys.stderr, flush=True
                )
    summary = [summarise_preps(rows, dim, L) for dim, L, _, _ in cases]
    cpu = sum(r["cpu_s"] for r in rows)
    section = {
        "version": __version__,
        "workers": a.workers,
        "wall_s": round(time.time() - t0, 1),
        "cpu_core_minutes": round(cpu / 60, 2),
        "summary": summary,
        "runs": rows,
    }
    for s in summary:
        f, b = s["fast"], s["fast_before"]
        print(
            f"{s['dim']}D L={s['L']}: median steps per preparation spec {s['spec']['median_steps']:.0f} "
            f"({s['spec']['n']} seeds), fast_before {b['median_steps']:.0f} ({b['median_steps_over_spec']:.2f} of "
            f"spec), fast {f['median_steps']:.0f} ({f['median_steps_over_spec']:.2f} of spec, "
            f"{f['median_steps_over_fast_before']:.2f} of fast_before; {f['n']} seeds each)"
        )
        for k, e in s["ensemble"].items():
            print(
                f"  {k}: fast_before {e['fast_before']['mean']:.4f} +- {e['fast_before']['sem']:.4f}, fast "
                f"{e['fast']['mean']:.4f} +- {e['fast']['sem']:.4f}; change/se {e['change_over_se']:+.2f}, "
                f"KS p {e['ks_p']:.3f}, AD p {e['ad_p']:.3f}"
            )
    print(f"CPU: {section['cpu_core_minutes']:.1f} core-minutes")
    if a.json:
        data = {}
        if os.path.isfile(a.json):
            with open(a.json) as fh:
                data = json.load(fh)
        data["preparations"] = section
        with open(a.json, "w") as fh:
            json.dump(data, fh, indent=1)
        print(f"wrote {a.json} (key 'preparations')")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", default=None, metavar="OUT.json")
    ap.add_argument("--L", type=int, nargs="+", default=[10, 20])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--extra-prep-seeds", type=int, default=150)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--quick", action="store_true", help="L = 8, 6 seeds, no extra preparations")
    ap.add_argument(
        "--preparations", action="store_true", help="compare the Sigma = 0 preparations (see above)"
    )
    a = ap.parse_args(argv)
    if a.preparations:
        return main_preparations(a)
    if a.quick:
        a.L, a.seeds, a.extra_prep_seeds = [8], 6, 0
    jobs = [(L, s, True) for L in a.L for s in range(a.seeds)]
    jobs += [(L, s, False) for L in a.L for s in range(a.seeds, a.seeds + a.extra_prep_seeds)]
    t0 = time.time()
    rows = []
    with ProcessPoolExecutor(a.workers) as ex:
        for k, row in enumerate(ex.map(one_seed, jobs), 1):
            rows.append(row)
            if k % 10 == 0 or k == len(jobs):
                print(f"  {k}/{len(jobs)} runs, {time.time() - t0:.0f} s", file=sys.stderr, flush=True)
    out = {
        "version": __version__,
        "sigma": SIGMA,
        "dim": 2,
        "workers": a.workers,
        "wall_s": round(time.time() - t0, 1),
        "fast_settings": fast_settings("shear", 2, larger_dt=False),
        "fast_settings_larger_dt": fast_settings("shear", 2, larger_dt=True),
        "fast_settings_default": fast_settings("shear", 2),
        "summary": [summarise(rows, L) for L in a.L],
        "runs": rows,
    }
    for s in out["summary"]:
        d, f, q = s["damped"], s["fire"], s["fire_dt04"]
        print(
            f"2D L={s['L']} Sigma={SIGMA}, {s['seeds']} seeds: median steps per gamma_ms sample "
            f"damped {d['median_steps']:.0f}, fire {f['median_steps']:.0f} ({f['median_steps_over_damped']:.2f}), "
            f"fire+dt0.4 {q['median_steps']:.0f} ({q['median_steps_over_damped']:.2f}); max |dgamma|/gamma "
            f"fire {f['max_rel_change']:.1e}, fire+dt0.4 {q['max_rel_change']:.1e}; mean change / SEM "
            f"fire {f['mean_change_over_sem']:.3f}, fire+dt0.4 {q['mean_change_over_sem']:.3f}"
        )
        pp = s["prepare_plain"]
        for name in ("prepare_fast", "prepare_fast_dt04"):
            pf = s[name]
            print(
                f"  preparation: median steps plain {pp['median_steps']:.0f} (max {pp['max_steps']}), {name} "
                f"{pf['median_steps']:.0f} (max {pf['max_steps']}, {pf['n']} seeds; "
                f"{pf['median_steps_over_plain']:.2f}); phi_ms {pp['phi_ms']['mean']:.4f}+-{pp['phi_ms']['sem']:.4f}"
                f" vs {pf['phi_ms']['mean']:.4f}+-{pf['phi_ms']['sem']:.4f}; z_nr {pp['z_nr']['mean']:.3f}+-"
                f"{pp['z_nr']['sem']:.3f} vs {pf['z_nr']['mean']:.3f}+-{pf['z_nr']['sem']:.3f}"
            )
        sm = s["sample_median_steps"]
        print(
            f"  whole sample (preparation + drive), median steps: plain {sm['plain']:.0f}, fast {sm['fast']:.0f}, "
            f"fast with larger_dt {sm['fast_larger_dt']:.0f} ({sm['fast_larger_dt'] / sm['plain']:.3f} of plain; "
            f"the default fast settings)"
        )
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
