"""Measure and fit the cost model of :mod:`grainshear.engine.cost`, and check it against real sweeps.

    python benchmarks/cost_model.py [--work DIR] [--from SWEEP_DIR ...] [--workers 2]
                                    [--out grainshear/data/cost_model.json]
                                    [--check STUDY.toml ...] [--quick]

1. Calibration: small sweeps of its own (``--work``, default ``runs/cost-calibration``; each is resumable):
   2D simple shear L = 5-14 and 3D L = 3-5 at Sigma from well below to above Sigma_c (fast settings,
   strain_cap 1 so that flowing runs stop early: their cost is per unit strain), the riverbed L = 10-40,
   a damped (spec) subset for the damped relaxation and the spec's preparation, and a dt_factor 0.4 subset
   for the time-step exponent. ``--from`` adds existing sweep directories (any study) to the data.
2. Fit, per geometry and dimension (least squares in log steps, then one factor so that the summed
   prediction equals the summed measurement over the data: the study cost is a sum, so the mean matters):
   steps per unit strain ``a L^b Sigma^c`` of MS-seeking runs (with the final relaxation ``a L^b`` of each
   finish, fitted jointly) and of flowing runs (censored at the cap); preparation steps ``a L^b`` per kind
   (spec, fire, fast; also from the "preparations" of benchmarks/steps.json); ns per grain-step from
   benchmarks/engine.json; a fixed overhead per task (task time beyond the engine's).
3. ``--check``: run each study file (``grainshear sweep`` into ``--work``, as a process), then compare the
   predicted core-hours (with the runs' measured strains, and with the crude guess) with the CPU seconds the
   sweep took (user + system of every process, from getrusage: honest on a loaded machine, where wall time
   is not). The per-task and per-sweep overheads are fitted the same way on the calibration sweeps.

Writes the model (JSON) to ``--out``; the checks go into it under "checks".
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

from grainshear import __version__  # noqa: E402 - after the sys.path line above
from grainshear.engine.cost import CostModel, _key, n_grains, prepare_kind, study_core_hours  # noqa: E402
from grainshear.params import fast_settings  # noqa: E402

#: the calibration studies: (name, study dict); seeds from 500 up, apart from the usual 0-based studies
CALIBRATION = {
    "shear2d-fast": {
        "geometry": "shear", "dim": 2, "L": [5, 7, 10, 14], "sigma": [0.06, 0.09, 0.12, 0.15, 0.19],
        "runs": 4, "params": {"strain_cap": 1.0, **fast_settings("shear", 2)},
    },
    "shear3d-fast": {
        "geometry": "shear", "dim": 3, "L": [3, 4, 5], "sigma": [0.06, 0.09, 0.12, 0.16],
        "runs": 4, "params": {"strain_cap": 1.0, **fast_settings("shear", 3)},
    },
    "riverbed-fast": {
        "geometry": "riverbed", "L": [10, 20, 40], "sigma": [0.3, 0.38, 0.45, 0.55],
        "runs": 3, "params": {"delta_cap": 5.0, **fast_settings("riverbed", 2)},
    },
    "shear2d-spec": {
        "geometry": "shear", "dim": 2, "L": [5, 7, 10], "sigma": [0.08, 0.16], "runs": 3,
        "params": {"strain_cap": 1.0},
    },
    "shear3d-spec": {
        "geometry": "shear", "dim": 3, "L": [3, 4], "sigma": [0.08, 0.16], "runs": 3,
        "params": {"strain_cap": 1.0},
    },
    "riverbed-spec": {
        "geometry": "riverbed", "L": [10, 20], "sigma": [0.3, 0.5], "runs": 2, "params": {"delta_cap": 5.0},
    },
    "shear2d-dt04": {
        "geometry": "shear", "dim": 2, "L": [7, 10], "sigma": [0.09, 0.16], "runs": 3,
        "params": {"strain_cap": 1.0, **fast_settings("shear", 2, larger_dt=True)},
    },
}  # fmt: skip
QUICK = {"shear2d-fast": {**CALIBRATION["shear2d-fast"], "L": [5, 7], "sigma": [0.08, 0.16], "runs": 2}}


def _spec(name, d):
    from grainshear.sweep import SweepSpec

    return SweepSpec.from_dict({"name": name, "base_seed": 500, **d})


def _toml(name, d) -> str:
    import tomli_w

    return tomli_w.dumps({"name": name, "base_seed": 500, **d})


def run_study(study_toml, out, workers) -> dict:
    """Run ``grainshear sweep STUDY --out OUT`` as a process; its CPU seconds (user + system of the command
    and every process it started: the Dask scheduler and workers, the engine) from getrusage. A directory
    already complete keeps the CPU seconds recorded when it was run (``OUT/cpu.json``)."""
    import resource
    import subprocess

    record = os.path.join(out, "cpu.json")
    if os.path.isfile(record):
        with open(record) as fh:
            return json.load(fh)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.time()
    cmd = [
        sys.executable,
        "-m",
        "grainshear.cli",
        "sweep",
        study_toml,
        "--out",
        out,
        "--workers",
        str(workers),
    ]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env={**os.environ, "PYTHONPATH": ROOT})  # fmt: skip
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    rec = {"cpu_seconds": cpu, "wall_seconds": time.time() - t, "workers": workers}
    with open(record, "w") as fh:
        json.dump(rec, fh)
    print(f"  {os.path.basename(out)}: {cpu:.1f} CPU s, {rec['wall_seconds']:.0f} s wall", flush=True)
    return rec


def load_dir(out) -> tuple:
    from grainshear.sweep import load_preps, load_results

    runs = load_results(out)
    preps = load_preps(out)
    return runs, preps


def _loglin(X, y):
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    return coef


def _calibrated(pred, obs) -> float:
    """The factor that makes the summed prediction equal the summed measurement."""
    return float(np.sum(obs) / np.sum(pred))


def fit_drive(runs) -> dict:
    """Per geometry/dim: the MS-seeking rate with each finish's relaxation, and the flowing rate."""
    from scipy.optimize import least_squares

    out = {}
    for (geom, dim), g in runs.groupby(["geometry", "dim"]):
        key = _key(geom, int(dim))
        obs_col = "delta_ms" if geom == "riverbed" else "gamma_ms"
        dt = g["param_dt_factor"].astype(float)
        g = g[np.isclose(dt, 0.1)]
        ms = g[(g.status == "ms") & (g[obs_col].abs() > 0)]
        flow = g[g.status == "strain_cap"]
        L = ms.L.astype(float).to_numpy()
        S = ms.sigma.astype(float).clip(lower=1e-3).to_numpy()
        x = ms[obs_col].abs().astype(float).to_numpy()
        steps = ms.steps.astype(float).to_numpy()
        fin = ms["param_finish"].to_numpy()
        finishes = sorted(set(fin))

        def model(p, L=L, S=S, x=x, fin=fin, finishes=finishes):
            a, b, c = np.exp(p[0]), p[1], p[2]
            rate = a * L**b * S**c
            relax = np.zeros_like(L)
            for k, f in enumerate(finishes):
                m = fin == f
                relax[m] = np.exp(p[3 + 2 * k]) * L[m] ** p[4 + 2 * k]
            return rate * x + relax

        p0 = [np.log(np.median(steps / np.maximum(x, 1e-3))), 1.0, 0.0] + [
            np.log(np.median(steps)),
            1.0,
        ] * len(finishes)
        fit = least_squares(lambda p, steps=steps: np.log(model(p)) - np.log(steps), p0)
        p = fit.x
        k = _calibrated(model(p), steps)
        d = {
            "ms": {"a": float(np.exp(p[0]) * k), "b": float(p[1]), "c": float(p[2]), "n": len(ms)},
            "relax": {
                f: {
                    "a": float(np.exp(p[3 + 2 * i]) * k),
                    "b": float(p[4 + 2 * i]),
                    "n": int((fin == f).sum()),
                }
                for i, f in enumerate(finishes)
            },
            "rms_log_error_ms": float(np.sqrt(np.mean(fit.fun**2))),
        }
        if len(flow) >= 3:
            Lf = flow.L.astype(float).to_numpy()
            Sf = flow.sigma.astype(float).to_numpy()
            rate = flow.steps.astype(float).to_numpy() / flow[obs_col].abs().astype(float).to_numpy()
            # an exponent is fitted only where its variable varies: with one L the MS law's L exponent
            # stands in, with one Sigma none
            fit_b, fit_c = len(set(Lf)) >= 2, len(set(Sf)) >= 2
            y = np.log(rate) - (0.0 if fit_b else d["ms"]["b"] * np.log(Lf))
            cols = [np.ones_like(Lf)] + ([np.log(Lf)] if fit_b else []) + ([np.log(Sf)] if fit_c else [])
            c = list(_loglin(np.column_stack(cols), y))
            a0 = c.pop(0)
            bf = c.pop(0) if fit_b else d["ms"]["b"]
            cf = c.pop(0) if fit_c else 0.0
            pred = np.exp(a0) * Lf**bf * Sf**cf
            kf = _calibrated(pred, rate)
            d["flow"] = {"a": float(np.exp(a0) * kf), "b": float(bf), "c": float(cf), "n": len(flow),
                         "L": sorted({int(v) for v in Lf}), "b_fitted": fit_b}  # fmt: skip
            d["rms_log_error_flow"] = float(np.sqrt(np.mean((np.log(pred) - np.log(rate)) ** 2)))
        else:  # no flowing run measured: the MS rate stands in
            d["flow"] = dict(d["ms"], n=0, b_fitted=False)
        out[key] = d
    return out


