"""The first screen shows the 95 % interval a real FitResult carries (its ``ci95`` dict), not only the
``<name>_ci95`` attributes of a dict or a stand-in (a medium study's report once said "not computed" beside a
fit that had its intervals)."""

from grainshear.analysis import fit_critical, synthetic_points
from grainshear.report.headline import NOT_COMPUTED, fit_interval, format_interval


def test_a_real_fit_gives_its_intervals_to_the_first_screen():
    fit = fit_critical(synthetic_points(seed=6, n_runs=200), grid=False, collapse_check=False)
    for name in ("sigma_c", "nu", "beta_over_nu"):
        lo, hi = fit.ci95[name]
        assert fit_interval(fit, name) == fit.ci95[name]
        assert format_interval(fit_interval(fit, name)) == f"[{lo:.3g}, {hi:.3g}]"
        assert fit_interval(fit.to_dict(), name) == [lo, hi]  # the JSON form: <name>_ci95
    bare = fit_critical(
        synthetic_points(seed=6, n_runs=200), grid=False, collapse_check=False, intervals=False
    )
    assert format_interval(fit_interval(bare, "sigma_c")) == NOT_COMPUTED
