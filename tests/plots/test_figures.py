"""The paper figures of the critical scaling (Figs. 2-4, 7-10) from synthetic tables with a known answer:
what is drawn (which points, where, in which colour), the axes and labels, and bad input."""

import io

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from PIL import Image

from grainshear.analysis import ensemble_stats, fit_critical, synthetic_runs
from grainshear.analysis.scaling import scale_single_branch, scale_two_branch
from grainshear.errors import ParameterError
from grainshear.plots import figures as F
from grainshear.plots.style import RC, figure_style, new_axes, save, size_colours

SIZES = (7, 10, 14, 20)
SIGMAS = (0.06, 0.08, 0.09, 0.1, 0.105, 0.11, 0.115, 0.12, 0.13, 0.14, 0.16)
TRUTH = {"sigma_c": 0.11, "nu": 1.84, "beta_over_nu": 0.57}


@pytest.fixture(scope="module")
def runs():
    return synthetic_runs(L=SIZES, sigma=SIGMAS, n_runs=40, strain_cap=30.0, seed=3)


@pytest.fixture(scope="module")
def points(runs):
    return ensemble_stats(runs)


@pytest.fixture(scope="module")
def fit(runs):
    return fit_critical(runs, n_bootstrap=0, grid=False)


def xy(c):
    """(x, y) float arrays of an errorbar container's data line."""
    x, y = c.lines[0].get_data()
    return np.asarray(x, dtype=float), np.asarray(y, dtype=float)


def errorbar_data(ax):
    """(label, x, y, colour) of every errorbar container on the axes."""
    return [(c.get_label(), *xy(c), c.lines[0].get_color()) for c in ax.containers]


# ----------------------------------------------------------------------------------------------------------
# style


def test_style_is_a_context_not_global():
    import matplotlib as mpl

    before = mpl.rcParams["font.family"]
    with figure_style():
        assert mpl.rcParams["mathtext.fontset"] == RC["mathtext.fontset"]
    assert mpl.rcParams["font.family"] == before


def test_no_pyplot_and_agg_canvas(points):
    ax = F.fig2c_mean_strain(points, geometry="shear2d")
    assert type(ax.figure.canvas).__name__ == "FigureCanvasAgg"


def test_size_colours_one_per_value_in_order():
    c = size_colours([20, 7, 10, 7])
    assert list(c) == [7, 10, 20]
    assert len(set(c.values())) == 3


def test_save_writes_valid_png_and_pdf(tmp_path):
    ax = new_axes()
    ax.plot([0, 1], [0, 1])
    paths = save(ax.figure, tmp_path / "f")
    assert [p.rsplit(".", 1)[1] for p in paths] == ["png", "pdf"]
    with Image.open(paths[0]) as im:
        assert im.format == "PNG" and im.size[0] > 100
    with open(paths[1], "rb") as fh:
        assert fh.read(5) == b"%PDF-"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.pdf", "f.png"]  # no temporary left


def test_tidy_log_axis_plain_numbers():
    ax = new_axes()
    ax.plot([50, 400], [0.3, 3])
    ax.set_xscale("log")
    ax.set_yscale("log")
    F.tidy_log_axis(ax.yaxis)
    ax.figure.canvas.draw()
    labels = [t.get_text() for t in ax.yaxis.get_ticklabels(which="both") if t.get_text()]
    assert "1" in labels and not any("times" in t or "^" in t for t in labels)


# ----------------------------------------------------------------------------------------------------------
# Fig. 2(a, b)


def test_distribution_one_curve_per_L_normalised(runs):
    ax = F.fig2ab_distribution(runs, 0.08, geometry="shear3d", bins=8)
    lines = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert [ln.get_label() for ln in lines] == [f"$L = {L}$" for L in SIZES]
    assert ax.get_yscale() == "log"
    assert ax.get_legend().get_title().get_text() == r"$\Sigma = 0.08$"
    # the histogram of the completed runs, normalised by every run: sum(density * width) <= 1
    sel = runs[(runs.sigma == 0.08) & (runs.L == SIZES[0])]
    _, y = lines[0].get_data()
    edges = np.histogram_bin_edges(sel.gamma_ms[~sel.censored], bins=8)
    assert np.all(y > 0) and np.sum(y * np.diff(edges)[: y.size]) <= 1.0 + 1e-9
    # each L has its dashed exponential with the same colour
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == len(SIZES)
    assert [d.get_color() for d in dashed] == [ln.get_color() for ln in lines]