def fit_prepare(preps, bench_rows) -> dict:
    """steps = a L^b per geometry/dim and kind, on per-L means (a study pays the mean)."""
    rows = []
    for _, r in preps.iterrows():
        if r.status != "ms":
            continue
        p = json.loads(r.params) if isinstance(r.get("params"), str) else None
        rows.append((r.geometry, int(r.dim), int(r.L), r["kind"], float(r.steps)))
    for r in bench_rows:
        kind = {"spec": "spec", "fast_before": "fire", "fast": "fast"}[r["variant"]]
        rows.append(("shear", r["dim"], r["L"], kind, float(r["steps"])))
    del p
    out = {}
    for geom, dim, kind in sorted({(g, d, k) for g, d, _, k, _ in rows}):
        sel = [(L, s) for g, d, L, k, s in rows if (g, d, k) == (geom, dim, kind)]
        Ls = sorted({L for L, _ in sel})
        means = np.array([np.mean([s for L2, s in sel if L2 == L]) for L in Ls])
        if len(Ls) == 1:
            law = {"a": float(means[0] / Ls[0] ** 2), "b": 2.0}  # one size: L^2 assumed
        else:
            X = np.column_stack([np.ones(len(Ls)), np.log(Ls)])
            c = _loglin(X, np.log(means))
            law = {"a": float(np.exp(c[0])), "b": float(c[1])}
        law.update(n=len(sel), L=[int(v) for v in Ls], mean_steps=[float(v) for v in means])
        out.setdefault(_key(geom, dim), {})[kind] = law
    return out


