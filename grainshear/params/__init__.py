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
PREPARATION_FIELDS = ("phi0", "placement", "fire_switch_prepare")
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


#: the time step of the fast settings, in units of sqrt(m / K')
LARGER_DT_FACTOR = 0.4


def fast_settings(
    geometry: str = "shear", dim: int = 2, larger_dt: bool = True, fast_preparation: bool | None = None
) -> dict:
    """The fast settings of a geometry, as parameter overrides.

    - ``finish = "fire"``: FIRE relaxes the exponential tail of each stage. In the driven stage it leaves
      each run's value as the damped dynamics gives it (measured: 100 runs of 2D L = 10 and 20 at Sigma =
      0.12, 32 at L = 10, Sigma = 0.06 and 0.17, 20 of 3D L = 6, 12 riverbed runs at L = 20: none changed
      by more than 3e-7 relative);
    - the fast preparation (``fast_preparation``; by default in 2D simple shear only):
      ``placement = "pushed"`` (random centres pushed apart, O(N); see :mod:`grainshear.model.placement`)
      at ``phi0 = 0.6`` in 2D and ``0.45`` in 3D (random sequential addition, O(N^2), cannot place the 3D
      mixture above 0.3), and ``fire_switch_prepare = 1.0`` (FIRE takes the compression over once the
      largest net force is below p D^(d-1)). Median steps per preparation: 0.11 of the spec's at 2D L = 20,
      0.15-0.17 at 3D L = 5-8 (``benchmarks/steps.json``, "preparations"). At 2D L = 20 the Sigma = 0
      ensemble (phi_ms, z without rattlers, fabric anisotropy) is unchanged within errors against the fast
      preparation before it (random sequential addition at phi0 0.45, FIRE from a residual of 0.1); in 3D it
      is not quite: z without rattlers rises by 0.025 +- 0.009 at L = 6 and 0.021 +- 0.007 at L = 8 (and
      phi_ms falls by 0.0011 +- 0.0005 at L = 8), so 3D keeps the preparation before it (phi0 0.3, random
      sequential addition) unless ``fast_preparation=True``. 2D simple shear without it keeps phi0 = 0.45.
      The riverbed keeps its preparation: a bed sedimented from a column at 0.45 is denser (bed packing
      fraction 0.7432 +- 0.0025 against 0.7297 +- 0.0031 at L = 20, 40 seeds), whereas the FIRE finish
      leaves it as it was.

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
    [('dt_factor', 0.4), ('finish', 'fire'), ('fire_switch_prepare', 1.0), ('phi0', 0.6), ('placement', 'pushed')]
    >>> fast_settings("shear", 3)
    {'finish': 'fire', 'dt_factor': 0.4}
    >>> fast_settings("shear", 3, fast_preparation=True)["placement"]
    'pushed'
    >>> fast_settings("riverbed")
    {'finish': 'fire', 'dt_factor': 0.4}
    >>> fast_settings("shear", 3, larger_dt=False)
    {'finish': 'fire'}
    """
    check_choice("geometry", geometry, GEOMETRIES)
    out: dict[str, str | float] = {"finish": "fire"}
    if fast_preparation is None:
        fast_preparation = geometry == "shear" and dim == 2
    if geometry == "shear" and fast_preparation:
        out.update(placement="pushed", phi0=0.6 if dim == 2 else 0.45, fire_switch_prepare=1.0)
    elif geometry == "shear" and dim == 2:
        out["phi0"] = 0.45
    if larger_dt:
        out["dt_factor"] = LARGER_DT_FACTOR
    return out
