"""Figures 5 and 6 from a synthetic run table: what is drawn, with which data, labels and fitted lines."""

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from grainshear.errors import ParameterError
from grainshear.plots.microstructure import (
    figure5,
    figure6,
    plot_jamming_loglog,
    plot_phi_vs_L,
    plot_phi_vs_sigma,
    plot_ratio_vs_sigma,
    plot_vs_sigma,
)

SIZES = (4, 8, 16)
SIGMAS = (0.0, 0.05, 0.1)


def table(dim=3, runs=20, seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    for L in SIZES:
        for s in SIGMAS:
            for _ in range(runs):
                rows.append(
                    dict(
                        dim=dim,
                        L=L,
                        sigma=s,
                        censored=False,
                        phi_ms=0.643 - 0.1 * L**-1.25 + 1e-3 * rng.standard_normal(),
                        stress_ratio_xy=-s + 1e-3 * rng.standard_normal(),
                        fabric_ratio_xy=-0.4 * s + 1e-2 * rng.standard_normal(),
                        lambda_x=0.1 / L + 0.01 * rng.standard_normal(),
                        lambda_z=0.05 / L + 0.01 * rng.standard_normal() if dim == 3 else np.nan,
                        rho_x=0.2 / L + 0.01 * rng.standard_normal(),
                        rho_z=0.1 / L + 0.01 * rng.standard_normal() if dim == 3 else np.nan,
                    )
                )
    return pd.DataFrame(rows)


def errorbar_data(ax):
    """(label, x, y) of every errorbar container on the axes."""
    return [(c.get_label(), *c.lines[0].get_data()) for c in ax.containers]


def test_phi_vs_sigma_one_curve_per_L_with_means():
    t = table()
    ax = plot_phi_vs_sigma(t)
    data = errorbar_data(ax)
    assert [d[0] for d in data] == [f"$L = {L}$" for L in SIZES]
    colours = {c.lines[0].get_color() for c in ax.containers}
    assert len(colours) == len(SIZES)
    for (_label, x, y), L in zip(data, SIZES):
        np.testing.assert_allclose(x, SIGMAS)
        np.testing.assert_allclose(y, [t[(t.L == L) & (t.sigma == s)].phi_ms.mean() for s in SIGMAS])
    assert ax.get_xlabel() == r"$\Sigma$" and "phi" in ax.get_ylabel()
    assert isinstance(ax.figure, Figure)


def test_error_bars_are_standard_errors():
    t = table()
    ax = plot_vs_sigma(t, "lambda_x")
    c = ax.containers[0]  # L = 4
    seg = c.lines[2][0].get_segments()  # one vertical segment per point
    half = [0.5 * (s[1, 1] - s[0, 1]) for s in seg]
    g = t[t.L == SIZES[0]].groupby("sigma").lambda_x
    np.testing.assert_allclose(half, (g.std(ddof=1) / np.sqrt(g.count())).to_numpy(), rtol=1e-12)


def test_phi_vs_L_has_fitted_phi_J_line_and_log_inset():
    ax = plot_phi_vs_L(table())
    fit = ax.jamming_fit
    assert fit.phi_J == pytest.approx(0.643, abs=3e-3) and fit.nu_J == pytest.approx(0.8, abs=0.2)
    hlines = [ln for ln in ax.get_lines() if np.allclose(ln.get_ydata(), fit.phi_J)]
    assert hlines, "no phi_J line"
    (inset,) = ax.child_axes
    assert inset.get_xscale() == "log" and inset.get_yscale() == "log"
    assert "phi_J" in inset.get_ylabel()
    (line,) = inset.get_lines()[-1:]
    x, y = line.get_data()
    slope = np.diff(np.log(y)) / np.diff(np.log(x))
    np.testing.assert_allclose(slope, -1.0 / fit.nu_J, rtol=1e-10)  # a straight line of slope -1/nu_J
    # fixed phi_J: the dashed line sits at the given value
    ax2 = plot_phi_vs_L(table(), phi_J=0.643)
    assert ax2.jamming_fit.fixed_phi_J and ax2.jamming_fit.phi_J == 0.643


def test_jamming_panel_with_fixed_phi_J():
    t = table()
    ax = plot_jamming_loglog(t, phi_J=0.643)
    fit = ax.jamming_fit
    assert fit.fixed_phi_J and fit.nu_J == pytest.approx(0.8, abs=0.1)
    x, y = ax.containers[0].lines[0].get_data()
    means = t.groupby("L").phi_ms.mean()
    np.testing.assert_allclose(y, 0.643 - means.loc[list(x)].to_numpy())
    with pytest.raises(ParameterError):
        plot_jamming_loglog(t[t.L == 4])


def test_ratio_plots_carry_the_fitted_slope():
    t = table()
    ax = plot_ratio_vs_sigma(t, "fabric")
    assert ax.slope_fit.a == pytest.approx(0.4, abs=0.02)
    fitted = [ln for ln in ax.get_lines() if "a =" in ln.get_label()]
    assert len(fitted) == 1
    x, y = fitted[0].get_data()
    np.testing.assert_allclose(y, -ax.slope_fit.a * x)
    st = plot_ratio_vs_sigma(t, "stress")
    assert st.slope_fit.a == pytest.approx(1.0, abs=0.01)
    assert any(ln.get_label() == r"$-\Sigma$" for ln in st.get_lines())
    assert st.get_ylabel() == r"$\sigma_{xy}/\sigma_{yy}$"
    with pytest.raises(ParameterError, match="which"):
        plot_ratio_vs_sigma(t, "strain")


def test_figures_have_the_paper_panels(tmp_path):
    f5 = figure5(table())
    assert [a.get_title(loc="left") for a in f5.axes] == ["(a)", "(b)", "(b, inset)"]
    assert f5.axes[2].get_xscale() == "log" and f5.axes[2].get_yscale() == "log"
    # too few sizes for the jamming fit: the log panel is left out, the rest is drawn
    f5_two = figure5(table()[lambda t: t.L != 16])
    assert [a.get_title(loc="left") for a in f5_two.axes] == ["(a)", "(b)"]
    f6 = figure6(table(dim=3))
    titles = sorted(a.get_title(loc="left") for a in f6.axes)
    assert titles == ["(b)", "(c)", "(d)", "(f)", "(g)", "(h)"]
    f6_2d = figure6(table(dim=2))
    assert sorted(a.get_title(loc="left") for a in f6_2d.axes) == ["(b)", "(c)", "(f)", "(g)"]
    # drawing parses every mathtext label (the 3D figure's extra panels use the same label forms)
    for name, fig in (("f5", f5), ("f6", f6_2d)):
        path = tmp_path / f"{name}.png"
        fig.savefig(path, dpi=40)
        assert path.stat().st_size > 5000


def test_missing_column_and_mixed_dimensions_raise():
    t = table().drop(columns="rho_x")
    with pytest.raises(ParameterError, match="rho_x"):
        plot_vs_sigma(t, "rho_x")
    both = pd.concat([table(dim=2), table(dim=3)])
    with pytest.raises(ParameterError, match="dim"):
        plot_phi_vs_sigma(both)
    assert len(plot_phi_vs_sigma(both, dim=2).containers) == len(SIZES)
