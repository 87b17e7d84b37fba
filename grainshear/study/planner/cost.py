"""What a study will cost: core-seconds per run and per preparation, from a pilot's store or the engine's
cost model, and the expected core-hours of each (L, Sigma) point under the planned scaling form.

A run's cost is its Sigma = 0 preparation (one per (L, seed), shared by every Sigma of that seed) plus its
driven stage, which runs until MS at the run's value (gamma_ms, dimensionless; riverbed delta_ms, in D) or
until the cap. Core-seconds are CPU seconds of one single-threaded worker; core-hours = core-seconds / 3600.
"""

from __future__ import annotations

import functools
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import nnls

from ...engine.cost import load_cost_model
from ...errors import ParameterError

__all__ = [
    "EngineRunCost",
    "MeasuredRunCost",
    "RunCost",
    "cost_table",
    "effective_caps",
    "engine_run_cost",
    "expected_drive_seconds",
]

#: Gauss-Legendre nodes for the expectation over a run's (exponential) value
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(24)
#: steps per unit value and per preparation grow like L^2 (measured at 2D L = 10 and 20, README); used to
#: extrapolate a pilot measured at one L only
ASSUMED_EXPONENT = 2.0


class RunCost:
    """Interface of a cost source (subclasses implement the first three methods; vectorised over values).

    - ``prepare_seconds(L)``: core-seconds of one Sigma = 0 preparation at box edge L (in D);
    - ``drive_steps(L, sigma, value, censored)``: steps of driven stages that end at ``value`` (an array;
      dimensionless strain, or D for the riverbed), at a cap where ``censored``;
    - ``drive_seconds(L, sigma, value, censored)``: their core-seconds;
    - ``value_at_steps(L, sigma, steps)``: the value a still-moving run has reached after ``steps`` steps
      (by bisection on ``drive_steps``; inf when never reached).
    """

    source = ""
    notes: tuple = ()

    def prepare_seconds(self, L: int) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def drive_steps(self, L: int, sigma: float, value, censored) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def drive_seconds(self, L: int, sigma: float, value, censored) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def value_at_steps(self, L: int, sigma: float, steps: float) -> float:
        def n(v):
            return float(np.atleast_1d(self.drive_steps(L, sigma, np.array([v]), True))[0])

        lo, hi = 0.0, 1.0
        while n(hi) < steps:
            lo, hi = hi, 2.0 * hi
            if hi > 1e9:
                return math.inf
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if n(mid) < steps else (lo, mid)
        return hi


def _power_law(Ls, values, default_exponent: float) -> tuple[float, float, bool]:
    """(prefactor, exponent, fitted) of values = c L^p over the L given (p assumed when one L only)."""
    Ls, values = np.asarray(Ls, float), np.asarray(values, float)
    ok = np.isfinite(values) & (values > 0)
    Ls, values = Ls[ok], values[ok]
    if Ls.size == 0:
        return math.nan, default_exponent, False
    if np.unique(Ls).size >= 2:
        p, lnc = np.polyfit(np.log(Ls), np.log(values), 1)
        return float(math.exp(lnc)), float(p), True
    return float(np.exp(np.mean(np.log(values) - default_exponent * np.log(Ls)))), default_exponent, False


def _run_seconds(runs: pd.DataFrame) -> pd.Series:
    """Each run's cost in seconds: its CPU time where recorded (``cpu_seconds``), else the wall time of its
    driven stage (``wall_seconds``), else of its task (``task_seconds``, committed tables)."""
    out = pd.Series(np.nan, index=runs.index, dtype=float)
    for col in ("task_seconds", "wall_seconds", "cpu_seconds"):  # later columns win where present
        if col in runs:
            v = pd.to_numeric(runs[col], errors="coerce")
            out = v.where(v.notna() & (v > 0), out)
    return out


