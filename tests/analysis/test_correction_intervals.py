"""Profile intervals that count a correction to scaling of the expected size (correction='marginal').

f(theta) = min_b [chi^2_b(theta) / s + (b / b_sd)^2]: exact limits (a vanishing prior gives the plain profile
back), the union contains the plain interval, and on data with a correction it widens beta/nu's interval."""

import numpy as np

from grainshear.analysis import FitOptions, choose_window, fit_critical, fit_input, scan_windows
from grainshear.analysis.calibration import CASES, draw
from grainshear.analysis.intervals import correction_profile_intervals, profile_intervals

OPTS = FitOptions(n_bootstrap=0, collapse_check=False)
NAMES = ("sigma_c", "nu", "beta_over_nu")


def _primary(table):
    inp = fit_input(table, OPTS)
    choice = choose_window(inp, scan_windows(inp, OPTS), OPTS)
    p = choice.primary
    err = np.array([choice.lm_err[n] for n in NAMES])
    return (inp.data, p.sel, p.lm.x[:3], err, p.lm.chi2, p.lm.n - 7), inp.bounds


def test_a_vanishing_prior_gives_the_plain_profile_and_any_prior_contains_it():
    args, bounds = _primary(draw(CASES["paper2d_corr"], 7001))
    plain, _ = profile_intervals(*args, bounds)
    tiny, rec = correction_profile_intervals(*args, bounds, 1.0, 1e-9)
    for lvl in ("68", "95"):
        for n in NAMES:
            assert (tiny[lvl][n].low, tiny[lvl][n].high) == (plain[lvl][n].low, plain[lvl][n].high)
    wide, rec = correction_profile_intervals(*args, bounds, 1.0, 2.0)
    assert 0.0 in rec["b"] and min(rec["delta"]) == 0.0
    for lvl in ("68", "95"):
        for n in NAMES:
            assert wide[lvl][n].low <= plain[lvl][n].low and wide[lvl][n].high >= plain[lvl][n].high
    # a correction of the expected size cannot be told from beta/nu on L = 10-40: its interval widens
    w = lambda iv: iv.high - iv.low  # noqa: E731
    assert w(wide["95"]["beta_over_nu"]) > 1.1 * w(plain["95"]["beta_over_nu"])


def test_the_marginal_mode_reports_those_intervals_and_says_so():
    table = draw(CASES["paper2d_corr"], 7002)
    test = fit_critical(table, OPTS.replace(correction="test"))
    marg = fit_critical(table, OPTS.replace(correction="marginal"))
    assert marg.sigma_c == test.sigma_c and marg.beta_over_nu == test.beta_over_nu
    if not marg.correction["decision"]["kept"]:
        lo_t, hi_t = test.ci95["beta_over_nu"]
        lo_m, hi_m = marg.ci95["beta_over_nu"]
        assert lo_m <= lo_t and hi_m >= hi_t and (hi_m - lo_m) > (hi_t - lo_t)
    assert any("count a correction" in d for d in marg.details)
