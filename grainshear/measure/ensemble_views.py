"""Moved: the fits across ensembles live in :mod:`grainshear.analysis.microstructure`.

Kept only while ``grainshear.reproduce`` imports ``jamming_fit`` and ``ratio_slope`` from here; import them
from :mod:`grainshear.analysis` (or its ``microstructure`` module) instead. To be removed with that import.
"""

from ..analysis.microstructure import jamming_fit, ratio_slope

__all__ = ["jamming_fit", "ratio_slope"]
