"""The study and paper bookkeeping shared by the orchestrator (:mod:`grainshear.reproduce`) and the report
(:mod:`grainshear.report`): the shipped studies and their scales, the published numbers, and the report's
input, :class:`StudyAnalysis`, made from a study's run table.

    scales.py          SCALES, GEOMETRIES, BOOTSTRAP, study_path, load_study (package data)
    paper.py           PAPER_SECTIONS, paper_values (the published numbers)
    analysis_input.py  StudyAnalysis, analyse_table (pure over a run table), value_runs, run_counts
    sweep_input.py     study_table, own_runs, sweep_sessions, analyse_study (read from a sweep directory)
    source_fit.py      fit_source, SourceFit, TableFit: the critical fit of a CSV, a sweep or a reproduce
                       directory, compared with published values (``grainshear fit``)
    planner/           plan_study, Plan: a design's predicted precision and cost (``grainshear plan``);
                       import it as :mod:`grainshear.study.planner` (it loads the sweep and the engine's cost model)

It sits above :mod:`grainshear.analysis` and :mod:`grainshear.sweep` and below the report and the
orchestrator, and imports neither of those.
"""

from .analysis_input import (
    EXTENDED_X_MAX,
    StudyAnalysis,
    analyse_table,
    negative_runs,
    run_counts,
    value_runs,
)
from .paper import PAPER_SECTIONS, SECTION_GEOMETRY, paper_values, paper_values_path
from .scales import (
    BOOTSTRAP,
    GEOMETRIES,
    SCALES,
    check_geometries,
    check_scale,
    fast_study_text,
    load_study,
    study_path,
)
from .source_fit import SourceFit, TableFit, fit_source
from .sweep_input import analyse_study, own_runs, study_table, sweep_sessions

__all__ = [
    "BOOTSTRAP",
    "EXTENDED_X_MAX",
    "GEOMETRIES",
    "PAPER_SECTIONS",
    "SCALES",
    "SECTION_GEOMETRY",
    "SourceFit",
    "StudyAnalysis",
    "TableFit",
    "analyse_study",
    "analyse_table",
    "check_geometries",
    "check_scale",
    "fast_study_text",
    "fit_source",
    "load_study",
    "negative_runs",
    "paper_values",
    "paper_values_path",
    "run_counts",
    "study_path",
    "own_runs",
    "study_table",
    "sweep_sessions",
    "value_runs",
]
