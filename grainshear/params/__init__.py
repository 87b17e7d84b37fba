"""Model and protocol parameters of both geometries, checked when built.

Every parameter of the model spec is a field with the spec's default. The fields both geometries share are
defined once, on :class:`~grainshear.params.base.ModelParams`, with their meaning, unit and allowed range;
:class:`ShearParams` (:mod:`.shear`) and :class:`RiverbedParams` (:mod:`.riverbed`) add their own. Units:
D = m = p = 1 (simple shear) or D = m = g' = 1 (riverbed); see :mod:`grainshear.units`. Invalid values raise
:class:`~grainshear.errors.ParameterError` naming the parameter, the allowed range and the value.
"""

from __future__ import annotations

import dataclasses

from ..errors import ParameterError
from ..model.laws import FLOORS, FORCE_LAWS
from .base import (
    DAMPING_MODES,
    FINISHES,
    GEOMETRIES,
    KT_RATIO,
    PLACEMENTS,
    PLATE_CHECKS,
    PROTOCOLS,
    ModelParams,
    describe,
    param,
)
from .checks import check_choice, check_int, check_real
from .riverbed import RiverbedParams
from .shear import ShearParams

__all__ = [
    "DAMPING_MODES",
    "FINISHES",
    "FLOORS",
    "FORCE_LAWS",
    "GEOMETRIES",
    "LATER_FIELDS",
    "PLACEMENTS",
    "PLATE_CHECKS",
    "PREPARATIONS",
    "PREPARATION_FIELDS",
    "PROTOCOLS",
    "ModelParams",
    "RiverbedParams",
    "ShearParams",
    "check_choice",
    "check_int",
    "check_real",
    "describe",
    "fast_settings",
    "param",
    "params_class",
    "params_from_dict",
]

#: the fields of the fast settings that act only on the preparation (dropped when a prepared packing is given)
PREPARATION_FIELDS = ("phi0", "placement", "fire_switch_prepare", "prepare_dt_factor", "prepare_finish")
#: fields added after the first release, with the defaults that leave a run as it was: ids of runs (sweep
#: task and preparation ids) omit them at these values, so that existing sweeps resume unchanged
LATER_FIELDS = {
    "finish": "damped",
    "fire_switch": 3e-3,
    "fire_verify": 0.1,
    "fire_switch_prepare": 0.1,
    "placement": "rsa",
    "protocol": "single",
    "sigma_step": None,
    "friction": 0.0,
    "kt_ratio": KT_RATIO,
    "rot_drag": 1.0,
    "prepare_dt_factor": None,
    "prepare_finish": None,
}


def params_class(geometry: str):
    """The parameter class of ``geometry`` ("shear": ShearParams, "riverbed": RiverbedParams)."""
    check_choice("geometry", geometry, GEOMETRIES)
    return ShearParams if geometry == "shear" else RiverbedParams


def params_from_dict(d: dict):
    """Build ShearParams or RiverbedParams from a dict such as ``to_dict()`` wrote (unknown keys refused)."""
    d = dict(d)
    geometry = d.pop("geometry", "shear")
    cls = params_class(geometry)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ParameterError(f"unknown parameter(s) for geometry {geometry!r}: {', '.join(unknown)}")
    return cls(**d)


#: the preparations the fast settings can keep: the spec's ("spec", the default), the drive's FIRE finish and
#: time step ("fire"), or the pushed placement at a high phi0 as well ("fast", simple shear; biased at 2D L = 20)
PREPARATIONS = ("spec", "fire", "fast")
#: the time step of the fast settings, in units of sqrt(m / K')
LARGER_DT_FACTOR = 0.4


