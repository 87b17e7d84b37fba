"""The engine's configuration: :class:`~grainshear.model.description.SystemDescription`, the plain
description of a system that a geometry builds (model layer) and the engine reads, under the engine's name."""

from ..model.description import SystemDescription

#: the engine's name for the model's plain description of one run (the same class)
EngineConfig = SystemDescription

__all__ = ["EngineConfig"]
