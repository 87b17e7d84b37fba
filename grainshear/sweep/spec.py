"""A study: the TOML description of an ensemble sweep over (L, Sigma, seed), and the statepoints it names.

Each statepoint is one run, named by a hash of its full parameter set and seed (``task_id``); the runs of one
seed at different Sigma share the Sigma = 0 preparation, named by ``prep_id``.

A study file::

    name = "tiny-2d"          # optional
    geometry = "shear"        # "shear" (default) or "riverbed"
    dim = 2                   # 2 (default) or 3; the riverbed is 2D only
    L = [5, 7]                # box edge(s) in D, integers
    sigma = [0.05, 0.1, 0.15] # Sigma = tau/p (riverbed: Sigma'), dimensionless
    runs = 4                  # runs per (L, Sigma): seeds base_seed, ..., base_seed + runs - 1
    base_seed = 0             # optional, default 0
    keep_packings = false     # optional: keep every final packing as packings/final/<task_id>.npz

    [params]                  # optional: any other model parameter of the geometry (caps included)
    strain_cap = 10.0

With ``protocol = "incremental"`` and ``sigma_step`` in ``[params]``, each (L, seed) is one path: Sigma raised
in steps of sigma_step up to the largest ``sigma`` on one packing (:mod:`grainshear.protocols.incremental`),
one run named at that Sigma, with a row per step in the store's ``increments`` table; the study's ``sigma``
values are the Sigma at which each path is read (each must be k sigma_step, k = 1, 2, ...).
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import numbers
import os
import tomllib
from dataclasses import dataclass, field

from ..errors import ParameterError, SweepSpecError
from ..params import GEOMETRIES, LATER_FIELDS, params_from_dict
from ..protocols.incremental import on_grid

#: top-level keys of a study file
STUDY_KEYS = (
    "name",
    "description",
    "geometry",
    "dim",
    "L",
    "sigma",
    "runs",
    "base_seed",
    "keep_packings",
    "params",
)
#: keys that set the statepoint and so may not appear in [params]
POINT_KEYS = ("geometry", "dim", "L", "sigma")
#: parameters that act only in the driven stage: the Sigma = 0 preparation does not depend on them, so runs
#: that differ only in these share one preparation. (``H`` enters only through v0/H, and v0 = 0 at Sigma = 0;
#: the preparation's FIRE hand-over has its own ``fire_switch_prepare``.)
DRIVE_ONLY = (
    "sigma",
    "strain_cap",
    "delta_cap",
    "max_steps_shear",
    "H",
    "fire_switch",
    "fire_verify",
    "protocol",
    "sigma_step",
)
#: hex digits kept of the sha1 (64 bits: no collision expected below ~10^9 runs)
ID_LENGTH = 16


def canonical_json(obj) -> str:
    """JSON with sorted keys and no spaces: the text that ids are hashed from (NaN refused)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def digest(obj) -> str:
    """The first :data:`ID_LENGTH` hex digits of the sha1 of :func:`canonical_json` of ``obj``: every id."""
    return hashlib.sha1(canonical_json(obj).encode()).hexdigest()[:ID_LENGTH]


_digest = digest


def identity_params(params: dict) -> dict:
    """The parameters that name a run: ``params`` less the later fields at their defaults (LATER_FIELDS).

    With ``finish = "damped"`` the FIRE settings do nothing and are left out whatever their values; so the
    ids of runs made before those fields existed are unchanged.
    """
    d = dict(params)
    damped = d.get("finish", LATER_FIELDS["finish"]) == "damped"
    for name, default in LATER_FIELDS.items():
        if name in d and (d[name] == default or (name.startswith("fire_") and damped)):
            del d[name]
    return d


def task_id(params: dict, seed: int) -> str:
    """Identity of one run: sha1 of the canonical JSON of every model parameter and the seed.

    Parameters
    ----------
    params : dict, ``ShearParams.to_dict()`` (or the riverbed's), so that equivalent specifications (a default
        given explicitly or left out) hash alike.
    seed : int >= 0.

    Examples
    --------
    >>> from grainshear.params import ShearParams
    >>> a = task_id(ShearParams(L=5, sigma=0.1).to_dict(), 3)
    >>> a == task_id(ShearParams(L=5, sigma=0.1, kappa=1000.0).to_dict(), 3), len(a)
    (True, 16)
    >>> a == task_id(ShearParams(L=5, sigma=0.1).to_dict(), 4)
    False
    """
    return _digest({"kind": "run", "params": identity_params(params), "seed": int(seed)})


