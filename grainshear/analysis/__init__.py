"""Finite-size-scaling analysis: ensemble statistics of gamma_ms and the critical fit of Clark et al. (2018).

Pure functions over tables (pandas DataFrames, numpy arrays); nothing here runs a simulation or opens a sweep
(a sweep's run table comes from :func:`grainshear.sweep.load_results`). All quantities are dimensionless
(Sigma = tau/p, strains, Y = <gamma_ms>^-1); L is the box edge in grain diameters D.

Modules, one concept each: :mod:`.ensemble` (statistics of one point's runs), :mod:`.points` (input tables of
the fit), :mod:`.scaling` (the scaling form of Eq. 7 and data in its variables), :mod:`.window_fit` (the
windowed LM fit of App. B), :mod:`.grid` (the brute-force grid search), :mod:`.options` (``FitOptions``),
:mod:`.steps` and :mod:`.checks` (the fit's public steps), :mod:`.critical` (``fit_critical`` and
``FitResult``), :mod:`.agreement` (the one consistency rule), :mod:`.microstructure` (the fits of Sec. III B across ensembles), :mod:`.synthetic`
(ensembles with a known answer).
"""

from .agreement import Agreement, agreement
from .censored import ExponentialFit, censored_mean, exponential_fit, kaplan_meier, km_restricted_mean
from .consistency import Consistency, consistency, joint_region
from .critical import (
    assemble,
    choose_window,
    fit_critical,
    fit_input,
    interval_estimates,
    restart_from_grid,
    run_checks,
    scan_windows,
)
from .ensemble import clean_runs, ensemble_stats
from .grid import GridSearchResult, collapse_quality, grid_search
from .microstructure import JammingFit, SlopeFit, ensemble_mean, jamming_fit, ratio_slope
from .options import FitOptions
from .points import load_points
from .result import FitResult
from .scaling import (
    ScaledData,
    constant_ltilde_curves,
    constant_ltilde_data,
    large_system_limit,
    plateau_amplitude,
    scale_single_branch,
    scale_two_branch,
    scaling_function_f,
    scaling_function_g,
    scaling_variable,
)
from .selection import select_points
from .synthetic import crossover_g, realistic_runs, synthetic_points, synthetic_runs, synthetic_y
from .window_fit import DEFAULT_X_MAX, N_PARAMS

__all__ = [
    "Agreement",
    "FitOptions",
    "agreement",
    "assemble",
    "choose_window",
    "fit_input",
    "interval_estimates",
    "restart_from_grid",
    "run_checks",
    "scan_windows",
    "DEFAULT_X_MAX",
    "N_PARAMS",
    "Consistency",
    "ExponentialFit",
    "FitResult",
    "GridSearchResult",
    "JammingFit",
    "ScaledData",
    "SlopeFit",
    "censored_mean",
    "clean_runs",
    "collapse_quality",
    "consistency",
    "constant_ltilde_curves",
    "constant_ltilde_data",
    "crossover_g",
    "ensemble_mean",
    "ensemble_stats",
    "exponential_fit",
    "fit_critical",
    "grid_search",
    "jamming_fit",
    "joint_region",
    "kaplan_meier",
    "km_restricted_mean",
    "large_system_limit",
    "load_points",
    "plateau_amplitude",
    "ratio_slope",
    "realistic_runs",
    "scale_single_branch",
    "scale_two_branch",
    "scaling_function_f",
    "scaling_function_g",
    "scaling_variable",
    "select_points",
    "synthetic_points",
    "synthetic_runs",
    "synthetic_y",
]
