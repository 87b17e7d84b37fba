"""``grainshear plan``: a study's predicted uncertainty of Sigma_c, nu and beta/nu and its cost in core-hours;
with ``--target``, the cheapest design that reaches the target.

The prediction fits synthetic studies of the design (its runs per point, its caps) drawn from a scaling form:
a pilot study's (``--from DIR``) or the paper's values with g calibrated on the small study. Costs come from
the pilot's store, else the engine's cost model. Everything is checked before anything is computed or
written.
"""

from __future__ import annotations

import json
import math
import os

from ..atomic import check_writable_file
from ..errors import ParameterError
from .args import add_json_flag, add_seed

__all__ = ["DESCRIPTION", "SUMMARY", "add_arguments", "run"]


#: the line of ``grainshear --help`` that names ``grainshear plan``
SUMMARY = "predict a study's precision and core-hours; propose the cheapest design for a target"

#: what ``grainshear plan --help`` says above the options
DESCRIPTION = (
    "grainshear plan: predict, from synthetic studies of its design fitted as in App. B, the\n"
    "uncertainty a study will give Sigma_c, nu and beta/nu and the core-hours it will cost; with --target,\n"
    "propose the cheapest design (Sigma grid, runs per point for each L, set of L) that reaches it.\n\n"
    "    grainshear plan examples/tiny-2d.toml\n"
    "    grainshear plan study.toml --target sigma_c=0.01,nu=0.3 --write-study proposed.toml\n"
    "    grainshear plan study.toml --budget 500 --from runs/pilot --json"
)


def add_arguments(p) -> None:
    from ..study.planner import DEFAULT_DRAWS, DEFAULT_LEVEL

    p.add_argument("study", metavar="STUDY.toml", help="the study file (runs may be a table keyed by L)")
    p.add_argument(
        "--target",
        metavar="NAME=VALUE,...",
        help="half-widths of the bands to reach, e.g. sigma_c=0.01,nu=0.3,beta_over_nu=0.06",
    )
    p.add_argument(
        "--budget",
        type=float,
        metavar="CORE_HOURS",
        help="instead of --target: the most informative design of the family within this many core-hours "
        "(judged against the paper's quoted errors); with --from, the next batch of the study: where to add "
        "runs, given the runs already in DIR, for this many CPU core-hours",
    )
    p.add_argument(
        "--from",
        dest="pilot",
        metavar="DIR",
        help="a pilot sweep's results directory: its fit gives the scaling form, its store the costs",
    )
    p.add_argument(
        "--draws",
        type=int,
        default=DEFAULT_DRAWS,
        metavar="N",
        help=f"synthetic studies per prediction (default {DEFAULT_DRAWS})",
    )
    p.add_argument(
        "--level",
        type=float,
        default=DEFAULT_LEVEL,
        metavar="P",
        help=f"probability of landing every targeted parameter in its band (default {DEFAULT_LEVEL})",
    )
    add_seed(p, "seed of the synthetic studies (default 0)")
    p.add_argument(
        "--workers", type=int, default=1, metavar="N", help="processes fitting the draws (default 1)"
    )
    p.add_argument(
        "--write-study",
        metavar="PATH",
        help="with --target or --budget: write the proposed design as a study file",
    )
    add_json_flag(p, "print the result as JSON on stdout")


def _check_args(args):
    from ..study.planner import parse_target

    target = parse_target(args.target) if args.target is not None else None
    if args.draws < 2:
        raise ParameterError(f"--draws must be an integer >= 2 (got {args.draws})")
    if args.seed < 0:
        raise ParameterError(f"--seed must be an integer >= 0 (got {args.seed})")
    if not (0.0 < args.level < 1.0):
        raise ParameterError(f"--level must be in (0, 1) (got {args.level:g})")
    if args.workers < 1:
        raise ParameterError(f"--workers must be an integer >= 1 (got {args.workers})")
    if args.budget is not None:
        if target is not None:
            raise ParameterError("give --target or --budget, not both")
        if not (math.isfinite(args.budget) and args.budget > 0):
            raise ParameterError(f"--budget must be a number of core-hours > 0 (got {args.budget:g})")
    if args.write_study is not None:
        if target is None and args.budget is None:
            raise ParameterError("--write-study needs --target or --budget (it writes the proposed design)")
        check_writable_file(args.write_study, "--write-study")
    return target