def fast_settings(
    geometry: str = "shear", dim: int = 2, larger_dt: bool = True, preparation: str = "spec"
) -> dict:
    """The fast settings of a geometry, as parameter overrides.

    - ``finish = "fire"``: FIRE relaxes the exponential tail of each stage. In the driven stage it leaves
      each run's value as the damped dynamics gives it (measured: 100 runs of 2D L = 10 and 20 at Sigma =
      0.12, 32 at L = 10, Sigma = 0.06 and 0.17, 20 of 3D L = 6, 12 riverbed runs at L = 20: none changed
      by more than 3e-7 relative);
    - ``preparation = "spec"`` (the default, every geometry): ``prepare_finish = "damped"`` and, with the larger
      time step, ``prepare_dt_factor = 0.1``, so that the Sigma = 0 packings are the spec's bit for bit and
      only the drive is fast. The fast drive on the spec's packings gives the spec's gamma_ms run by run: 198
      of 200 equal to 1e-3 at 2D L = 20, Sigma = 0.10, mean difference +1.5e-5 +- 1.6e-4, at 1.4 CPU s a run
      against 8.8 (``benchmarks/cross_drive.py``). The preparation then costs the spec's (13 CPU s at 2D
      L = 20), shared by every Sigma of a seed in a sweep.
    - ``preparation = "fast"`` (simple shear; the riverbed's is "fire"), the 2D default until the spec's
      preparation could be kept under a fast drive:
      ``placement = "pushed"`` (random centres pushed apart, O(N); see :mod:`grainshear.model.placement`)
      at ``phi0 = 0.6`` in 2D and ``0.45`` in 3D, ``fire_switch_prepare = 1.0`` (FIRE takes the compression
      over once the largest net force is below p D^(d-1)), and the drive's FIRE finish and time step. 0.05
      of the spec's preparation's CPU time at 2D L = 20, but **biased**: its Sigma = 0 packings are looser
      (phi_ms 0.83771 against 0.83834, 2.6 standard errors, 200 seeds) and at 2D L = 20 its <gamma_ms> is
      1.20 times the spec's at Sigma = 0.10 (KS p 1.8e-5) and 1.18 times at 0.12
      (``benchmarks/fast_validation.json``); at L = 7-20 below the crossing the spec's preparation gives 0.68-0.85
      of its <gamma_ms> (the large study's README). In 3D z without rattlers rises by
      0.021-0.025 at L = 6-8. Use it for exploration, not for numbers.
    - ``preparation = "fire"``: random sequential addition at the spec's phi0 0.3 with the drive's FIRE
      finish (from a residual of ``fire_switch_prepare``, 0.1) and time step in the preparation too (2.0 CPU s
      at 2D L = 20; the 3D default before). It, and the same with dt_factor 0.4 alone
      (3.0 s), gave <gamma_ms> 4 % and 7 % above the spec's at L = 20, Sigma = 0.10 with 200 seeds (pulls
      +0.55 and +0.99, KS p 0.22 and 0.04): not rejected at 1 %, not excluded either.
      The riverbed's bed: FIRE leaves it as it was (bed packing fraction at L = 20, 40 seeds), but the
      default there too is the spec's preparation.

    - the larger time step (``larger_dt``, on by default): ``dt_factor = 0.4``, about 3.7 times fewer steps
      (steps go as dt_factor^-0.92, ``grainshear/data/cost_model.json``), stable (a run at 0.9 still reaches
      MS, one at 1.0 does not). Run by run it is not the spec's dynamics: a path that passes close to a
      branch point goes elsewhere (1 of 16 at 2D L = 10, Sigma = 0.17; 3 of 20 in 3D L = 6, 2 of which also
      change when dt is halved instead; most flowing riverbed runs, which are chaotic). As ensembles it is
      validated (``benchmarks/ensembles.py``, each dt with its own preparations, ``docs/results/ensembles/``):
      no KS, Anderson-Darling, Fisher or combined-pull test rejects dt_factor 0.4 against 0.1 at 1 % after
      Bonferroni, nor do the Sigma = 0 phi_ms and z: 3D L = 4, 6 at Sigma = 0.08, 0.11 with 200 runs a point
      (combined pull +0.59; at 50 runs it was +2.14, a fluctuation that 200 runs removed), 2D L = 10, 14, 20
      at Sigma = 0.08, 0.11, 0.13 (+0.43) and the riverbed at L = 20, 40, Sigma' = 0.40, 0.44 (+0.79) with 50
      runs a point so far. dt_factor 0.6 is not used: at 2D L = 20, Sigma = 0.11 its mean is 1.9 times the
      spec's (pull +3.1, not rejected after the correction, but no margin is left). Pass
      ``larger_dt=False`` to compare runs one by one with the spec's dynamics.

    Examples
    --------
    >>> sorted(fast_settings("shear", 2).items())
    [('dt_factor', 0.4), ('finish', 'fire'), ('prepare_dt_factor', 0.1), ('prepare_finish', 'damped')]
    >>> sorted(fast_settings("shear", 2, preparation="fast").items())
    [('dt_factor', 0.4), ('finish', 'fire'), ('fire_switch_prepare', 1.0), ('phi0', 0.6), ('placement', 'pushed')]
    >>> fast_settings("riverbed") == fast_settings("shear", 3)
    True
    >>> fast_settings("shear", 3, larger_dt=False)
    {'finish': 'fire', 'prepare_finish': 'damped'}
    >>> fast_settings("shear", 3, preparation="fire")
    {'finish': 'fire', 'dt_factor': 0.4}
    """
    check_choice("geometry", geometry, GEOMETRIES)
    check_choice("preparation", preparation, PREPARATIONS)
    out: dict[str, str | float] = {"finish": "fire"}
    if preparation == "fast" and geometry == "shear":
        out.update(placement="pushed", phi0=0.6 if dim == 2 else 0.45, fire_switch_prepare=1.0)
    elif preparation == "spec":
        out.update(prepare_finish="damped")
        if larger_dt:
            out["prepare_dt_factor"] = 0.1
    if larger_dt:
        out["dt_factor"] = LARGER_DT_FACTOR
    return out
