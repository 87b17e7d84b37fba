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
from .base import DAMPING_MODES, FINISHES, GEOMETRIES, PLATE_CHECKS, ModelParams, describe, param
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
    "PLATE_CHECKS",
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

#: fields added after the first release, with the defaults that leave a run as it was: ids of runs (sweep
#: task and preparation ids) omit them at these values, so that existing sweeps resume unchanged
LATER_FIELDS = {"finish": "damped", "fire_switch": 3e-3, "fire_verify": 0.1, "fire_switch_prepare": 0.1}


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


def fast_settings(geometry: str = "shear", dim: int = 2, larger_dt: bool = False) -> dict:
    """The fast settings of a geometry, as parameter overrides.

    - ``finish = "fire"``: FIRE relaxes the exponential tail of each stage. In the driven stage it leaves
      each run's value as the damped dynamics gives it (measured: 100 runs of 2D L = 10 and 20 at Sigma =
      0.12, 32 at L = 10, Sigma = 0.06 and 0.17, 20 of 3D L = 6, 12 riverbed runs at L = 20: none changed
      by more than 3e-7 relative);
    - ``phi0 = 0.45`` in 2D simple shear, a denser random start (less compression to do; random sequential
      addition placed every one of 60 seeds at L = 3-10 and 15 at L = 20, where 0.5 failed at L = 6; phi_ms
      and z without rattlers of the Sigma = 0 ensemble unchanged within errors). 3D keeps 0.3: random
      sequential addition of the 3D mixture does not reach 0.35 reliably. The riverbed keeps 0.3: a bed
      sedimented from a column at 0.45 is denser (bed packing fraction 0.7432 +- 0.0025 against
      0.7297 +- 0.0031 at L = 20, 40 seeds), whereas the FIRE finish leaves it as it was.

    ``larger_dt`` adds ``dt_factor = 0.4``: four times fewer steps again, stable (a run at 0.9 still reaches
    MS, one at 1.0 does not), and in 2D at Sigma = 0.12 every gamma_ms agreed with dt_factor 0.1 to 3e-7.
    But a run whose path passes close to a branch point goes elsewhere: 1 of 16 at 2D L = 10, Sigma = 0.17,
    3 of 20 in 3D L = 6 (2 of which also change, by 1.7 and 6.5 %, when dt is halved instead: the spec's
    dt is not converged for them either), and most flowing riverbed runs (which are chaotic: halving dt changes 9 of
    12 at L = 20, Sigma' = 0.45). So it is for ensembles, and is not part of the default fast settings.

    Examples
    --------
    >>> sorted(fast_settings("shear", 2).items())
    [('finish', 'fire'), ('phi0', 0.45)]
    >>> fast_settings("shear", 3, larger_dt=True)["dt_factor"]
    0.4
    """
    check_choice("geometry", geometry, GEOMETRIES)
    out: dict[str, str | float] = {"finish": "fire"}
    if geometry == "shear" and dim == 2:
        out["phi0"] = 0.45
    if larger_dt:
        out["dt_factor"] = 0.4
    return out
