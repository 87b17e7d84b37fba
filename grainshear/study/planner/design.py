"""A study's design as the planner sees it: sizes, Sigma grid, runs per point for each L, caps.

A study file (``grainshear sweep`` format, :mod:`grainshear.sweep.spec`) gives ``runs`` as one number for
every point. The planner also reads, and proposes, runs that fall with L, written as a table keyed by L::

    L = [7, 10, 14]
    runs = { 7 = 400, 10 = 200, 14 = 100 }   # runs per (L, Sigma) point; seeds base_seed .. base_seed + n - 1

Everything else in the file is checked by :class:`~grainshear.sweep.SweepSpec` (with ``runs`` set to the
largest value), so a design the planner accepts has parameters the engine accepts. Units: L in D, Sigma
dimensionless (riverbed: Sigma'), strain caps dimensionless, delta caps in D.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import tomllib
from dataclasses import dataclass, field, replace

import tomli_w

from ...engine.cost import prepare_kind
from ...errors import ParameterError, SweepSpecError
from ...params import params_from_dict
from ...sweep import SweepSpec
from .truth import geometry_key

__all__ = ["Design", "design_from_dict", "load_design"]

#: the observable and its cap parameter of each geometry
OBSERVABLE = {"shear": ("gamma_ms", "strain_cap"), "riverbed": ("delta_ms", "delta_cap")}


@dataclass(frozen=True)
class Design:
    """What a study runs.

    Attributes
    ----------
    geometry : str, "shear" or "riverbed"; dim : int
    L : tuple of int, box edges in D (ascending)
    sigma : tuple of float, Sigma values (ascending), dimensionless
    runs : tuple of int, runs per (L, Sigma) point for each L (same order as ``L``)
    params : dict, the study's ``[params]`` (model parameters, caps included)
    base_seed : int; name, description : str
    resolved : dict, the effective model parameters of the study's first point (defaults filled in)
    """

    geometry: str
    dim: int
    L: tuple
    sigma: tuple
    runs: tuple
    params: dict = field(default_factory=dict, compare=False)
    base_seed: int = 0
    name: str = ""
    description: str = ""
    resolved: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        if len(self.runs) != len(self.L):
            raise ParameterError(f"runs needs one value per L (got {len(self.runs)} for {len(self.L)} sizes)")
        if len(self.L) < 2:
            raise ParameterError(f"a scaling study needs at least two L (got {list(self.L)})")
        if len(self.sigma) < 2:
            raise ParameterError(f"a scaling study needs at least two Sigma (got {list(self.sigma)})")

    # ----------------------------------------------------------------------------------------- derived
    @property
    def key(self) -> str:
        """ "shear2d", "shear3d" or "riverbed"."""
        return geometry_key(self.geometry, self.dim)

    @property
    def observable(self) -> str:
        """gamma_ms (simple shear, dimensionless) or delta_ms (riverbed, in D)."""
        return OBSERVABLE[self.geometry][0]

    @property
    def cap_name(self) -> str:
        return OBSERVABLE[self.geometry][1]

    @property
    def cap(self) -> float:
        """The value cap: strain_cap (dimensionless) or delta_cap (in D), as the engine will use it."""
        return float(self.resolved[self.cap_name])

    @property
    def max_steps_shear(self) -> int:
        """The driven stage's step cap."""
        return int(self.resolved["max_steps_shear"])

    @property
    def dt_factor(self) -> float:
        return float(self.resolved["dt_factor"])

    @property
    def finish(self) -> str:
        return str(self.resolved.get("finish", "damped"))

    @property
    def preparation(self) -> dict:
        """The preparation's kind ("spec", "fire" or "fast": :func:`grainshear.engine.cost.prepare_kind`) and
        time step (``prepare_dt_factor``, else ``dt_factor``)."""
        prep = params_from_dict({"geometry": self.geometry, **self.resolved}).preparation()
        return {"kind": prepare_kind(prep), "dt_factor": float(prep.dt_factor)}

    @property
    def runs_per_L(self) -> dict:
        """{L: runs per (L, Sigma) point}."""
        return dict(zip(self.L, self.runs))

    @property
    def n_runs(self) -> int:
        """Runs of the whole study."""
        return len(self.sigma) * sum(self.runs)

    @property
    def n_preparations(self) -> int:
        """Sigma = 0 preparations: one per (L, seed), shared by the Sigma values."""
        return sum(self.runs)

    def with_(self, **changes) -> Design:
        """A copy with some fields changed (``L``, ``sigma``, ``runs``, ``params``...), checked again."""
        d = replace(self, **changes)
        return design_from_dict(d.to_study_dict(), source="design")

    # ------------------------------------------------------------------------------------------ output
    def to_study_dict(self) -> dict:
        """The study file's content (``runs`` one number when uniform, else a table keyed by L)."""
        runs = (
            self.runs[0] if len(set(self.runs)) == 1 else {str(L): int(n) for L, n in zip(self.L, self.runs)}
        )
        out = {}
        if self.name:
            out["name"] = self.name
        if self.description:
            out["description"] = self.description
        out["geometry"] = self.geometry
        out["dim"] = self.dim
        out["L"] = [int(v) for v in self.L]
        out["sigma"] = [float(v) for v in self.sigma]
        out["runs"] = runs
        out["base_seed"] = int(self.base_seed)
        if self.params:
            out["params"] = dict(self.params)
        return out

    def to_toml(self, header: str = "") -> str:
        """The study as TOML text (written with tomli-w), ``header`` as leading comment lines."""
        d = self.to_study_dict()
        runs = d.pop("runs")
        params = d.pop("params", None)
        # tomli-w writes tables after the plain keys; keep runs beside L and sigma when it is one number
        body = dict(d)
        if not isinstance(runs, dict):
            body["runs"] = runs
        lines = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
        text = "\n".join(lines) + ("\n" if lines else "") + tomli_w.dumps(body)
        tables = {}
        if isinstance(runs, dict):
            tables["runs"] = runs
        if params:
            tables["params"] = params
        if tables:
            text += "\n" + tomli_w.dumps(tables)
        compact = _inline_arrays(text)
        if tomllib.loads(compact) != tomllib.loads(text):  # pragma: no cover - a guard on the regex
            return text
        return compact

    def to_dict(self) -> dict:
        """JSON-ready summary: L, sigma, runs per L, caps, run and preparation counts."""
        return {
            "geometry": self.geometry,
            "dim": self.dim,
            "L": [int(v) for v in self.L],
            "sigma": [float(v) for v in self.sigma],
            "runs_per_L": {str(L): int(n) for L, n in zip(self.L, self.runs)},
            "n_runs": self.n_runs,
            self.cap_name: self.cap,
            "max_steps_shear": self.max_steps_shear,
            "params": dict(self.params),
        }


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def design_from_dict(data: dict, source: str = "") -> Design:
    """A :class:`Design` from a study file's parsed TOML (``runs`` a number or a table keyed by L).

    Raises
    ------
    SweepSpecError
        Anything the study loader refuses, or a ``runs`` table that does not match ``L``; the message names
        the file and the key.
    """
    where = f"{source}: " if source else ""
    if not isinstance(data, dict):
        raise SweepSpecError(f"{where}a study must be a table of keys")
    data = dict(data)
    runs = data.get("runs")
    per_L = None
    if isinstance(runs, dict):
        Ls = data.get("L")
        Ls = Ls if isinstance(Ls, list) else [Ls]
        per_L = {}
        for k, v in runs.items():
            try:
                L = int(k)
            except ValueError:
                raise SweepSpecError(f"{where}runs.{k}: keys of the runs table must be box edges L") from None
            if L not in Ls:
                raise SweepSpecError(f"{where}runs.{k}: L = {k} is not in the study's L = {Ls}")
            if not _is_int(v) or v < 1:
                raise SweepSpecError(f"{where}runs.{k}: must be an integer >= 1 (got {v!r})")
            per_L[L] = int(v)
        missing = [L for L in Ls if L not in per_L]
        if missing:
            raise SweepSpecError(f"{where}runs: no runs given for L = {missing}")
        data["runs"] = max(per_L.values())
    runs_value = data.get("runs")
    if _is_int(runs_value) and runs_value >= 1:
        # every seed of a point has the same parameters: check one seed's statepoints, not all of them
        data["runs"] = 1
    spec = SweepSpec.from_dict(data, source=source)
    if _is_int(runs_value) and runs_value >= 1:
        spec = replace(spec, runs=int(runs_value))
    Ls = tuple(sorted(spec.L))
    sig = tuple(sorted(spec.sigma))
    runs_t = tuple(per_L[L] if per_L else spec.runs for L in Ls)
    resolved = spec.build_params(Ls[0], sig[0]).to_dict()
    return Design(
        geometry=spec.geometry,
        dim=spec.dim,
        L=Ls,
        sigma=sig,
        runs=runs_t,
        params=dict(spec.params),
        base_seed=spec.base_seed,
        name=spec.name,
        description=spec.description,
        resolved=resolved,
    )


