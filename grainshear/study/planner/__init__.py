"""The study planner: a design's predicted precision of (Sigma_c, nu, beta/nu) and its cost in core-hours,
and the cheapest design that reaches a target (``grainshear plan``).

Modules: :mod:`.design` (a study's design, runs per L), :mod:`.truth` (the scaling form drawn from: the
paper's or a pilot's, with a calibrated g), :mod:`.cost` (core-seconds per run, from a pilot's store or the
engine's cost model), :mod:`.simulate` (synthetic studies fitted as real ones), :mod:`.search` (the design
family and its search), :mod:`.planner` (:func:`plan_study`, :class:`Plan`).
"""

from .cost import EngineRunCost, MeasuredRunCost, RunCost, cost_table, effective_caps, engine_run_cost
from .design import Design, design_from_dict, load_design
from .planner import DEFAULT_DRAWS, DEFAULT_LEVEL, Plan, check_target, parse_target, plan_study
from .simulate import DrawSet, draw_runs, simulate
from .truth import (
    ScalingTruth,
    calibrate_crossover_g,
    calibration_from_points,
    paper_errors,
    paper_truth,
    pilot_truth,
)

__all__ = [
    "DEFAULT_DRAWS",
    "DEFAULT_LEVEL",
    "Design",
    "DrawSet",
    "EngineRunCost",
    "MeasuredRunCost",
    "Plan",
    "RunCost",
    "ScalingTruth",
    "calibrate_crossover_g",
    "calibration_from_points",
    "check_target",
    "cost_table",
    "design_from_dict",
    "draw_runs",
    "effective_caps",
    "engine_run_cost",
    "load_design",
    "paper_errors",
    "paper_truth",
    "parse_target",
    "pilot_truth",
    "plan_study",
    "simulate",
]
