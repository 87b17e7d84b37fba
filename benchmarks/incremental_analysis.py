"""Tables, fits and the figure of docs/results/incremental/ from benchmarks/incremental_study.py's output.

python benchmarks/incremental_analysis.py STUDY_DIR DEST [--single docs/results/small-fast/tables/points_shear2d.csv]

Reads STUDY_DIR/increments.csv (one row per path and Sigma step) and STUDY_DIR/single.csv (the single-step
runs of the cost comparison), and the committed single-step points of the same L (the small-fast study:
fast settings, strain cap 3, 20 runs per point). Writes to DEST: increments.csv and single_cost.csv (the raw
tables), points_cumulative.csv, points_step.csv (per-(Sigma, L) statistics of the incremental paths,
``grainshear.analysis.ensemble_stats``), onsets.csv and onset_stats.csv (the flow onset per path and per L),
fits.csv (Sigma_c, nu, beta/nu of each observable from ``fit_critical``, and of the onsets from
``fit_onsets``), cost.csv (core-seconds per (L, packing) of both protocols on the Sigma grid 0.01-0.21) and
incremental.png (``grainshear.plots.fig_incremental``). Units: D = m = p = 1.
"""

import argparse
import os
import shutil
import warnings

import numpy as np
import pandas as pd

from grainshear.analysis import ensemble_stats, fit_critical
from grainshear.analysis.incremental import fit_onsets, flow_onsets, onset_stats, path_observations
from grainshear.plots import fig_incremental, save

SINGLE_GRID_MAX = 0.21
#: windows of the fits: three sizes (7, 10, 14) on a 0.01 grid leave too few points in the paper's windows
#: (X_max <= 0.3 needs >= 14 points), so every fit here scans the wider ones the small-fast report used
FIT_KW = {"X_max": (0.3, 0.5, 1.0)}


