"""Protocols: preparation of the Sigma = 0 MS packing and the driven run to the next MS packing."""

from .prepare import iter_prepare, prepare_packing
from .results import PrepareResult, Progress, RunResult
from .shear_to_ms import iter_shear, run_once, shear_to_ms

__all__ = [
    "PrepareResult",
    "Progress",
    "RunResult",
    "iter_prepare",
    "iter_shear",
    "prepare_packing",
    "run_once",
    "shear_to_ms",
]