def _load_pilot(path: str):
    from ..sweep import StoreError, load_results

    if not os.path.isdir(path):
        raise ParameterError(f"--from: {path} is not a directory (give a sweep's results directory)")
    try:
        runs = load_results(path)
    except StoreError as exc:
        raise ParameterError(f"--from: {path} is not a sweep results directory ({exc})") from exc
    if runs.empty:
        raise ParameterError(f"--from: the sweep in {path} holds no finished run")
    return runs


def _fmt(v, spec=".3g") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _predicted_lines(plan) -> list:
    names = {"sigma_c": "Sigma_c", "nu": "nu", "beta_over_nu": "beta/nu"}
    truth = plan.truth.values
    head = f"  {'':8s} {'truth':>8s} {'sd':>8s} {'sd68':>8s} {'bias':>8s}"
    if plan.target is not None:
        head += f" {'target':>8s} {'P(within)':>10s}"
    out = [head]
    for k, label in names.items():
        r = plan.predicted[k]
        line = f"  {label:8s} {truth[k]:8.4g} {_fmt(r['sd']):>8s} {_fmt(r['sd68']):>8s} {_fmt(r['bias'], '+.2g'):>8s}"
        if plan.target is not None:
            line += f" {_fmt(r.get('target')):>8s} {_fmt(r.get('p_within_target'), '.2f'):>10s}"
        out.append(line)
    if plan.target is not None:
        out.append(f"  every targeted parameter within its band: P = {plan.predicted['p_all_within']:.2f}")
    return out


def _cost_lines(plan) -> list:
    if plan.cost_table is None:
        return ["  core-hours: not predicted (" + plan.cost_source + ")"]
    t = plan.cost_table
    out = [
        f"  {'L':>4s} {'Sigma':>8s} {'runs':>6s} {'<value>':>9s} {'censored':>8s} {'core-h':>9s} {'share':>6s}"
    ]
    for r in t.itertuples():
        sig = "prepare" if r.stage == "prepare" else f"{r.sigma:.4g}"
        cens = "" if r.stage == "prepare" else f"{100 * r.censored_fraction:.0f}%"
        mv = "" if r.stage == "prepare" else f"{r.mean_value:.3g}"
        out.append(
            f"  {r.L:4d} {sig:>8s} {r.runs:6d} {mv:>9s} {cens:>8s} {r.core_hours:9.3g} {100 * r.share:5.1f}%"
        )
    per_L = t.groupby("L")["core_hours"].sum()
    out.append("  per L: " + ", ".join(f"L = {L}: {h:.3g}" for L, h in per_L.items()))
    out.append(f"  total: {plan.core_hours:.3g} core-hours ({plan.cost_source})")
    return out


def _text(plan) -> str:
    d = plan.design
    lines = [
        (
            f"study {d.name or '(unnamed)'}: {d.key}, L = {list(d.L)}, {len(d.sigma)} Sigma in "
            f"{min(d.sigma):g}-{max(d.sigma):g}, runs per point {dict(d.runs_per_L)}, {d.n_runs} runs, "
            f"{d.cap_name} = {d.cap:g}"
        ),
        f"predicted from {plan.draws.n} synthetic studies fitted with fit_critical (bootstrap and grid off):",
        *_predicted_lines(plan),
        "cost per (L, Sigma):",
        *_cost_lines(plan),
        "notes:",
        *[f"  - {n}" for n in plan.notes],
    ]
    if plan.proposal is not None:
        p = plan.proposal
        pd_ = p.design
        lines += [
            "",
            (
                f"proposed design (the cheapest of {len(plan.searched)} tried that meets the target with "
                f"P >= {plan.level:g}):"
                if plan.target is not None
                else f"proposed design (the most informative of {len(plan.searched)} tried within the budget):"
            ),
            f"  L = {list(pd_.L)}, runs per point {dict(pd_.runs_per_L)}, {pd_.n_runs} runs",
            f"  Sigma = {list(pd_.sigma)}",
            f"  {pd_.cap_name} = {pd_.cap:g}, max_steps_shear = {pd_.max_steps_shear}",
            *_predicted_lines(p),
            *_cost_lines(p)[-2:],
            *[f"  - {n}" for n in p.notes[1:]],
        ]
    return "\n".join(lines)


