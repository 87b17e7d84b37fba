"""The one registry of contact laws and floors: each name and the integer code the engine's kernels use.

Parameters check names against it (:mod:`grainshear.params`), geometries build their floors from it and the
engine translates names to kernel codes through :func:`law_code` and :func:`floor_code`
(:mod:`grainshear.engine.kernels` branches on these integers). Units: D = m = p = 1 (or g' = 1).

======================  ====  ==================================================================
name                    code  meaning
======================  ====  ==================================================================
law ``inverse``         0     Eq. (A3), F = K (D_ij / r - 1) r_hat (the shear geometry's default)
law ``linear``          1     App. A2, F = K (1 - r / D_ij) r_hat (the riverbed's default)
floor ``frozen_lattice`` 0    frozen particles: a copy of the plate lattice at y = 0
floor ``flat_noslip``   1     a flat mirror wall at y = 0, no-slip for touching grains
======================  ====  ==================================================================
"""

from __future__ import annotations

from types import MappingProxyType

from ..errors import ParameterError

#: contact law name -> kernel code (``law`` in :mod:`grainshear.engine.kernels`)
FORCE_LAW_CODES = MappingProxyType({"inverse": 0, "linear": 1})
#: floor name -> kernel code (``floor_kind`` in :mod:`grainshear.engine.kernels`)
FLOOR_CODES = MappingProxyType({"frozen_lattice": 0, "flat_noslip": 1})
#: the names, in the order messages list them
FORCE_LAWS = tuple(FORCE_LAW_CODES)
FLOORS = tuple(FLOOR_CODES)


def _code(kind: str, table, name) -> int:
    try:
        return table[name]
    except (KeyError, TypeError):
        raise ParameterError(f"{kind} must be one of {', '.join(map(repr, table))} (got {name!r})") from None


def law_code(name: str) -> int:
    """The kernel code of contact law ``name``.

    >>> law_code("linear")
    1
    """
    return _code("force_law", FORCE_LAW_CODES, name)


def floor_code(name: str) -> int:
    """The kernel code of floor ``name``.

    >>> floor_code("frozen_lattice")
    0
    """
    return _code("floor", FLOOR_CODES, name)


def has_floor_particles(name: str) -> bool:
    """True for a floor made of frozen particles (part of the pair list), False for a flat wall."""
    return floor_code(name) == FLOOR_CODES["frozen_lattice"]