def fit_dt_exponent(runs, drive) -> float | None:
    from grainshear.engine.cost import _power

    obs_rows = runs[(runs.status == "ms") & ~np.isclose(runs["param_dt_factor"].astype(float), 0.1)]
    ratios, dts = [], []
    for _, r in obs_rows.iterrows():
        d = drive.get(_key(r.geometry, int(r.dim)))
        if d is None:
            continue
        x = abs(float(r.gamma_ms if r.geometry != "riverbed" else r.delta_ms))
        fin = r.param_finish
        pred = _power(d["ms"], r.L, r.sigma) * x + _power(d["relax"].get(fin, d["relax"].get("fire")), r.L)
        ratios.append(float(r.steps) / pred)
        dts.append(float(r.param_dt_factor))
    if not ratios:
        return None
    return float(np.log(statistics.median(ratios)) / np.log(statistics.median(dts) / 0.1))


def ns_table() -> dict:
    with open(os.path.join(HERE, "engine.json")) as fh:
        eng = json.load(fh)
    out = {}
    for c in eng["cases"]:
        if c.get("ns_per_grain_step") is None:
            continue
        geom = c.get("geometry") or "shear"
        out.setdefault(_key(geom, c["dim"]), []).append([int(c["N"]), float(c["ns_per_grain_step"])])
    return {k: sorted(v) for k, v in out.items()}, eng.get("machine", {})


