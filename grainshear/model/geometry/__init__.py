"""Geometries by name: protocols, sweeps and the CLI reach every geometry through :func:`get_geometry`."""

from ...errors import ParameterError
from .shear_plate import ShearPlate

_REGISTRY = {"shear": ShearPlate}


def register(cls) -> None:
    _REGISTRY[cls.name] = cls


def get_geometry(name: str):
    """The Geometry object for ``name`` ("shear" or "riverbed")."""
    if name == "riverbed" and "riverbed" not in _REGISTRY:
        from . import riverbed  # noqa: F401  (registers itself)
    try:
        return _REGISTRY[name]()
    except KeyError:
        raise ParameterError(
            f"geometry must be one of {sorted(set(_REGISTRY) | {'riverbed'})} (got {name!r})"
        ) from None