def prep_params(params):
    """The parameters of the Sigma = 0 preparation of ``params``: the preparation's own time step and finish
    (``params.preparation()``), every drive-only field set to its default.

    Runs that differ only in drive-only fields (:data:`DRIVE_ONLY`) therefore share one preparation, and a run
    whose ``prepare_dt_factor`` and ``prepare_finish`` name another study's ``dt_factor`` and ``finish`` has
    that study's preparations.
    """
    defaults = {f.name: f.default for f in dataclasses.fields(params) if f.init and f.name in DRIVE_ONLY}
    return params.preparation().replace(**defaults)


def prep_id(params, seed: int) -> str:
    """Identity of the Sigma = 0 preparation of (``params``, ``seed``): hash of :func:`prep_params`, seed."""
    return prep_id_of(prep_params(params).to_dict(), seed)


def prep_id_of(prep_params_dict: dict, seed: int) -> str:
    """:func:`prep_id` from the preparation's parameters already made (``prep_params(p).to_dict()``): for
    callers that name many preparations of one point."""
    return _digest({"kind": "prepare", "params": identity_params(prep_params_dict), "seed": int(seed)})


@dataclass(frozen=True)
class Statepoint:
    """One run of a study.

    Attributes
    ----------
    task_id : str, hash of (params, seed), see :func:`task_id`.
    prep_id : str, hash of the Sigma = 0 preparation it starts from, see :func:`prep_id`.
    geometry, dim, L, sigma, seed : its coordinates (sigma is Sigma = tau/p, or Sigma' in the riverbed).
    params : dict, every model parameter (``to_dict()`` of the params object).
    prep_params : dict, the parameters of its preparation (Sigma = 0, drive-only fields at their defaults).
    """

    task_id: str
    prep_id: str
    geometry: str
    dim: int
    L: int
    sigma: float
    seed: int
    params: dict = field(repr=False, compare=False)
    prep_params: dict = field(repr=False, compare=False)


def _where(source: str, key: str) -> str:
    return f"{source}: {key}" if source else key


def _fail(source, key, reason):
    raise SweepSpecError(f"{_where(source, key)}: {reason}")


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _is_real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))


def _list_of(source, key, value, check, what):
    items = value if isinstance(value, list) else [value]
    if not items:
        _fail(source, key, f"must be a non-empty list of {what} (got an empty list)")
    for i, v in enumerate(items):
        if not check(v):
            _fail(source, f"{key}[{i}]" if isinstance(value, list) else key, f"must be {what} (got {v!r})")
    return items


