"""A cost model of runs and studies: steps per preparation, steps per unit strain, core-seconds per step.

Measured by ``benchmarks/cost_model.py`` (calibration sweeps of its own, or sweep directories given to it)
and stored as package data (``grainshear/data/cost_model.json``); numba-free, so a planner can load it
anywhere. Every fitted law is a power law in L (and Sigma) per geometry, dimension and regime:

- preparation: ``steps = a L^b``, per kind of preparation ("spec": random sequential addition and damped
  dynamics; "fire": the same with the FIRE finish; "fast": the fast settings' pushed placement and FIRE);
- driven stage: ``steps = r(L, Sigma) * strain + t(L)``, the steps per unit strain ``r = a L^b Sigma^c`` of
  the MS-seeking regime (runs that end at an MS packing) or of flowing runs (censored at a cap), and the
  final relaxation ``t = a L^b`` per finish ("fire" or "damped"); "strain" is the order parameter (gamma,
  or the riverbed's mean displacement delta in D);
- time step: steps scale as ``(dt_factor / 0.1)^dt_exponent`` (``dt_exponent`` -1 when not measured: the
  physical time of a run does not depend on dt);
- cost of a step: ``ns_per_grain_step`` of ``benchmarks/engine.json`` (nanoseconds per grain and step on
  the machine that measured it), interpolated in log N, and a fixed overhead per task (seconds).

Units: steps are engine steps; seconds are CPU (core) seconds of the machine in the model's ``machine``.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError

#: the package data file of the model
DEFAULT_PATH = os.path.join(os.path.dirname(os.path.dirname(__file__)), "data", "cost_model.json")
#: the dt_factor the step laws were measured at
REFERENCE_DT = 0.1
PREPARE_KINDS = ("spec", "fire", "fast")


def _key(geometry: str, dim: int) -> str:
    return f"{geometry}/{2 if geometry == 'riverbed' else int(dim)}"


def n_grains(geometry: str, dim: int, L: int) -> int:
    """Grains of a system: L^dim in simple shear, 5 L in the riverbed."""
    return 5 * int(L) if geometry == "riverbed" else int(L) ** int(dim)


def _power(law: dict, L: float, sigma: float | None = None) -> float:
    v = law["a"] * float(L) ** law["b"]
    if sigma is not None and law.get("c"):
        v *= max(float(sigma), 1e-3) ** law["c"]
    return v


@dataclass
class CostModel:
    """The fitted laws (see the module docstring); build with :func:`load_cost_model`."""

    data: dict = field(repr=False)
    path: str = ""

    def _get(self, section: str, geometry: str, dim: int) -> dict:
        key = _key(geometry, dim)
        try:
            return self.data[section][key]
        except KeyError:
            have = ", ".join(sorted(self.data.get(section, {})))
            raise ParameterError(f"the cost model has no {section} law for {key} (it has: {have})") from None

    def dt_scale(self, dt_factor: float) -> float:
        """Factor on steps at ``dt_factor`` relative to dt_factor 0.1."""
        if not dt_factor > 0:
            raise ParameterError(f"dt_factor must be > 0 (got {dt_factor!r})")
        return (float(dt_factor) / REFERENCE_DT) ** self.data.get("dt_exponent", -1.0)

    def prepare_steps(self, geometry: str, dim: int, L: int, *, fast: bool = False, dt_factor: float = 0.1,
                      kind: str | None = None) -> float:  # fmt: skip
        """Median steps of one Sigma = 0 preparation: the fast settings' (``fast``) or the spec's.

        The fast settings' kind is that of :func:`~grainshear.params.fast_settings` (now "spec": they keep
        the spec's preparation); ``kind`` ("spec", "fire" or "fast") overrides ``fast``. A kind the
        model lacks falls back to the first it has of "fire", "spec", "fast".
        """
        laws = self._get("prepare", geometry, dim)
        kind = kind or (fast_kind(geometry, dim) if fast else "spec")
        if kind not in PREPARE_KINDS:
            raise ParameterError(f"kind must be one of {', '.join(PREPARE_KINDS)} (got {kind!r})")
        law = next(laws[k] for k in (kind, "fire", "spec", "fast") if k in laws)
        return _power(law, L) * self.dt_scale(dt_factor)

    def drive_rate(self, geometry: str, dim: int, L: int, sigma: float, *, censored: bool = False,
                   dt_factor: float = 0.1) -> float:  # fmt: skip
        """Steps per unit strain (riverbed: per D of mean displacement) of the MS-seeking regime, or of a
        flowing run where ``censored``."""
        law = self._get("drive", geometry, dim)["flow" if censored else "ms"]
        return _power(law, L, sigma) * self.dt_scale(dt_factor)

    def drive_steps(self, geometry: str, dim: int, L: int, sigma: float, strain: float, *,
                    censored: bool = False, dt_factor: float = 0.1, finish: str = "fire") -> float:  # fmt: skip
        """Steps of a driven stage: to reach ``strain`` (dimensionless; riverbed: displacement in D), then the
        final relaxation of ``finish`` ("fire" or "damped"; none for a censored run, cut off while moving)."""
        s = np.asarray(strain, dtype=float)  # a number, or an array of strains (one per run)
        if not np.all(s >= 0):
            raise ParameterError(f"strain must be >= 0 (got {strain!r})")
        d = self._get("drive", geometry, dim)
        steps = self.drive_rate(geometry, dim, L, sigma, censored=censored, dt_factor=dt_factor) * s
        if not censored:
            relax = d["relax"].get(finish) or d["relax"].get("damped") or d["relax"]["fire"]
            steps = steps + _power(relax, L) * self.dt_scale(dt_factor)
        return float(steps) if steps.ndim == 0 else steps

    def ns_per_grain_step(self, geometry: str, dim: int, N: int | None = None) -> float:
        """Nanoseconds per grain and step (``benchmarks/engine.json``): at N grains, interpolated in log N
        between the measured sizes (clamped at the ends), or their median without N."""
        pts = sorted(self._get("ns_per_grain_step", geometry, dim))
        if N is None:
            vals = sorted(v for _, v in pts)
            return vals[len(vals) // 2]
        if N <= pts[0][0]:
            return pts[0][1]
        if N >= pts[-1][0]:
            return pts[-1][1]
        for (n0, v0), (n1, v1) in itertools.pairwise(pts):
            if n0 <= N <= n1:
                t = (math.log(N) - math.log(n0)) / (math.log(n1) - math.log(n0))
                return v0 + t * (v1 - v0)
        return pts[-1][1]  # pragma: no cover

    def core_seconds(self, steps: float, geometry: str, dim: int, L: int) -> float:
        """CPU seconds of ``steps`` engine steps of one system (the engine alone, no task overhead)."""
        N = n_grains(geometry, dim, L)
        out = np.asarray(steps, dtype=float) * N * self.ns_per_grain_step(geometry, dim, N) * 1e-9
        return float(out) if out.ndim == 0 else out

    def overhead_seconds(self, what: str) -> float:
        """Fixed CPU seconds beyond the engine's steps: per task ("run", "prepare": measurement, I/O, Dask)
        or per sweep ("sweep": the cluster's start and stop)."""
        return float(self.data.get("overhead_seconds", {}).get(what, 0.0))

    def typical_strain(self, geometry: str, dim: int) -> float:
        """The median strain of MS runs in the calibration (the crude guess of :func:`study_core_hours`)."""
        return float(self._get("typical_strain", geometry, dim))

    def sigma_c(self, geometry: str, dim: int) -> float:
        """The yield stress the crude guess splits runs at (Sigma_c of the paper, ``data/paper-values``)."""
        return float(self._get("sigma_c", geometry, dim))


def load_cost_model(path=None) -> CostModel:
    """The cost model stored at ``path`` (default: the package's ``data/cost_model.json``)."""
    path = os.fspath(path) if path is not None else DEFAULT_PATH
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"cannot read a cost model from {path!r} ({exc})") from exc
    for section in ("prepare", "drive", "ns_per_grain_step"):
        if section not in data:
            raise ParameterError(f"{path!r} is not a cost model (no {section!r} section)")
    return CostModel(data=data, path=path)


