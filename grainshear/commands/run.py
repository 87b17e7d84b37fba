"""``grainshear run``: prepare one packing and drive it to the next MS packing (one sample of gamma_ms).

grainshear run --dim 2 --L 10 --sigma 0.12 --seed 3 --out runs/x --json
grainshear run --from runs/x/initial.npz --sigma 0.15 --out runs/y
grainshear run --geometry riverbed --L 40 --sigma 0.35 --seed 2 --out runs/r --json
grainshear run --dim 3 --L 4 --seed 1 --prepare-only --out runs/p
grainshear run --L 10 --protocol incremental --sigma-step 0.01 --sigma 0.2 --out runs/i --json

--protocol incremental raises Sigma in steps of --sigma-step up to --sigma on one packing, each step run to
MS, until a step flows to its cap (grainshear.protocols.incremental); --json then lists the steps under
"increments", final.npz is the last step's end state and OUT/steps/step_K.npz each step's.

--sigma has no default: a driven run (with or without --from) needs it; --prepare-only does not (the
preparation is at Sigma = 0 whatever --sigma says).

grainshear run --L 40 --sigma 0.12 --seed 3 --out runs/long --checkpoint-every 60
grainshear run --resume runs/long

--checkpoint-every S saves the state of the running stage (preparation, then driven run) every S seconds
into OUT (checkpoint-prepare.npz, checkpoint-shear.npz; OUT/initial.npz as soon as the preparation ends);
--resume OUT continues a run that was killed from its last checkpoint, with the settings it was started
with, and ends with the same gamma_ms, steps and bits as an uninterrupted run. The checkpoints are deleted
when the run finishes.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time

from ..errors import ParameterError
from ..params import GEOMETRIES, PREPARATION_FIELDS, describe, fast_settings, params_class, params_from_dict
from ..params.checks import Choice
from .args import add_json_flag, add_quiet_flag, add_seed, note

#: the fields with flags of their own (above the generated ones)
_OWN_FLAGS = ("dim", "L", "sigma")


def _param_fields() -> dict:
    """{name: (type, metavar, help)} of every settable model parameter of every geometry, the help from the
    parameter definitions (:func:`grainshear.params.describe`: meaning, unit, allowed range, default; where
    the geometries differ, each one's)."""
    per = {}  # name -> {geometry: field}
    for geometry in GEOMETRIES:
        for f in params_class(geometry).checked_fields():
            if f.name not in _OWN_FLAGS:
                per.setdefault(f.name, {})[geometry] = f
    out = {}
    for name, by_geom in per.items():
        first = next(iter(by_geom.values()))
        lines = {g: describe(f).split("; ") for g, f in by_geom.items()}
        # meaning [unit]; range; default -- each part once where every geometry agrees
        parts = []
        for k in range(3):
            texts = {g: ln[k] if k < 2 else ln[-1] for g, ln in lines.items()}
            if len(set(texts.values())) == 1:
                parts.append(next(iter(texts.values())))
            elif k == 2:
                parts.append(
                    "default " + ", ".join(f"{t.removeprefix('default ')} ({g})" for g, t in texts.items())
                )
            else:
                parts.append(", ".join(f"{t} ({g})" for g, t in texts.items()))
        only = "" if len(by_geom) == len(GEOMETRIES) else f" [{', '.join(by_geom)} only]"
        typ = (
            type(first.default)
            if first.default is not None
            else (str if isinstance(first.metadata.get("check"), Choice) else float)
        )
        metavar = {int: "N", float: "X", str: "NAME"}.get(typ, "X")
        out[name] = (typ, metavar, ("; ".join(parts) + only).replace("%", "%%"))
    return out


#: the line of ``grainshear --help`` that names ``grainshear run``
SUMMARY = "prepare a packing and shear it to the next MS packing"


def add_arguments(p) -> None:
    p.add_argument("--geometry", default="shear", help="shear (default) or riverbed")
    p.add_argument("--dim", type=int, default=None, help="2 or 3 (default 2; riverbed: 2)")
    p.add_argument("--L", type=int, default=None, help="box edge in D (integer; default 10)")
    p.add_argument(
        "--sigma",
        type=float,
        default=None,
        help="Sigma = tau/p (riverbed: Sigma' = B v0/(m g')), dimensionless, in [0, 10]; required for a "
        "driven run (also with --from), not with --prepare-only",
    )
    add_seed(p, "seed of the random initial placement (default 0)")
    p.add_argument("--out", default=None, help="directory for initial.npz, final.npz and result.json")
    p.add_argument(
        "--from",
        dest="from_packing",
        default=None,
        metavar="PACKING.npz",
        help="shear this Sigma = 0 packing instead of preparing one",
    )
    p.add_argument("--prepare-only", action="store_true", help="stop after the preparation")
    p.add_argument(
        "--checkpoint-every",
        type=float,
        default=None,
        metavar="S",
        help="save the running stage's state every S seconds (> 0) into --out, to --resume after a kill",
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="DIR",
        help="continue the run started in DIR with --checkpoint-every from its last checkpoint (no other "
        "flags but --json and --quiet)",
    )
    p.add_argument(
        "--fast",
        action="store_true",
        help="use the fast settings (FIRE finish; dt_factor 0.4; in 2D simple "
        "shear the fast preparation: pushed placement at phi0 0.6; see grainshear.params.fast_settings); "
        "explicit model flags still win",
    )
    add_json_flag(p)
    add_quiet_flag(p)
    p.add_argument(
        "--frames-every-steps",
        type=int,
        default=None,
        metavar="K",
        help="record a frame of the driven stage every K steps (a multiple of n_check) into OUT/frames",
    )
    p.add_argument(
        "--frames-every-strain",
        type=float,
        default=None,
        metavar="DG",
        help="record a frame each time the strain passes a multiple of DG",
    )
    p.add_argument(
        "--log",
        default=None,
        metavar="CSV",
        help="write a log CSV of the driven stage (step, strain, residual, steps/s); with frames, "
        "OUT/log.csv by default",
    )
    g = p.add_argument_group("model parameters (spec defaults; units D = m = p = 1, riverbed D = m = g' = 1)")
    for name, (typ, metavar, text) in _param_fields().items():
        g.add_argument(
            f"--{name.replace('_', '-')}",
            dest=f"param_{name}",
            type=typ,
            default=None,
            metavar=metavar,
            help=text,
        )


def _build_params(args, packing=None):
    d = {"geometry": args.geometry}
    if packing is not None:
        d["geometry"] = packing.meta.get("geometry", args.geometry)
        d["dim"], d["L"] = packing.dim, int(round(packing.L))
        d.update(
            {
                k: v
                for k, v in (packing.meta.get("params") or {}).items()
                if k
                not in ("geometry", "sigma", "dim", "L", "protocol", "sigma_step")  # the protocol: as asked
            }
        )
        if (args.dim is not None and args.dim != d["dim"]) or (args.L is not None and args.L != d["L"]):
            raise ParameterError(f"--dim/--L contradict the packing (dim={d['dim']}, L={d['L']})")
    else:
        if args.dim is not None:
            d["dim"] = args.dim
        if args.L is not None:
            d["L"] = args.L
    if args.sigma is not None:
        d["sigma"] = args.sigma
    if getattr(args, "fast", False):
        fast = fast_settings(d["geometry"], d.get("dim") or 2)
        if packing is not None:
            for name in PREPARATION_FIELDS:  # the packing is prepared already
                fast.pop(name, None)
        d.update(fast)
    for key, val in vars(args).items():
        if key.startswith("param_") and val is not None:
            d[key[6:]] = val
    if d["geometry"] == "riverbed":
        d.pop("dim", None) if d.get("dim") in (None, 2) else None
    cls_fields = {f.name for f in dataclasses.fields(params_class(d["geometry"])) if f.init}
    extra = sorted(k for k in d if k not in cls_fields and k != "geometry")
    if extra:
        raise ParameterError(f"parameter(s) {', '.join(extra)} do not apply to geometry {d['geometry']!r}")
    return params_from_dict(d)


class _ProgressLine:
    """One updating line on a terminal: stage, steps, order parameter, residual, speed of the engine."""

    def __init__(self, stream):
        self.stream = stream
        self.t0 = time.time()

    def __call__(self, pr):
        name = {"prepare": "preparing", "shear": "shearing"}.get(pr.stage, pr.stage)
        self.stream.write(
            f"\r{name}: step {pr.step:>10d}  value {pr.value:10.5g}  residual {pr.residual:9.2e}"
            f"  |v|max {pr.max_speed:9.2e}  {pr.steps_per_second:9.3g} steps/s   "
        )
        self.stream.flush()
        if pr.done:
            self.stream.write("\n")


#: the flags --resume takes from the run's own settings (any of them given with --resume is refused)
_RESUME_ALONE = ("from_packing", "prepare_only", "checkpoint_every", "fast", "dim", "L", "sigma", "log")


def _check_resume_flags(args) -> None:
    """--resume takes the run's own settings: refuse the flags that would contradict them."""
    given = [f"--{k.replace('_', '-')}" for k in _RESUME_ALONE if getattr(args, k, None) not in (None, False)]
    given += [
        f"--{k[6:].replace('_', '-')}"
        for k, v in vars(args).items()
        if k.startswith("param_") and v is not None
    ]
    if args.out is not None and os.path.abspath(args.out) != os.path.abspath(args.resume):
        given.append("--out")
    if given:
        raise ParameterError(f"--resume takes the run's own settings: drop {', '.join(sorted(given))}")


def run(args) -> int:
    from ..io import load_packing
    from ..rundir import resume_run, run_to_dir

    progress = None if args.quiet or not sys.stderr.isatty() else _ProgressLine(sys.stderr)
    announce = None if args.quiet else _announce
    if getattr(args, "resume", None) is not None:
        _check_resume_flags(args)
        outcome = resume_run(args.resume, progress=progress, announce=announce)
    else:
        packing = None
        if args.from_packing is not None:
            try:
                packing = load_packing(args.from_packing)
            except ParameterError as exc:
                raise ParameterError(f"--from: {exc}") from None
        params = _build_params(args, packing)
        if args.seed < 0:
            raise ParameterError(f"--seed must be a non-negative integer (got {args.seed})")
        if args.sigma is None and not args.prepare_only:
            raise ParameterError(
                "--sigma is required for a driven run (Sigma = tau/p, riverbed Sigma', in [0, 10]); "
                "give --sigma, or --prepare-only to stop after the Sigma = 0 preparation"
            )
        outcome = run_to_dir(
            params,
            args.out,
            seed=args.seed,
            packing=packing,
            packing_path=args.from_packing,
            prepare_only=args.prepare_only,
            checkpoint_every=args.checkpoint_every,
            frames_every_steps=args.frames_every_steps,
            frames_every_strain=args.frames_every_strain,
            log=args.log,
            progress=progress,
            announce=announce,
        )
    _print(outcome, args.json)
    return 1 if outcome.prepare_failed else 0


def _announce(message: str) -> None:
    note("run", message)


def _print(outcome, as_json: bool) -> None:
    result, rec = outcome.result, outcome.record
    if as_json:
        print(json.dumps(rec, default=float))
    elif result is not None and hasattr(result, "increments"):
        flow = f"flowed at Sigma = {result.sigma_flow:g}" if result.censored else "no step flowed"
        print(
            f"{result.observable} = {result.value:.10g} at Sigma = {result.sigma_reached:g} ({result.status}, "
            f"{len(result.increments)} steps of {result.sigma_step:g}, {flow}; {result.steps} steps, "
            f"{result.wall_seconds:.2f} s)"
        )
    elif result is not None:
        print(
            f"{result.observable} = {result.value:.10g}  ({result.status}, {result.steps} steps, "
            f"{result.wall_seconds:.2f} s; phi_ms = {result.phi_ms:.4f})"
        )
    else:
        print(
            f"prepared: converged={rec['prepare_converged']}, {rec['prepare_steps']} steps, "
            f"phi = {rec['phi_0']:.4f}"
        )