@dataclass(frozen=True)
class SweepSpec:
    """A study: which runs to make. Build with :meth:`from_toml` or :meth:`from_dict`; every value is checked
    (each statepoint's parameters are built) before anything is run or written.

    Attributes
    ----------
    geometry : str; dim : int; L : tuple of int (in D); sigma : tuple of float (dimensionless);
    runs : int, runs per (L, Sigma) (the largest, where they vary with L); runs_per_L : tuple of (L, runs)
        pairs, empty when every L has ``runs`` (a study file's ``[runs]`` table, e.g. ``7 = 900``, ``14 = 450``:
        the seeds of L are base_seed, ..., base_seed + runs_L - 1); base_seed : int; keep_packings : bool;
    params : dict, the other model parameters; name : str; source : str, the file (or "") it came from;
    text : str, the TOML text it was read from ("" when built from a dict).
    """

    geometry: str
    dim: int
    L: tuple
    sigma: tuple
    runs: int
    base_seed: int = 0
    keep_packings: bool = False
    runs_per_L: tuple = ()
    params: dict = field(default_factory=dict, compare=False)
    name: str = ""
    description: str = ""
    source: str = field(default="", compare=False)
    text: str = field(default="", compare=False, repr=False)

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_toml(cls, path) -> SweepSpec:
        """Read and check a study file.

        Raises
        ------
        SweepSpecError : the file is missing or not TOML, or a key is unknown, mistyped or out of range;
            the message names the file, the key and the reason.
        """
        path = os.fspath(path)
        try:
            with open(path, "rb") as fh:
                raw = fh.read()
        except OSError as exc:
            raise SweepSpecError(f"{path}: cannot read the study file ({exc.strerror})") from exc
        try:
            text = raw.decode("utf-8")
            data = tomllib.loads(text)
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise SweepSpecError(f"{path}: not a valid TOML file ({exc})") from exc
        return cls.from_dict(data, source=path, text=text)

    @classmethod
    def from_dict(cls, data: dict, source: str = "", text: str = "") -> SweepSpec:
        """Check a study given as a dict (the parsed TOML); see the module docstring for the keys."""
        if not isinstance(data, dict):
            raise SweepSpecError(f"{source or 'study'}: must be a table of keys")
        for key in data:
            if key not in STUDY_KEYS:
                hint = difflib.get_close_matches(key, STUDY_KEYS, n=1)
                _fail(
                    source,
                    key,
                    "unknown key"
                    + (f" (did you mean {hint[0]!r}?)" if hint else "")
                    + f"; allowed keys: {', '.join(STUDY_KEYS)}",
                )
        for key in ("L", "sigma", "runs"):
            if key not in data:
                _fail(source, key, "missing (a study needs L, sigma and runs)")
        name = data.get("name", "")
        description = data.get("description", "")
        for key, v in (("name", name), ("description", description)):
            if not isinstance(v, str):
                _fail(source, key, f"must be a string (got {v!r})")
        geometry = data.get("geometry", "shear")
        if geometry not in GEOMETRIES:
            _fail(source, "geometry", f"must be one of {', '.join(map(repr, GEOMETRIES))} (got {geometry!r})")
        dim = data.get("dim", 2)
        if not _is_int(dim) or dim not in (2, 3):
            _fail(source, "dim", f"must be the integer 2 or 3 (got {dim!r})")
        if geometry == "riverbed" and dim != 2:
            _fail(source, "dim", f"the riverbed geometry is 2D only (got {dim!r})")
        Ls = _list_of(source, "L", data["L"], lambda v: _is_int(v) and v >= 2, "an integer >= 2")
        sigmas = _list_of(source, "sigma", data["sigma"], _is_real, "a finite real number")
        for key, vals in (("L", Ls), ("sigma", [float(s) for s in sigmas])):
            dup = sorted({v for v in vals if vals.count(v) > 1})
            if dup:
                _fail(source, key, f"has repeated values {dup}")
        runs = data["runs"]
        per_L: dict[int, int] = {}
        if isinstance(runs, dict):  # runs per L: a table keyed by the study's L values
            for key, n in runs.items():
                try:
                    L_key = int(key)
                except (TypeError, ValueError):
                    _fail(source, f"runs.{key}", "must be keyed by an L of the study (an integer)")
                if L_key not in Ls:
                    _fail(source, f"runs.{key}", f"is not an L of the study (L = {list(Ls)})")
                if not _is_int(n) or n < 1:
                    _fail(source, f"runs.{key}", f"must be an integer >= 1 (got {n!r})")
                per_L[L_key] = int(n)
            missing = [L_ for L_ in Ls if L_ not in per_L]
            if missing:
                _fail(
                    source, "runs", f"gives no runs for L = {missing} (every L of the study needs a number)"
                )
            runs = max(per_L.values())
        elif not _is_int(runs) or runs < 1:
            _fail(source, "runs", f"must be an integer >= 1, or a table of runs per L (got {runs!r})")
        base_seed = data.get("base_seed", 0)
        if not _is_int(base_seed) or base_seed < 0:
            _fail(source, "base_seed", f"must be an integer >= 0 (got {base_seed!r})")
        keep = data.get("keep_packings", False)
        if not isinstance(keep, bool):
            _fail(source, "keep_packings", f"must be true or false (got {keep!r})")
        params = data.get("params", {})
        if not isinstance(params, dict):
            _fail(source, "params", f"must be a table of model parameters (got {params!r})")
        for key, v in params.items():
            if key in POINT_KEYS:
                _fail(source, f"params.{key}", f"set {key} at the top level of the study, not in [params]")
            if isinstance(v, (dict, list)):
                _fail(source, f"params.{key}", f"must be a single value (got {v!r})")
        spec = cls(
            geometry=geometry,
            dim=int(dim),
            L=tuple(int(v) for v in Ls),
            sigma=tuple(float(v) for v in sigmas),
            runs=int(runs),
            base_seed=int(base_seed),
            keep_packings=keep,
            runs_per_L=tuple(sorted(per_L.items())) if len(set(per_L.values())) > 1 else (),
            params=dict(params),
            name=name,
            description=description,
            source=source,
            text=text,
        )
        spec.statepoints()  # builds (and so checks) every statepoint's parameters
        return spec

    # ----------------------------------------------------------------- expansion
    @property
    def seeds(self) -> range:
        """The seeds of the study: base_seed, ..., base_seed + runs - 1 (of the L with the most runs)."""
        return range(self.base_seed, self.base_seed + self.runs)

    def runs_of(self, L: int) -> int:
        """Runs per (L, Sigma) point at this L."""
        return dict(self.runs_per_L).get(int(L), self.runs)

    @property
    def incremental(self) -> bool:
        """True for a study of the incremental protocol (``protocol = "incremental"`` in ``[params]``)."""
        return self.params.get("protocol", "single") == "incremental"

    @property
    def path_sigma(self) -> float:
        """The largest Sigma of the study: where each incremental path ends (S)."""
        return max(self.sigma)

    @property
    def n_runs(self) -> int:
        return (1 if self.incremental else len(self.sigma)) * sum(self.runs_of(L) for L in self.L)

    def build_params(self, L: int, sigma: float):
        """The params object (ShearParams or RiverbedParams) of one (L, Sigma) point.

        Raises SweepSpecError naming the point and the parameter when a value is out of range.
        """
        d = {"geometry": self.geometry, "L": L, "sigma": sigma, **self.params}
        if self.geometry != "riverbed":  # the riverbed's dim is fixed (2) and not a constructor argument
            d["dim"] = self.dim
        try:
            return params_from_dict(d)
        except ParameterError as exc:
            msg = str(exc)
            key = next((k for k in self.params if msg.startswith(f"{k} ")), None)
            if key is not None:
                where = f"params.{key}"
            elif msg.startswith("unknown parameter"):
                where = "params"
            else:
                where = f"point L={L}, sigma={sigma:g}"
            raise SweepSpecError(f"{_where(self.source, where)}: {exc}") from exc
        except TypeError as exc:  # a value of a type the dataclass cannot even compare
            raise SweepSpecError(f"{_where(self.source, 'params')}: {exc}") from exc

    def statepoints(self) -> list:
        """Every run of the study, as :class:`Statepoint`: seeds outermost (so that early results cover every
        point), then L from large to small (long runs first), then Sigma ascending."""
        points = []
        sigmas = sorted(self.sigma)
        if self.incremental:  # one path per (L, seed), named at its largest Sigma
            sigmas = [self.path_sigma]
            step = self.params.get("sigma_step")
            off = on_grid(self.sigma, step) if isinstance(step, (int, float)) and step > 0 else []
            if off:
                _fail(
                    self.source,
                    "sigma",
                    f"with protocol = 'incremental' every sigma must be k sigma_step = k {step:g} "
                    f"(k = 1, 2, ...); not {', '.join(f'{v:g}' for v in off)}",
                )
        built = {(L, s): self.build_params(L, s) for L in self.L for s in sigmas}
        for seed in self.seeds:
            for L in sorted(self.L, reverse=True):
                if seed >= self.base_seed + self.runs_of(L):
                    continue
                for s in sigmas:
                    p = built[(L, s)]
                    points.append(
                        Statepoint(
                            task_id=task_id(p.to_dict(), seed),
                            prep_id=prep_id(p, seed),
                            geometry=p.geometry,
                            dim=p.dim,
                            L=p.L,
                            sigma=p.sigma,
                            seed=seed,
                            params=p.to_dict(),
                            prep_params=prep_params(p).to_dict(),
                        )
                    )
        return points

    @property
    def study_hash(self) -> str:
        """Hash of the study's content (the statepoints it names and keep_packings)."""
        content = {
            "kind": "study",
            "tasks": sorted(sp.task_id for sp in self.statepoints()),
            "keep_packings": self.keep_packings,
        }
        if self.incremental:  # the Sigma at which the paths are read are part of such a study
            content["sigma"] = sorted(self.sigma)
        return _digest(content)