def fast_kind(geometry: str, dim: int) -> str:
    """The kind of preparation the fast settings of a geometry make."""
    from ..params import fast_settings, params_class

    cls = params_class(geometry)
    return prepare_kind(
        cls(**fast_settings(geometry, dim), **({} if geometry == "riverbed" else {"dim": dim}))
    )


def prepare_kind(params) -> str:
    """The kind of preparation ``params`` make: "fast" (pushed placement), "fire" or "spec" (judged on
    ``params.preparation()``, the dynamics the preparation runs with)."""
    if hasattr(params, "preparation"):
        params = params.preparation()
    if getattr(params, "placement", "rsa") == "pushed":
        return "fast"
    return "fire" if getattr(params, "finish", "damped") == "fire" else "spec"


def _cap(params) -> float:
    return float(params.delta_cap if params.geometry == "riverbed" else params.strain_cap)


def task_seconds(spec, values=None, model: CostModel | None = None, points=None) -> tuple[dict, dict]:
    """Predicted core-seconds of each task of a study: ({prep_id: s}, {task_id: s}), overheads included.

    ``spec``, ``values`` and ``model`` as :func:`study_core_hours`; ``points``: the statepoints to price
    (default: all of the study's).
    """
    model = model or load_cost_model()
    lookup = _values_lookup(values)
    points = spec.statepoints() if points is None else points
    built: dict = {}
    preps: dict = {}
    runs: dict = {}
    for sp in points:
        p = built.get((sp.L, sp.sigma))
        if p is None:
            p = built[(sp.L, sp.sigma)] = spec.build_params(sp.L, sp.sigma)
        g, dim, L = p.geometry, p.dim, p.L
        if sp.prep_id not in preps:
            st = model.prepare_steps(g, dim, L, dt_factor=p.preparation().dt_factor, kind=prepare_kind(p))
            preps[sp.prep_id] = (st, model.core_seconds(st, g, dim, L) + model.overhead_seconds("prepare"), L)
        strain, censored = _strain_of(model, p, sp, lookup)
        st = model.drive_steps(g, dim, L, p.sigma, strain, censored=censored, dt_factor=p.dt_factor,
                               finish=p.finish)  # fmt: skip
        runs[sp.task_id] = (st, model.core_seconds(st, g, dim, L) + model.overhead_seconds("run"), L)
    return preps, runs