def overheads(calib, model_data) -> dict:
    """The CPU seconds beyond the engine's steps: per run, per preparation and per sweep (the Dask cluster's
    start and stop), by non-negative least squares over the calibration sweeps' measured CPU seconds."""
    from scipy.optimize import nnls

    m = CostModel(dict(model_data, overhead_seconds={}))
    rows, y = [], []
    for out, cpu in calib:
        runs, preps = load_dir(out)
        engine = sum(
            m.core_seconds(float(r.steps), r.geometry, int(r.dim), int(r.L)) for _, r in runs.iterrows()
        )
        engine += sum(
            m.core_seconds(float(r.steps), r.geometry, int(r.dim), int(r.L)) for _, r in preps.iterrows()
        )
        rows.append([len(runs), len(preps), 1.0])
        y.append(cpu["cpu_seconds"] - engine)
    if not rows:
        return {"run": 0.0, "prepare": 0.0, "sweep": 0.0}
    coef, _ = nnls(np.asarray(rows, float), np.asarray(y, float))
    return {"run": float(coef[0]), "prepare": float(coef[1]), "sweep": float(coef[2])}


def measured_ns(runs) -> dict:
    """ns per grain-step of the calibration runs themselves (engine wall seconds / steps / N), for the record."""
    out = {}
    for (geom, dim), g in runs.groupby(["geometry", "dim"]):
        g = g[(g.steps > 0) & (g.wall_seconds > 0)]
        N = np.array([n_grains(geom, int(dim), int(L)) for L in g.L])
        out[_key(geom, int(dim))] = float(np.median(g.wall_seconds * 1e9 / (g.steps.astype(float) * N)))
    return out


def measured_cpu(out) -> dict:
    from grainshear.sweep import load_preps, load_results

    runs, preps = load_results(out), load_preps(out)
    return {
        "run_seconds": float(runs.task_seconds.sum()),
        "prepare_seconds": float(preps.task_seconds.sum()),
        "core_hours": float(runs.task_seconds.sum() + preps.task_seconds.sum()) / 3600.0,
        "runs": runs,
    }


def check(study, work, workers, model) -> dict:
    from grainshear.sweep import SweepSpec, load_results

    spec = SweepSpec.from_toml(study)
    out = os.path.join(work, "check-" + (spec.name or os.path.splitext(os.path.basename(study))[0]))
    cpu = run_study(study, out, workers)
    measured = cpu["cpu_seconds"] / 3600.0
    with_values = study_core_hours(spec, load_results(out), model=model)
    guess = study_core_hours(spec, None, model=model)
    res = {
        "study": os.path.relpath(study, ROOT) if os.path.abspath(study).startswith(ROOT) else study,
        "runs": with_values["runs"],
        "measured_core_hours": measured,
        "measured_wall_seconds": cpu["wall_seconds"],
        "workers": workers,
        "predicted_core_hours_with_values": with_values["core_hours"],
        "predicted_core_hours_guess": guess["core_hours"],
        "ratio_with_values": with_values["core_hours"] / measured,
        "ratio_guess": guess["core_hours"] / measured,
    }
    print(
        f"check {res['study']}: measured {3600 * measured:.1f} CPU s, predicted "
        f"{3600 * res['predicted_core_hours_with_values']:.1f} with the runs' strains "
        f"(ratio {res['ratio_with_values']:.2f}), {3600 * res['predicted_core_hours_guess']:.1f} guessed "
        f"(ratio {res['ratio_guess']:.2f})",
        flush=True,
    )
    return res


