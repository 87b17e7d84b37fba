"""The Geometry interface: what protocols, sweeps and the CLI need to know of a system, reached by name.

A geometry builds the random initial packing of a seed, gives the engine its constants for the preparation
stage (driving off) and the driven stage, and measures the run's order parameter between two MS packings.
Nothing geometry-specific enters the engine beyond body forces and boundary terms (a :class:`~grainshear.model.description.SystemDescription`).
"""

from __future__ import annotations

from typing import Protocol

from ..description import SystemDescription
from ..state import Packing


class Geometry(Protocol):
    name: str
    #: the order parameter's name in results: "gamma_ms" (plate strain) or "delta_ms" (grain displacement)
    observable: str

    def initial_packing(self, params, seed: int) -> Packing:
        """Random, non-overlapping, dilute initial state of this seed (units of D, m)."""

    def engine_config(self, params, packing: Packing, driven: bool) -> SystemDescription:
        """Engine constants; ``driven`` False is the Sigma = 0 preparation stage."""

    def measure(self, initial: Packing, final: Packing) -> float:
        """The order parameter between two MS packings (dimensionless strain, or displacement in D)."""

    def caps(self, params) -> tuple:
        """(strain cap applied inside the kernel or 0, cap on |order parameter| between blocks or None)."""

    def packing_fraction(self, packing: Packing) -> float:
        """Packing fraction of an MS packing, dimensionless."""

    def extras(self, packing: Packing) -> dict:
        """Geometry-specific scalars of a final packing (plate height, bed height...)."""

    def progress_value(self, initial: Packing, sim) -> float:
        """The order parameter so far, from a running Simulation (for progress and caps)."""