class MeasuredRunCost(RunCost):
    """Per-run costs measured in a pilot study's store (:func:`grainshear.sweep.load_results`).

    Per L of the pilot: driven-stage steps = a_L + b_L |value| (non-negative least squares over the runs that
    have a value, censored ones at their cap included), seconds per step the median of the runs'
    ``wall_seconds / steps``, and seconds per preparation the median ``prepare_seconds`` (one per
    ``prep_id``): medians, because a worker's first run also compiles the numba kernels. Other L: power laws
    in L fitted over the pilot's sizes (a single size: steps ~ L^2, seconds per step ~ L^dim, assumed and
    said in ``notes``). The dependence of b_L on Sigma is averaged over. ``prepare_fallback`` (a RunCost)
    gives the preparations' seconds where the pilot records none.
    """

    def __init__(self, runs: pd.DataFrame, value: str, dim: int, prepare_fallback: RunCost | None = None):
        self.prepare_fallback = prepare_fallback
        need = {"L", "steps", "prepare_seconds", value}
        missing = need - set(runs.columns)
        if not {"wall_seconds", "task_seconds", "cpu_seconds"} & set(runs.columns):
            missing = missing | {"wall_seconds"}
        if missing:
            raise ParameterError(f"the pilot's run table lacks the cost columns {sorted(missing)}")
        runs = runs.assign(_seconds=_run_seconds(runs))
        r = runs[np.isfinite(pd.to_numeric(runs[value], errors="coerce"))]
        r = r[(r["steps"] > 0) & (r["_seconds"] > 0)]
        if r.empty:
            raise ParameterError(
                "the pilot holds no finished run with steps and wall_seconds to measure costs"
            )
        self.dim = int(dim)
        cpu = runs["cpu_seconds"].notna() if "cpu_seconds" in runs else pd.Series(False, index=runs.index)
        self.clock = (
            "CPU time"
            if cpu.all()
            else "wall time"
            if not cpu.any()
            else f"CPU time where recorded ({int(cpu.sum())} runs), wall time elsewhere"
        )
        rows = []
        for L, grp in r.groupby("L"):
            v = np.abs(grp[value].to_numpy(float))
            steps = grp["steps"].to_numpy(float)
            A = np.column_stack([np.ones_like(v), v])
            (a, b), _ = nnls(A, steps) if np.unique(v).size >= 2 else ((steps.mean(), 0.0), None)
            # medians: a worker's first run also compiles the numba kernels (minutes on a loaded machine)
            # CPU time where the runs recorded it (wall time on shared cores is up to twice that)
            sec_per_step = float(np.median(grp["_seconds"].to_numpy(float) / steps))
            prep = grp.drop_duplicates("prep_id") if "prep_id" in grp.columns else grp
            ps = pd.to_numeric(prep["prepare_seconds"], errors="coerce")
            rows.append(
                {
                    "L": int(L),
                    "a": float(a),
                    "b": float(b),
                    "sec_per_step": float(sec_per_step),
                    "prepare_seconds": float(ps[ps > 0].median()) if (ps > 0).any() else math.nan,
                    "n": len(grp),
                }
            )
        self.per_L = pd.DataFrame(rows).set_index("L")
        Ls = self.per_L.index.to_numpy(float)
        self._a = _power_law(Ls, self.per_L["a"], ASSUMED_EXPONENT)
        self._b = _power_law(Ls, self.per_L["b"], ASSUMED_EXPONENT)
        self._sps = _power_law(Ls, self.per_L["sec_per_step"], float(self.dim))
        self._prep = _power_law(Ls, self.per_L["prepare_seconds"], ASSUMED_EXPONENT + self.dim)
        notes = []
        for what, (_c, p, fitted) in (
            ("steps per unit value", self._b),
            ("seconds per step", self._sps),
            ("seconds per preparation", self._prep),
        ):
            notes.append(f"{what} ~ L^{p:.2f}" + ("" if fitted else " (assumed: the pilot has one L)"))
        self.notes = tuple(notes)
        self.source = (
            f"measured in the pilot study ({len(r)} runs at L = {', '.join(str(v) for v in self.per_L.index)}, "
            f"{self.clock}; " + "; ".join(notes) + ")"
        )
        self.L_range = (int(Ls.min()), int(Ls.max()))

    def _at(self, L: int, col: str, law) -> float:
        if L in self.per_L.index and math.isfinite(self.per_L.loc[L, col]):
            return float(self.per_L.loc[L, col])
        c, p, _ = law
        return float(c * L**p)

    def prepare_seconds(self, L: int) -> float:
        sec = self._at(L, "prepare_seconds", self._prep)
        if not math.isfinite(sec) and self.prepare_fallback is not None:
            return float(self.prepare_fallback.prepare_seconds(L))
        return sec

    @property
    def prepares_measured(self) -> bool:
        """Whether the pilot's runs carry the CPU time of their preparations (run tables merged from
        ``grainshear export`` chunks carry none)."""
        return bool(np.isfinite(self.per_L["prepare_seconds"]).any())

    def drive_steps(self, L: int, sigma: float, value, censored) -> np.ndarray:
        a, b = self._at(L, "a", self._a), self._at(L, "b", self._b)
        return a + b * np.abs(np.asarray(value, float))

    def drive_seconds(self, L: int, sigma: float, value, censored) -> np.ndarray:
        return self.drive_steps(L, sigma, value, censored) * self._at(L, "sec_per_step", self._sps)

    def value_at_steps(self, L: int, sigma: float, steps: float) -> float:
        a, b = self._at(L, "a", self._a), self._at(L, "b", self._b)
        return math.inf if b <= 0 else max(steps - a, 0.0) / b


