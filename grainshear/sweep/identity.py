"""What makes two runs the same run, and a results directory one study.

A run's **identity** is its geometry, dim, L, Sigma and seed together with every parameter that changes its
outcome (the physics, the protocol, the integration settings) and the model revision
(:data:`grainshear.model.revision.MODEL_REVISION`), hashed as a stable content hash (:func:`run_key`). It
leaves out:

- the **caps** (:data:`CENSORING`: ``strain_cap``, ``delta_cap``, ``max_steps_shear``, ``max_steps_prepare``).
  A cap is where a run is stopped and censored, not physics: the same run under a larger cap follows the same
  path and only ends later. Runs of one identity under different caps are the same run; where two are known,
  the more informative is shown (:func:`grainshear.sweep.results.one_per_run`), and the censored statistics take each run's own cap.
- the package version: provenance, recorded with each run, not identity.

``task_id`` (:func:`grainshear.sweep.spec.task_id`) still names a run *with* its caps: it is the key of the
store's tables and of every committed run table, and stays as it was.

A **study's identity** (:func:`study_identity`) is the same less the statepoint's coordinates (L, Sigma) and the
seed: what every run of one study shares. A results directory records it (the store's ``meta`` table) and
refuses runs of another (:func:`check_directory`): a sweep, or a merge, of a study whose runs would differ
exits with status 2, naming each parameter that differs and both values. Adding L, Sigma values or seeds stays
allowed, and so do other caps: that is how a study grows.
"""

from __future__ import annotations

import json

from ..errors import SweepSpecError
from ..model.revision import MODEL_REVISION
from ..params import LATER_FIELDS
from .spec import digest, identity_params

#: the parameters that stop (censor) a run rather than change its path: not part of its identity
CENSORING = ("strain_cap", "delta_cap", "max_steps_shear", "max_steps_prepare")
#: the statepoint's coordinates within a study (with the seed): not part of the study's identity
COORDINATES = ("L", "sigma")
#: the key of the study identity in the store's meta table
META_KEY = "study_identity"


def outcome_params(params: dict) -> dict:
    """The parameters of ``params`` (a ``to_dict()``) that change a run's outcome: less the caps, and less the
    later fields at their defaults (as in task ids)."""
    return {k: v for k, v in identity_params(params).items() if k not in CENSORING}


def run_key(params: dict, seed: int) -> str:
    """The identity of a run: a hash of its outcome parameters, its seed and the model revision.

    Parameters
    ----------
    params : dict, ``ShearParams.to_dict()`` (or the riverbed's): every model parameter, L and Sigma included.
    seed : int >= 0.

    Returns
    -------
    str, 16 hex digits. Equal for two runs that differ only in their caps.

    Examples
    --------
    >>> from grainshear.params import ShearParams
    >>> a = run_key(ShearParams(L=5, sigma=0.1, strain_cap=2.0).to_dict(), 3)
    >>> a == run_key(ShearParams(L=5, sigma=0.1, strain_cap=10.0).to_dict(), 3)
    True
    >>> a == run_key(ShearParams(L=5, sigma=0.1, kappa=500.0).to_dict(), 3)
    False
    """
    return digest(
        {
            "kind": "run-identity",
            "revision": MODEL_REVISION,
            "params": outcome_params(params),
            "seed": int(seed),
        }
    )


def study_identity(params: dict) -> dict:
    """What every run of one study shares: the outcome parameters less L and Sigma, with the model revision
    (``model_revision``). Later fields at their defaults are filled in, so that a default written out and one
    left out compare equal."""
    d = {k: v for k, v in outcome_params(params).items() if k not in COORDINATES}
    for name, default in LATER_FIELDS.items():
        d.setdefault(name, default)
    d["model_revision"] = MODEL_REVISION
    return d


def study_key(identity: dict) -> str:
    """A hash of a study identity (:func:`study_identity`)."""
    return digest({"kind": "study-identity", **identity})


def differences(a: dict, b: dict) -> list:
    """[(name, value in a, value in b)] of the parameters where two study identities differ, sorted."""
    out = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k, LATER_FIELDS.get(k)), b.get(k, LATER_FIELDS.get(k))
        if va != vb:
            out.append((k, va, vb))
    return out


def describe_differences(diff: list, here: str = "this directory", there: str = "the new runs") -> str:
    """One sentence naming each differing parameter and both values."""
    parts = [f"{k} = {_fmt(va)} in {here} against {_fmt(vb)} in {there}" for k, va, vb in diff]
    return "; ".join(parts)


def _fmt(v) -> str:
    return "(unset)" if v is None else json.dumps(v) if isinstance(v, str) else repr(v)


def identity_of_tasks(param_texts) -> dict | None:
    """The one study identity of a store's tasks (their ``params`` JSON texts), None when there are none.

    Raises
    ------
    SweepSpecError : the tasks belong to more than one study (a directory made before directories had an
        identity, into which different studies were swept); the message names the parameters that differ.
    """
    found: dict[str, dict] = {}
    for text in param_texts:
        ident = study_identity(json.loads(text))
        found.setdefault(study_key(ident), ident)
    if not found:
        return None
    if len(found) > 1:
        idents = list(found.values())
        names = sorted({k for other in idents[1:] for k, _a, _b in differences(idents[0], other)})
        raise SweepSpecError(
            f"this results directory already holds runs of {len(found)} different studies (they differ in "
            f"{', '.join(names)}): it was filled before directories recorded their study. Split it with "
            "`grainshear merge NEW_DIR THIS_DIR --study STUDY.toml` (one study's runs each), then use the new "
            "directories"
        )
    return next(iter(found.values()))


def stored_identity(store) -> dict | None:
    """The study identity a store records, else the one inferred from its tasks (None for an empty store)."""
    return store.stored_identity()


def check_identity(
    have: dict | None, new: dict, where: str = "this directory", what: str = "the study"
) -> None:
    """Refuse (SweepSpecError) when ``new`` is not the study identity ``have`` (None: anything goes)."""
    if have is None:
        return
    diff = differences(have, new)
    if diff:
        raise SweepSpecError(
            f"the runs of {what} belong to another study than {where}'s: "
            f"{describe_differences(diff, where, what)}. A "
            "results directory holds one study (adding L, Sigma values, seeds or other caps is allowed); use "
            "another --out"
        )


def check_store(store, spec, where: str = "this directory") -> None:
    """Refuse a sweep of ``spec`` into the store ``store`` (open, read-only is enough) when its runs would
    belong to another study than the store's.

    Raises
    ------
    SweepSpecError : the study differs in a parameter that changes outcomes (named, with both values), or
        the store already mixes studies.
    """
    new = study_identity(spec.statepoints()[0].params)
    what = f"study {spec.name}" if spec.name else "the study"
    check_identity(stored_identity(store), new, where=where, what=what)


def cap_of(params: dict) -> float:
    """The censoring cap of a run's parameters: strain_cap (simple shear) or delta_cap (riverbed)."""
    for name in ("strain_cap", "delta_cap"):
        if params.get(name) is not None:
            return float(params[name])
    return float("inf")