def test_distribution_picks_nearest_sigma(runs):
    ax = F.fig2ab_distribution(runs, 0.081, geometry="shear2d")
    assert "0.08" in ax.get_legend().get_title().get_text()
    assert F.nearest_sigma([0.1, 0.2], 0.15) == 0.1


def test_distribution_counts_a_run_that_slid_back_at_zero(runs):
    """gamma_ms is signed; the exponential diagnostic sees max(gamma_ms, 0), so a run below zero is drawn in
    the first bin (as the fit's KS check counts it), not refused."""
    r = runs.copy()
    first = r.index[(r.sigma == 0.08) & (r.L == SIZES[0]) & ~r.censored][0]
    r.loc[first, "gamma_ms"] = -0.004
    ax = F.fig2ab_distribution(r, 0.08, geometry="shear3d", bins=8)
    x, _ = next(ln for ln in ax.get_lines() if ln.get_marker() == "o").get_data()
    sel = r[(r.sigma == 0.08) & (r.L == SIZES[0]) & ~r.censored].gamma_ms.clip(lower=0.0)
    edges = np.histogram_bin_edges(sel, bins=8)
    assert edges[0] == 0.0 and x.min() < edges[1]


def test_distribution_riverbed_uses_delta():
    r = synthetic_runs(L=(5, 10), sigma=(0.3, 0.5), n_runs=20, seed=1).rename(
        columns={"gamma_ms": "delta_ms"}
    )
    ax = F.fig2ab_distribution(r, 0.3, geometry="riverbed")
    assert "delta" in ax.get_xlabel() and r"\Sigma'" in ax.get_legend().get_title().get_text()
    with pytest.raises(ParameterError, match="gamma_ms"):
        F.fig2ab_distribution(r, 0.3, geometry="shear2d")


def test_distribution_needs_completed_runs(runs):
    r = runs.copy()
    r["censored"] = True
    with pytest.raises(ParameterError, match="completed runs"):
        F.fig2ab_distribution(r, 0.08)


# ----------------------------------------------------------------------------------------------------------
# Fig. 2(c)


def test_mean_against_N_log_axes_solid_and_dashed(points):
    ax = F.fig2c_mean_strain(points, geometry="shear3d", sigma_c=0.1)
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    data = errorbar_data(ax)
    assert len(data) == len(SIGMAS)
    for (label, x, y, _), s in zip(data, SIGMAS):
        g = points[points.sigma == s].sort_values("L")
        np.testing.assert_allclose(x, np.asarray(SIZES, float) ** 3)  # N = L^3 in 3D
        np.testing.assert_allclose(y, g["mean"])
        assert f"= {s:g}$" in label
    styles = {c.get_label(): c.lines[0].get_linestyle() for c in ax.containers}
    assert styles[r"$\Sigma = 0.16$"] == "--"  # X = 0.6 >= 0.5
    assert styles[r"$\Sigma = 0.06$"] == "-"  # X = 0.4
    # error bars are the standard errors of the mean
    seg = ax.containers[0].lines[2][0].get_segments()
    g = points[points.sigma == SIGMAS[0]].sort_values("L")
    np.testing.assert_allclose([s[1, 1] - s[0, 1] for s in seg], 2 * g["mean_err"], rtol=1e-9)
    assert ax.get_xlabel() == "$N = L^3$"


def test_mean_against_N_in_2d_and_riverbed(points):
    ax = F.fig2c_mean_strain(points, geometry="shear2d")
    np.testing.assert_allclose(xy(ax.containers[0])[0], np.asarray(SIZES, float) ** 2)
    assert {c.lines[0].get_linestyle() for c in ax.containers} == {"-"}  # no Sigma_c: all solid
    rb = points.copy()
    ax = F.fig2c_mean_strain(rb, geometry="riverbed")
    np.testing.assert_allclose(xy(ax.containers[0])[0], 5.0 * np.asarray(SIZES, float))
    assert "delta" in ax.get_ylabel()