@functools.cache
def _calibration() -> dict:
    path = Path(__file__).resolve().parents[2] / "data" / "cost_calibration.toml"
    if not path.is_file():
        return {}
    with open(path, "rb") as fh:
        return tomllib.load(fh)


class EngineRunCost(RunCost):
    """The engine's cost model (:mod:`grainshear.engine.cost`) at a design's dt_factor and finish, each task's
    fixed overhead included (seconds per preparation and per run beyond the engine's, measured with the model:
    they dominate the designs of many small runs)."""

    def __init__(
        self, model, geometry: str, dim: int, dt_factor: float, finish: str, calibrated: bool = True,
        prepare_kind: str | None = None, prepare_dt_factor: float | None = None,
    ):  # fmt: skip
        self.model, self.geometry, self.dim = model, geometry, int(dim)
        self.calibrated = bool(calibrated)
        self.dt_factor, self.finish = float(dt_factor), str(finish)
        # the preparation's own kind and time step (grainshear.engine.cost.prepare_kind), where they are known
        self.prepare_kind = prepare_kind
        self.prepare_dt_factor = self.dt_factor if prepare_dt_factor is None else float(prepare_dt_factor)
        cal = _calibration().get(f"{geometry}{int(dim)}d" if geometry == "shear" else geometry)
        cal = cal if calibrated else None
        self.source = (
            f"the engine's cost model (grainshear.engine.cost, {getattr(model, 'source', 'package data')}; "
            f"dt_factor {self.dt_factor:g}, finish {self.finish!r})"
            + (
                f" times its measured CPU calibration ({', '.join(f'{r:.2f} at L = {L}' for L, r in zip(cal['L'], cal['ratio']))})"
                if cal
                else ""
            )
        )

    def _core_seconds(self, steps, L):
        seconds = np.asarray(self.model.core_seconds(steps, self.geometry, self.dim, L), dtype=float)
        return seconds * self.calibration(L)

    def calibration(self, L) -> float:
        """measured / predicted CPU seconds of a driven stage at L (``data/cost_calibration.toml``, from
        ``benchmarks/planner_cost.py``): interpolated in log L between the measured sizes, the nearest
        measured size's beyond them, 1 for a geometry never measured."""
        cal = _calibration().get(f"{self.geometry}{self.dim}d" if self.geometry == "shear" else self.geometry)
        if not cal or not self.calibrated:
            return 1.0
        Ls, ratio = np.log(np.asarray(cal["L"], float)), np.asarray(cal["ratio"], float)
        return float(np.interp(np.log(float(L)), Ls, ratio))

    def _overhead(self, what: str) -> float:
        """A task's fixed seconds beyond the engine's (start, results back, store): the model's, else 0."""
        fn = getattr(self.model, "overhead_seconds", None)
        return float(fn(what)) if fn is not None else 0.0

    def prepare_seconds(self, L: int) -> float:
        steps = self.model.prepare_steps(
            self.geometry, self.dim, L, fast=self.finish == "fire", dt_factor=self.prepare_dt_factor,
            kind=self.prepare_kind,
        )  # fmt: skip
        return float(self._core_seconds(steps, L)) + self._overhead("prepare")

    def drive_steps(self, L, sigma, value, censored):
        value = np.atleast_1d(np.abs(np.asarray(value, float)))
        censored = np.broadcast_to(np.asarray(censored, bool), value.shape)
        kw = {"dt_factor": self.dt_factor, "finish": self.finish}
        try:
            out = np.empty(value.shape)
            for c in (False, True):
                m = censored == c
                if m.any():
                    out[m] = np.asarray(
                        self.model.drive_steps(self.geometry, self.dim, L, sigma, value[m], censored=c, **kw),
                        dtype=float,
                    )
            return out
        except (TypeError, ValueError):  # a scalar-only model: one value at a time
            return np.array(
                [
                    float(
                        self.model.drive_steps(
                            self.geometry, self.dim, L, sigma, float(v), censored=bool(c), **kw
                        )
                    )
                    for v, c in zip(value, censored)
                ]
            )

    def drive_seconds(self, L: int, sigma: float, value, censored) -> np.ndarray:
        return self._core_seconds(self.drive_steps(L, sigma, value, censored), L) + self._overhead("run")