def paper_sigma_c() -> dict:
    import tomllib

    with open(os.path.join(ROOT, "grainshear", "data", "paper-values.toml"), "rb") as fh:
        pv = tomllib.load(fh)
    return {
        "shear/2": pv["simple_shear_2d"]["sigma_c"]["value"],
        "shear/3": pv["simple_shear_3d"]["sigma_c"]["value"],
        "riverbed/2": pv["riverbed_2d"]["sigma_c"]["value"],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", default=os.path.join(ROOT, "runs", "cost-calibration"))
    ap.add_argument("--from", dest="dirs", nargs="*", default=[], metavar="SWEEP_DIR")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=os.path.join(ROOT, "grainshear", "data", "cost_model.json"))
    ap.add_argument("--check", nargs="*", default=[], metavar="STUDY.toml")
    ap.add_argument("--no-calibration", action="store_true", help="fit from --from directories only")
    ap.add_argument("--quick", action="store_true", help="one small calibration study")
    a = ap.parse_args(argv)
    import pandas as pd

    dirs = list(a.dirs)
    calib = []  # (directory, its CPU record) of the sweeps run here
    if not a.no_calibration:
        os.makedirs(a.work, exist_ok=True)
        for name, d in (QUICK if a.quick else CALIBRATION).items():
            out = os.path.join(a.work, name)
            toml = os.path.join(a.work, f"{name}.toml")
            with open(toml, "w") as fh:
                fh.write(_toml(name, d))
            cpu = run_study(toml, out, a.workers)
            dirs.append(out)
            calib.append((out, cpu))
    all_runs, all_preps = [], []
    for d in dirs:
        runs, preps = load_dir(d)
        from grainshear.params import params_from_dict

        kinds = {}
        for _, r in preps.iterrows():
            kinds[r.prep_id] = None
        preps = preps.copy()
        # the kind of each preparation, from the parameters of a run that used it
        for _, r in runs.iterrows():
            p = {k[6:]: v for k, v in r.items() if k.startswith("param_") and not pd.isna(v)}
            p.update(geometry=r.geometry, L=int(r.L), sigma=float(r.sigma))
            if r.geometry != "riverbed":
                p["dim"] = int(r.dim)
            p = {k: v for k, v in p.items() if not (isinstance(v, float) and np.isnan(v))}
            try:
                kinds[r.prep_id] = prepare_kind(params_from_dict(p))
            except Exception as exc:  # noqa: BLE001 - a run of a parameter set this version cannot build
                print(f"  (skipped the preparation of {r.task_id}: {exc})", file=sys.stderr)
        preps["kind"] = preps.prep_id.map(kinds)
        all_runs.append(runs)
        all_preps.append(preps[preps.kind.notna()])
    runs = pd.concat(all_runs, ignore_index=True)
    preps = pd.concat(all_preps, ignore_index=True)
    bench = []
    steps_json = os.path.join(HERE, "steps.json")
    if os.path.isfile(steps_json):
        with open(steps_json) as fh:
            bench = json.load(fh).get("preparations", {}).get("runs", [])
    ns, machine = ns_table()
    drive = fit_drive(runs)
    data = {
        "version": __version__,
        "machine": machine,
        "produced_by": "benchmarks/cost_model.py",
        "sources": [os.path.relpath(d, ROOT) if d.startswith(ROOT) else d for d in dirs],
        "runs": len(runs),
        "preparations": len(preps),
        "reference_dt_factor": 0.1,
        "prepare": fit_prepare(preps, bench),
        "drive": drive,
        "ns_per_grain_step": ns,
        "sigma_c": paper_sigma_c(),
        "typical_strain": {
            _key(g, int(dm)): float(
                grp[grp.status == "ms"]["delta_ms" if g == "riverbed" else "gamma_ms"].abs().median()
            )
            for (g, dm), grp in runs.groupby(["geometry", "dim"])
        },
    }
    dt_exp = fit_dt_exponent(runs, drive)
    data["dt_exponent"] = dt_exp if dt_exp is not None else -1.0
    data["dt_exponent_measured"] = dt_exp is not None
    data["overhead_seconds"] = overheads(calib, data)
    data["calibration_cpu"] = {os.path.basename(d): c for d, c in calib}
    data["ns_per_grain_step_measured_here"] = measured_ns(runs)
    model = CostModel(data)
    data["checks"] = [check(s, a.work, a.workers, model) for s in a.check]
    with open(a.out, "w") as fh:
        json.dump(data, fh, indent=1)
    print(f"wrote {a.out}: {len(runs)} runs, {len(preps)} preparations")
    for k, d in drive.items():
        print(
            f"  {k}: ms {d['ms']['a']:.3g} L^{d['ms']['b']:.2f} S^{d['ms']['c']:.2f} per strain, flow "
            f"{d['flow']['a']:.3g} L^{d['flow']['b']:.2f} S^{d['flow']['c']:.2f}; relax "
            + ", ".join(f"{f} {r['a']:.3g} L^{r['b']:.2f}" for f, r in d["relax"].items())
        )
    for k, d in data["prepare"].items():
        print(f"  prepare {k}: " + ", ".join(f"{kind} {v['a']:.3g} L^{v['b']:.2f}" for kind, v in d.items()))
    print(f"  dt exponent {data['dt_exponent']:.2f}; overhead {data['overhead_seconds']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