def study_core_hours(spec, values=None, model: CostModel | None = None) -> dict:
    """Predicted core-hours of a :class:`~grainshear.sweep.SweepSpec`, preparations included.

    Parameters
    ----------
    spec : SweepSpec.
    values : None, or the strain each run reaches (dimensionless; riverbed: displacement in D), as a mapping
        from task_id or from (L, sigma, seed) to the value, or a pandas DataFrame of
        :func:`~grainshear.sweep.load_results` (its observable column; censored from its status). A run
        at or beyond its cap is taken as flowing (censored). Without values, a crude guess: a run below the
        paper's Sigma_c reaches the calibration's median gamma_ms (MS-seeking), one at or above it flows to
        the cap (censored) -- right in the mean far from Sigma_c, rough near it.
    model : CostModel, default :func:`load_cost_model`.

    Returns
    -------
    dict with core_hours (total: preparations, runs and one sweep's overhead), prepare_core_hours,
    drive_core_hours (each with their tasks' overhead), overhead_core_hours (all overheads), runs,
    preparations, steps_prepare, steps_drive, guessed (True without values) and per_L: {L: core_hours}.
    """
    model = model or load_cost_model()
    preps, runs = task_seconds(spec, values, model)
    per_L: dict = {}
    for _st, sec, L in (*preps.values(), *runs.values()):
        per_L[L] = per_L.get(L, 0.0) + sec
    s_prep = sum(v[1] for v in preps.values())
    s_drive = sum(v[1] for v in runs.values())
    sweep = model.overhead_seconds("sweep")  # one start of the cluster
    over = len(preps) * model.overhead_seconds("prepare") + len(runs) * model.overhead_seconds("run") + sweep
    return {
        "core_hours": (s_prep + s_drive + sweep) / 3600.0,
        "prepare_core_hours": s_prep / 3600.0,
        "drive_core_hours": s_drive / 3600.0,
        "overhead_core_hours": over / 3600.0,
        "runs": len(runs),
        "preparations": len(preps),
        "steps_prepare": sum(v[0] for v in preps.values()),
        "steps_drive": sum(v[0] for v in runs.values()),
        "guessed": values is None,
        "per_L": {L: v / 3600.0 for L, v in sorted(per_L.items())},
    }


def _values_lookup(values):
    if values is None:
        return None
    if hasattr(values, "iterrows"):  # a run table
        out = {}
        for _, r in values.iterrows():
            obs = r.get("observable") or ("delta_ms" if r.get("geometry") == "riverbed" else "gamma_ms")
            v = r.get(obs)
            if v is None or (isinstance(v, float) and math.isnan(v)):
                continue
            out[r["task_id"]] = (abs(float(v)), str(r.get("status")) in ("strain_cap", "step_cap"))
        return out
    return {k: (abs(float(v)), None) for k, v in dict(values).items()}


def _strain_of(model, p, sp, lookup) -> tuple:
    cap = _cap(p)
    if lookup is None:
        if p.sigma >= model.sigma_c(p.geometry, p.dim):
            return cap, True
        return min(model.typical_strain(p.geometry, p.dim), cap), False
    hit = lookup.get(sp.task_id)
    if hit is None:
        hit = lookup.get((sp.L, sp.sigma, sp.seed))
    if hit is None:
        raise ParameterError(f"values has no strain for run L={sp.L}, sigma={sp.sigma:g}, seed={sp.seed}")
    strain, censored = hit
    if censored is None:
        censored = strain >= cap
    return strain, bool(censored)