def test_mean_drops_points_with_every_run_censored(points):
    p = points.copy()
    p.loc[0, "mean"] = np.inf
    ax = F.fig2c_mean_strain(p, geometry="shear2d")
    assert sum(len(xy(c)[0]) for c in ax.containers) == len(points) - 1


# ----------------------------------------------------------------------------------------------------------
# Fig. 2(d) and its inset


def test_collapse_draws_scaled_points_per_L(points, fit):
    ax = F.fig2d_collapse(points, fit, geometry="shear3d")
    sd = scale_two_branch(points, fit.sigma_c, fit.nu, fit.beta_over_nu)
    xs = np.concatenate([xy(c)[0] for c in ax.containers])
    ys = np.concatenate([xy(c)[1] for c in ax.containers])
    far = np.abs(sd.sigma - fit.sigma_c) >= 1e-3 * fit.sigma_c  # points at Sigma_c itself are left out
    assert xs.size == far.sum() == sd.x.size - ax.n_left_out
    np.testing.assert_allclose(np.sort(xs), np.sort(sd.x[far]))
    np.testing.assert_allclose(np.sort(ys), np.sort(sd.y[far]))
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    labels = [c.get_label() for c in ax.containers if not c.get_label().startswith("_")]
    assert labels == [f"$L = {L}$" for L in SIZES]
    # the fitted exponents are in the title, the inset has Y vs Sigma and the large-system limit
    assert f"{fit.nu:.3g}" in ax.get_title() and f"{fit.sigma_c:.4g}" in ax.get_title()
    inset = ax.child_axes[0]
    assert len(inset.containers) == len(SIZES)
    assert any(ln.get_linestyle() == "--" for ln in inset.get_lines())
    A, _, n = ax.amplitude
    assert A > 0 and n >= 1


def test_collapse_open_markers_above_sigma_c(points, fit):
    ax = F.fig2d_collapse(points, fit, geometry="shear2d", inset=False)
    face = {
        c.lines[0].get_markerfacecolor() if isinstance(c.lines[0].get_markerfacecolor(), str) else "filled"
        for c in ax.containers
    }
    assert "none" in face and "filled" in face
    assert not ax.child_axes


def test_collapse_with_mapping_and_near_critical_point_left_out(points):
    crit = dict(TRUTH)
    ax = F.fig2d_collapse(points, crit, geometry="shear2d")
    assert ax.n_left_out == 0
    crit["sigma_c"] = 0.11 * (1 + 1e-5)  # a measured Sigma within 1e-3 of Sigma_c: left out of the main panel
    ax = F.fig2d_collapse(points, crit, geometry="shear2d")
    assert ax.n_left_out == len(SIZES)


def test_collapse_bad_critical_values(points):
    with pytest.raises(ParameterError, match="nu"):
        F.fig2d_collapse(points, {"sigma_c": 0.11, "nu": -1.0, "beta_over_nu": 0.5})
    with pytest.raises(ParameterError, match="beta_over_nu"):
        F.fig2d_collapse(points, {"sigma_c": 0.11, "nu": 1.0})
    with pytest.raises(ParameterError, match="critical values are needed"):
        F.fig2d_collapse(points, None)
    with pytest.raises(ParameterError, match="lacks column"):
        F.fig2d_collapse(points.drop(columns="y_err"), TRUTH)


def test_y_vs_sigma_panel(points, fit):
    ax = F.fig_y_vs_sigma(points, fit, geometry="shear2d")
    assert len(ax.containers) == len(SIZES)
    assert any(ln.get_linestyle() == "--" for ln in ax.get_lines())
    ax = F.fig_y_vs_sigma(points, None, geometry="shear2d")
    assert len(ax.containers) == len(SIZES) and not any(ln.get_linestyle() == "--" for ln in ax.get_lines())


# ----------------------------------------------------------------------------------------------------------
# Fig. 7


