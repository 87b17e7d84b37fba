"""Finite-size-scaling analysis: ensemble statistics of gamma_ms and the critical fit of Clark et al. (2018).

Pure functions over tables (pandas DataFrames, numpy arrays); nothing here runs a simulation. All quantities
are dimensionless (Sigma = tau/p, strains, Y = <gamma_ms>^-1); L is the box edge in grain diameters D.
"""

from .ensemble import (
    ExponentialFit,
    censored_mean,
    clean_runs,
    ensemble_stats,
    exponential_fit,
    kaplan_meier,
    km_restricted_mean,
)
from .scaling import (
    DEFAULT_X_MAX,
    N_PARAMS,
    FitResult,
    GridSearchResult,
    ScaledData,
    collapse_quality,
    constant_ltilde_curves,
    constant_ltilde_data,
    fit_critical,
    grid_search,
    large_system_limit,
    load_points,
    plateau_amplitude,
    scale_single_branch,
    scale_two_branch,
    scaling_function_f,
    scaling_function_g,
    scaling_variable,
)
from .synthetic import crossover_g, synthetic_points, synthetic_runs, synthetic_y

__all__ = [
    "DEFAULT_X_MAX",
    "N_PARAMS",
    "ExponentialFit",
    "FitResult",
    "GridSearchResult",
    "ScaledData",
    "censored_mean",
    "clean_runs",
    "crossover_g",
    "collapse_quality",
    "constant_ltilde_curves",
    "constant_ltilde_data",
    "ensemble_stats",
    "exponential_fit",
    "fit_critical",
    "grid_search",
    "kaplan_meier",
    "km_restricted_mean",
    "large_system_limit",
    "load_points",
    "plateau_amplitude",
    "scale_single_branch",
    "scale_two_branch",
    "scaling_function_f",
    "scaling_function_g",
    "scaling_variable",
    "synthetic_points",
    "synthetic_runs",
    "synthetic_y",
]