def load_design(path) -> Design:
    """Read a study file as a :class:`Design` (see the module docstring); SweepSpecError when it is none."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            text = fh.read().decode("utf-8")
        data = tomllib.loads(text)
    except OSError as exc:
        raise SweepSpecError(f"{path}: cannot read the study file ({exc.strerror})") from exc
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SweepSpecError(f"{path}: not a study file (not valid TOML: {exc})") from exc
    return design_from_dict(data, source=path)


def _inline_arrays(text: str, width: int = 110) -> str:
    """tomli-w's one-item-a-line number arrays written on as few lines as fit ``width``."""

    def join(m):
        key, body = m.group(1), m.group(2)
        items = [v.strip().rstrip(",") for v in body.strip().splitlines() if v.strip()]
        lines, line = [], f"{key} = ["
        for i, v in enumerate(items):
            piece = v + ("," if i < len(items) - 1 else "]")
            if len(line) + len(piece) + 1 > width and line.strip() != f"{key} = [":
                lines.append(line.rstrip())
                line = " " * (len(key) + 4)
            line += piece + " "
        lines.append(line.rstrip())
        return "\n".join(lines) + "\n"

    return re.sub(r"^(\w+) = \[\n((?:    [-+0-9.eE]+,\n)+)\]\n", join, text, flags=re.MULTILINE)


def round_sigma(values, digits: int = 4) -> tuple:
    """Sigma values rounded for a study file, duplicates removed, ascending."""
    return tuple(sorted({round(float(v), digits) for v in values if math.isfinite(float(v))}))