def test_single_branch_with_fitted_g(points, fit):
    ax = F.fig7_single_branch(points, fit, geometry="shear3d")
    sd = scale_single_branch(points, fit.sigma_c, fit.nu, fit.beta_over_nu)
    xs = np.concatenate([xy(c)[0] for c in ax.containers])
    np.testing.assert_allclose(np.sort(xs), np.sort(sd.x))
    curve = [ln for ln in ax.get_lines() if ln.get_label() == "fit $g(u)$"]
    assert len(curve) == 1
    u, g = curve[0].get_data()
    np.testing.assert_allclose(g, fit.g(u))
    inwin = fit.points["in_window"].to_numpy()
    assert u.min() >= sd.x[inwin].min() - 1e-12 and u.max() <= sd.x[inwin].max() + 1e-12
    assert ax.get_yscale() == "log" and "u" in ax.get_xlabel()


def test_single_branch_window_only(points, fit):
    ax = F.fig7_single_branch(points, fit, window_only=True)
    n = sum(len(xy(c)[0]) for c in ax.containers)
    assert n == int(fit.points["in_window"].sum())


# ----------------------------------------------------------------------------------------------------------
# Figs. 8, 9


def test_window_scan_four_panels(fit):
    fig = F.fig8_window_scan(fit.windows, geometry="riverbed", primary=(fit.X_max, fit.L_min))
    assert isinstance(fig, Figure) and len(fig.axes) == 4
    ok = fit.windows[fit.windows.status == "ok"]
    a_nu = fig.axes[0]
    xs = np.concatenate([xy(c)[0] for c in a_nu.containers])
    ys = np.concatenate([xy(c)[1] for c in a_nu.containers])
    assert xs.size == len(ok)
    np.testing.assert_allclose(np.sort(ys), np.sort(ok["nu"].to_numpy(float)))
    assert fig.axes[1].get_ylabel() == r"$\Sigma'_c$" and fig.axes[3].get_ylabel() == r"$\chi^2/n$"
    stars = [ln for ln in fig.axes[0].get_lines() if ln.get_marker() == "*"]
    assert len(stars) == 1
    np.testing.assert_allclose(stars[0].get_data()[1], [fit.nu])


def test_window_scan_nothing_fitted(fit):
    w = fit.windows.copy()
    w["status"] = "too few points"
    with pytest.raises(ParameterError, match="no window"):
        F.fig8_window_scan(w)


# ----------------------------------------------------------------------------------------------------------
# Fig. 10


def test_constant_ltilde_data_and_curves(points, fit):
    lts = F.default_ltilde(points, fit)
    ax = F.fig10_constant_ltilde(points, fit, geometry="shear2d", ltilde_inv=lts)
    labels = [c.get_label() for c in ax.containers]
    assert labels == [rf"$\tilde L^{{-1}} = {v:g}$" for v in lts]
    from grainshear.analysis import constant_ltilde_data

    d = constant_ltilde_data(points, fit.sigma_c, fit.nu, lts)
    assert len(d)
    for c, lt in zip(ax.containers, lts):
        _, y = xy(c)
        np.testing.assert_allclose(y, d[d.ltilde_inv == lt]["y"].to_numpy(float))
    solid = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-" and ln.get_label().startswith("_")]
    assert solid, "the A|Sigma - Sigma_c|^beta curves"


def test_constant_ltilde_default_values(points, fit):
    vals = F.default_ltilde(points, fit)
    assert 1 <= len(vals) <= 3 and all(v > 0 for v in vals)
    ax = F.fig10_constant_ltilde(points, fit)
    assert len(ax.containers) == len(vals)


def test_constant_ltilde_needs_coeffs(points):
    with pytest.raises(ParameterError, match="coeffs"):
        F.fig10_constant_ltilde(points, TRUTH)


# ----------------------------------------------------------------------------------------------------------
# drawing on a given Axes, and rendering


def test_draws_on_given_axes_and_renders(points, fit, runs):
    from grainshear.plots.style import new_figure

    fig = new_figure(ncols=2)
    a, b = fig.subplots(1, 2)
    assert F.fig2c_mean_strain(points, a) is a
    assert F.fig7_single_branch(points, fit, b) is b
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unknown_geometry(points):
    with pytest.raises(ParameterError, match="geometry"):
        F.fig2c_mean_strain(points, geometry="shear4d")


def test_empty_table():
    with pytest.raises(ParameterError, match="empty"):
        F.fig2c_mean_strain(pd.DataFrame(columns=["sigma", "L", "mean", "mean_err"]))