def _fit_row(name, source, **kw):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            f = fit_critical(source, **FIT_KW, **kw)
    except Exception as exc:  # noqa: BLE001 - a fit that cannot be made is a row that says why
        return {"observable": name, "note": f"no fit: {exc}"}
    boot = f.bootstrap_err or {}
    return {
        "observable": name,
        "sigma_c": f.sigma_c,
        "sigma_c_err": f.sigma_c_err,
        "sigma_c_lm_err": f.lm_err["sigma_c"],
        "sigma_c_boot_err": boot.get("sigma_c"),
        "nu": f.nu,
        "nu_err": f.nu_err,
        "nu_boot_err": boot.get("nu"),
        "beta_over_nu": f.beta_over_nu,
        "beta_over_nu_err": f.beta_over_nu_err,
        "beta_over_nu_boot_err": boot.get("beta_over_nu"),
        "chi2_per_dof": f.chi2_per_dof,
        "n_points": f.n_points,
        "X_max": f.X_max,
        "L_min": f.L_min,
        "grid_sigma_c": f.grid.sigma_c if f.grid is not None else None,
        "grid_nu": f.grid.nu if f.grid is not None else None,
        "grid_beta_over_nu": f.grid.beta_over_nu if f.grid is not None else None,
        "note": "; ".join(f.warnings)[:400],
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("study")
    ap.add_argument("dest")
    ap.add_argument("--single", default="docs/results/small-fast/tables/points_shear2d.csv")
    ap.add_argument("--n-bootstrap", type=int, default=40)
    a = ap.parse_args()
    os.makedirs(a.dest, exist_ok=True)
    steps = pd.read_csv(os.path.join(a.study, "increments.csv"))
    # paths still running at the deadline are not in the table; a path is whole when it flowed or reached 0.40
    Ls = sorted(steps.L.unique())
    shutil.copy(os.path.join(a.study, "increments.csv"), os.path.join(a.dest, "increments.csv"))
    single_runs = pd.read_csv(os.path.join(a.study, "single.csv")).drop_duplicates(["L", "seed", "sigma"])
    single_runs.to_csv(os.path.join(a.dest, "single_cost.csv"), index=False)

    grid = sorted(steps.sigma.unique())
    obs = path_observations(steps, sigma=grid)
    # a step can end with the plate a little behind where it started (the packing rearranged and the plate
    # slid back against tau): as the study's analysis does (grainshear.study.analysis_input.value_runs),
    # such values are left out of the exponential statistics, and counted
    neg = {v: obs[obs[v] < 0] for v in ("gamma_ms", "delta_gamma_ms")}
    for v, t in neg.items():
        print(f"{len(t)} negative {v} left out: {t[['L', 'seed', 'sigma', v]].to_dict('records')}")
    obs_cum = obs[obs.gamma_ms >= 0].drop(columns="delta_gamma_ms")
    obs_step = obs[obs.delta_gamma_ms >= 0].drop(columns="gamma_ms")
    cum = ensemble_stats(obs_cum, value="gamma_ms")
    per = ensemble_stats(obs_step, value="delta_gamma_ms")
    cum.to_csv(os.path.join(a.dest, "points_cumulative.csv"), index=False)
    per.to_csv(os.path.join(a.dest, "points_step.csv"), index=False)
    on = flow_onsets(steps)
    on.to_csv(os.path.join(a.dest, "onsets.csv"), index=False)
    ost = onset_stats(on)
    ost.to_csv(os.path.join(a.dest, "onset_stats.csv"), index=False)

    single = pd.read_csv(a.single)
    single = single[single.L.isin(Ls) & (single.sigma <= SINGLE_GRID_MAX + 1e-9)]
    lo = float(single.sigma.min())
    rows = [_fit_row("single-step <gamma_ms> (small-fast, 20 runs/point)", single)]
    same = obs_cum[(obs_cum.sigma >= lo - 1e-9) & (obs_cum.sigma <= SINGLE_GRID_MAX + 1e-9)]
    rows.append(_fit_row(f"incremental cumulative <gamma>, Sigma {lo:g}-{SINGLE_GRID_MAX:g}", same,
                         value="gamma_ms", n_bootstrap=a.n_bootstrap))  # fmt: skip
    rows.append(_fit_row("incremental cumulative <gamma>, Sigma 0.01-0.40", obs_cum, value="gamma_ms",
                         n_bootstrap=a.n_bootstrap))  # fmt: skip
    rows.append(_fit_row("incremental per-step <Delta gamma_ms>, Sigma 0.01-0.40", obs_step,
                         value="delta_gamma_ms", n_bootstrap=a.n_bootstrap))  # fmt: skip
    try:
        fo = fit_onsets(ost)
        rows.append({"observable": "incremental flow onset Sigma_f: mean and width per L", **{
            k: fo[k] for k in ("sigma_c", "sigma_c_err", "nu", "nu_err")}, "chi2_per_dof": fo["chi2"] / max(fo["dof"], 1),
            "n_points": 2 * fo["n_L"], "note": f"chi2 = {fo['chi2']:.2f} on {fo['dof']} dof; a = {fo['a']:.3g}, b = {fo['b']:.3g}"})  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - the onset fit needs 3 sizes with a mean and a width
        rows.append({"observable": "incremental flow onset Sigma_f", "note": f"no fit: {exc}"})
    pd.DataFrame(rows).to_csv(os.path.join(a.dest, "fits.csv"), index=False)

    # the cumulative strain against the single-step gamma_ms at the same (Sigma, L), and the fraction of
    # packings flowing there (single step: censored runs; incremental: paths that flowed at or below Sigma)
    cmp = cum.merge(single, on=["sigma", "L"], suffixes=("_incr", "_single"))
    cmp["ratio"] = cmp.mean_incr / cmp.mean_single
    cmp["ratio_err"] = cmp.ratio * np.hypot(
        cmp.mean_err_incr / cmp.mean_incr, cmp.mean_err_single / cmp.mean_single
    )
    cmp["flowed_incr"] = cmp.n_censored_incr / cmp.n_incr
    cmp["flowed_single"] = cmp.n_censored_single / cmp.n_single
    keep = ["sigma", "L", "n_incr", "mean_incr", "mean_err_incr", "n_single", "mean_single", "mean_err_single",
            "ratio", "ratio_err", "flowed_incr", "flowed_single"]  # fmt: skip
    cmp[keep].to_csv(os.path.join(a.dest, "compare_single.csv"), index=False)
    print(cmp[keep].round(4).to_string())

    # cost per (L, packing) on the grid 0.01-0.21: one preparation either way
    cost = []
    for L in Ls:
        s = steps[steps.L == L]
        s = s.assign(cpu_021=s.cpu_seconds.where(s.sigma <= SINGLE_GRID_MAX + 1e-9, 0.0))
        per_path = s.groupby("seed").agg(
            prep=("prepare_cpu_seconds", "first"), to021=("cpu_021", "sum"), full=("cpu_seconds", "sum")
        )
        sr = single_runs[single_runs.L == L]
        per_single = sr.groupby("seed").agg(
            prep=("prepare_cpu_seconds", "first"), runs=("cpu_seconds", "sum")
        )
        both = per_path.join(per_single.rename(columns={"prep": "prep_single"}), how="inner")
        cost.append({
            "L": L,
            "n_paths": len(per_path),
            "incr_cpu_per_packing_to_0.21": float((per_path.prep + per_path.to021).mean()),
            "incr_cpu_per_packing_to_0.21_err": float((per_path.prep + per_path.to021).std(ddof=1) / np.sqrt(len(per_path))),
            "incr_cpu_per_packing_full_path": float((per_path.prep + per_path.full).mean()),
            "n_single_packings": len(per_single),
            "single_cpu_per_packing_21_sigma": float((per_single.prep + per_single.runs).mean()) if len(per_single) else np.nan,
            "paired_ratio_single_over_incr": float(((both.prep_single + both.runs) / (both.prep + both.to021)).mean()) if len(both) else np.nan,
            "n_paired": len(both),
        })  # fmt: skip
    pd.DataFrame(cost).to_csv(os.path.join(a.dest, "cost.csv"), index=False)

    single_pts = single.copy()
    fig = fig_incremental(per, cum[cum.sigma <= 0.40], single_pts, sigma_step=float(steps.sigma_step.iloc[0]))
    save(fig, os.path.join(a.dest, "incremental"), formats=("png",))
    print(pd.DataFrame(rows).drop(columns=["note"], errors="ignore").to_string())
    print(ost.to_string())
    print(pd.DataFrame(cost).to_string())


if __name__ == "__main__":
    main()