def _batch_text(batch, design) -> str:
    names = {"sigma_c": "Sigma_c", "nu": "nu", "beta_over_nu": "beta/nu"}
    lines = [
        f"next batch of {design.name or 'the study'} for {batch.core_hours:.3g} CPU core-hours:",
        "  runs per Sigma after it: " + ", ".join(f"L = {L}: {n}" for L, n in batch.runs_per_L.items()),
        f"  at Sigma = {', '.join(f'{v:g}' for v in batch.sigma)}",
    ]
    if len(batch.added):
        per_L = batch.added.groupby("L").agg(runs=("runs_added", "sum"), hours=("core_hours", "sum"))
        for L, r in per_L.iterrows():
            lines.append(f"  L = {L}: +{int(r.runs)} runs, {r.hours:.3g} core-hours")
    lines.append("  predicted sd (linearised, with a possible correction to scaling), before -> after:")
    for k, label in names.items():
        lines.append(
            f"    {label:8s} {_fmt(batch.sd_before[k])} -> {_fmt(batch.sd_after[k])}"
            f"  (the paper's error {batch.reference[k]:g})"
        )
    lines += ["notes:", *[f"  - {n}" for n in batch.notes]]
    return "\n".join(lines)


def _run_batch(args, design, pilot) -> int:
    from ..study import own_runs
    from ..study.planner.lookahead import plan_batch
    from ..sweep import SweepSpec

    pilot, others = own_runs(SweepSpec.from_toml(args.study), pilot)
    batch = plan_batch(design, pilot, args.budget)
    if others:
        batch.notes.append(
            f"{others} run(s) in {os.path.basename(os.path.normpath(args.pilot))} are not this study's (other "
            "sizes, Sigma, seeds or settings) and were left out, as the report's fit leaves them out"
        )
    if args.write_study is not None:
        from ..atomic import write_text

        Ls = sorted(L for L, n in batch.runs_per_L.items() if n > 0)  # the seeds of each L after the batch
        new = design.with_(
            L=tuple(Ls), runs=tuple(int(batch.runs_per_L[L]) for L in Ls), sigma=tuple(batch.sigma)
        )
        header = (
            f"The next batch proposed by `grainshear plan {os.path.basename(args.study)} --from "
            f"{os.path.basename(os.path.normpath(args.pilot))} --budget {args.budget:g}`: "
            f"{batch.core_hours:.3g} CPU core-hours.\n"
            "Predicted sd after it: " + ", ".join(f"{k} {v:.2g}" for k, v in batch.sd_after.items()) + "."
        )
        write_text(args.write_study, new.to_toml(header))
    if args.json:
        print(json.dumps(batch.to_dict(), indent=2, default=float))
    else:
        print(_batch_text(batch, design))
        if args.write_study is not None:
            print(f"wrote {args.write_study}")
    return 0


def run(args) -> int:
    from ..study.planner import load_design, plan_study

    target = _check_args(args)
    design = load_design(args.study)
    pilot = _load_pilot(args.pilot) if args.pilot is not None else None
    if pilot is not None and args.budget is not None:
        return _run_batch(args, design, pilot)
    plan = plan_study(
        design,
        target=target,
        pilot=pilot,
        draws=args.draws,
        seed=args.seed,
        level=args.level,
        workers=args.workers,
        budget=args.budget,
    )
    if args.write_study is not None and plan.proposal is not None:
        from ..atomic import write_text

        p = plan.proposal
        pred = ", ".join(f"sd({k}) = {p.predicted[k]['sd']:.2g}" for k in ("sigma_c", "nu", "beta_over_nu"))
        how = f"--target {args.target}" if args.target is not None else f"--budget {args.budget:g}"
        met = (
            f"; every targeted parameter within its band with P = {p.predicted['p_all_within']:.2f}"
            if "p_all_within" in p.predicted
            else ""
        )
        header = (
            f"Proposed by `grainshear plan {os.path.basename(args.study)} {how}` "
            f"(seed {args.seed}, {p.draws.n} draws).\n"
            f"Predicted: {pred}{met}; {_fmt(p.core_hours)} core-hours ({p.cost_source}).\n"
            f"Truth: {p.truth.source}."
        )
        write_text(args.write_study, p.design.to_toml(header))
    if args.json:
        print(json.dumps(plan.to_dict(), indent=2))
    else:
        print(_text(plan))
        if args.write_study is not None:
            print(f"wrote {args.write_study}")
    return 0
