"""Packing fraction of an MS packing: grain volume over the volume between the walls' surfaces.

Simple shear uses the spec's height h = y_plate - 1 (one implementation,
:func:`grainshear.model.geometry.shear_plate.phi_ms`, re-exported here); the riverbed has no plate and uses
its geometry's whole-bed value. Dimensionless.
"""

from __future__ import annotations

from ..errors import ParameterError
from ..model.geometry import get_geometry
from ..model.geometry.shear_plate import phi_ms
from ..model.state import Packing

__all__ = ["gap_height", "packing_fraction", "phi_ms"]


def gap_height(packing: Packing) -> float:
    """h = y_plate - 1, the gap between the surfaces of the floor and plate particles (both of diameter 1,
    the floor's centres at y = 0), in D. The height in :func:`phi_ms` and in the stress volume of Eq. (8).

    Raises ParameterError for a packing without a plate.
    """
    if packing.plate_offsets.shape[0] == 0:
        raise ParameterError("the packing has no plate, so h = y_plate - 1 is undefined")
    return float(packing.plate_pos[1]) - 1.0


def packing_fraction(packing: Packing) -> float:
    """phi_ms of a packing of either geometry (``meta["geometry"]``, default "shear"), dimensionless.

    Simple shear: (sum of grain volumes) / (L^(d-1) h), h = y_plate - 1 (spec, "Measurements").
    Riverbed: the geometry's whole-bed fraction (grain area over L times the bed's top height).
    """
    name = (packing.meta or {}).get("geometry", "shear")
    if name == "shear":
        if packing.plate_offsets.shape[0] == 0:
            raise ParameterError("a shear packing needs a plate for phi_ms (h = y_plate - 1); it has none")
        return phi_ms(packing)
    return float(get_geometry(name).packing_fraction(packing))