def engine_run_cost(design) -> EngineRunCost:
    """The engine's cost model (:mod:`grainshear.engine.cost`) for ``design``."""
    prep = design.preparation
    return EngineRunCost(
        load_cost_model(), design.geometry, design.dim, design.dt_factor, design.finish,
        prepare_kind=prep["kind"], prepare_dt_factor=prep["dt_factor"],
    )  # fmt: skip


def effective_caps(design, cost: RunCost | None) -> pd.DataFrame:
    """Where each point's runs are censored: the value cap, or the value reached at ``max_steps_shear``.

    Returns a DataFrame with columns L, sigma, cap (the censoring value), binding ("strain_cap"/"delta_cap"
    or "max_steps_shear"), value_at_step_cap (inf when unknown, i.e. no cost source).
    """
    rows = []
    for L in design.L:
        for s in design.sigma:
            at = math.inf if cost is None else float(cost.value_at_steps(L, s, design.max_steps_shear))
            cap = min(design.cap, at)
            rows.append(
                {
                    "L": int(L),
                    "sigma": float(s),
                    "cap": cap,
                    "binding": design.cap_name if design.cap <= at else "max_steps_shear",
                    "value_at_step_cap": at,
                }
            )
    return pd.DataFrame(rows)


def expected_drive_seconds(
    cost: RunCost, L: int, sigma: float, mean: float, cap: float
) -> tuple[float, float]:
    """(expected core-seconds of one driven stage, censored fraction) for an exponential value of ``mean``
    censored at ``cap``: the integral over the value's quantiles below the cap, plus the cap's share."""
    F = -math.expm1(-cap / mean) if math.isfinite(cap) else 1.0
    q = 0.5 * F * (_NODES + 1.0)
    v = -mean * np.log1p(-q)
    below = 0.5 * F * float(np.sum(_WEIGHTS * cost.drive_seconds(L, sigma, v, False)))
    above = (1.0 - F) * float(cost.drive_seconds(L, sigma, np.array([cap]), True)[0]) if F < 1 else 0.0
    return below + above, 1.0 - F


def cost_table(design, truth, cost: RunCost, caps: pd.DataFrame) -> pd.DataFrame:
    """Where the cost goes: one row per (L, Sigma) driven stage and one per L of preparations.

    Columns: stage ("drive" or "prepare"), L, sigma (NaN for preparations), runs, mean_value (1/Y of the
    truth), censored_fraction, core_seconds_per_run, core_hours, share (of the study's total).
    """
    capmap = {(int(r.L), float(r.sigma)): float(r.cap) for r in caps.itertuples()}
    rows = []
    for L, n in zip(design.L, design.runs):
        for s in design.sigma:
            m = float(truth.mean(s, L))
            sec, cens = expected_drive_seconds(cost, L, s, m, capmap[(int(L), float(s))])
            rows.append(
                {
                    "stage": "drive",
                    "L": int(L),
                    "sigma": float(s),
                    "runs": int(n),
                    "mean_value": m,
                    "censored_fraction": cens,
                    "core_seconds_per_run": sec,
                    "core_hours": n * sec / 3600.0,
                }
            )
        sec = float(cost.prepare_seconds(L))
        rows.append(
            {
                "stage": "prepare",
                "L": int(L),
                "sigma": math.nan,
                "runs": int(n),
                "mean_value": math.nan,
                "censored_fraction": math.nan,
                "core_seconds_per_run": sec,
                "core_hours": n * sec / 3600.0,
            }
        )
    t = pd.DataFrame(rows)
    total = t["core_hours"].sum()
    t["share"] = t["core_hours"] / total if total > 0 else math.nan
    return t
