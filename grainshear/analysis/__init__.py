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

__all__ = [
    "ExponentialFit",
    "censored_mean",
    "clean_runs",
    "ensemble_stats",
    "exponential_fit",
    "kaplan_meier",
    "km_restricted_mean",
]
