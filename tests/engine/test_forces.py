"""Contact laws: the kernel against the printed formulas, F = -dU/dr, zero at and beyond contact, and
Newton's third law over a dense random periodic system."""

import numpy as np
import pytest

from grainshear.engine import kernels as kn
from grainshear.engine.integrate import Simulation
from tests.conftest import make_config, random_dense

K = 1000.0


@pytest.mark.parametrize("law", [0, 1])
@pytest.mark.parametrize("dij", [1.0, 1.2, 1.4])
def test_kernel_matches_formula(law, dij):
    for r in np.linspace(0.55 * dij, 0.999 * dij, 17):
        f_over_r = kn.pair_force_kernel(r * r, dij, K, law)
        expected = K * (dij / r - 1.0) if law == 0 else K * (1.0 - r / dij)  # Eq. (A3) / App. A2
        assert f_over_r * r == pytest.approx(expected, rel=1e-13)


@pytest.mark.parametrize("law", [0, 1])
def test_force_is_minus_energy_gradient(law):
    dij = 1.2
    for r in np.linspace(0.7, 1.19, 11):
        h = 1e-6
        up = kn.pair_energy_kernel((r + h) ** 2, dij, K, law)
        um = kn.pair_energy_kernel((r - h) ** 2, dij, K, law)
        f_over_r = kn.pair_force_kernel(r * r, dij, K, law)
        # central difference: error O(h^2 U''') ~ 1e-12 K, round-off ~ eps U / h ~ 1e-10 K
        assert f_over_r * r == pytest.approx(-(up - um) / (2 * h), abs=1e-6 * K)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("law", ["inverse", "linear"])
def test_zero_at_and_beyond_contact(two_grains, dim, law):
    for overlap, zero in [(0.0, True), (-1e-9, True), (-0.1, True), (1e-6, False)]:
        p = two_grains(dim=dim, overlap=overlap)
        sim = Simulation(p, make_config(p.N, dim, law=law))
        F = sim.grain_forces
        if zero:
            assert np.all(F == 0.0)
        else:
            # F = K (D/r - 1) ~ K * overlap for a small overlap, repulsive: grain 0 pushed towards -x
            assert F[0, 0] == pytest.approx(-K * 1e-6, rel=1e-5)
            assert F[1, 0] == -F[0, 0]


@pytest.mark.parametrize(("dim", "L"), [(2, 8), (3, 4), (3, 3)])
def test_newton_third_law_periodic_bulk(dim, L):
    pos, diam = random_dense(dim, L, seed=5, phi_like=0.9)
    N = len(pos)
    x = np.ascontiguousarray(pos)
    start = np.zeros(N + 1, kn.NB_START_DTYPE)
    nb_j = np.zeros(64 * N, kn.NB_INDEX_DTYPE)
    nb_img = np.zeros((64 * N, 2), np.int8)
    kn.build_list_kernel(x, diam, N, float(L), dim, 0.2, start, nb_j, nb_img)
    F = np.zeros_like(x)
    geo = np.zeros((nb_j.shape[0], dim))
    kn.pair_geometry_kernel(diam, N, float(L), dim, start, nb_j, nb_img, geo)
    g = kn.Grains(x, np.zeros_like(x), F, diam, diam**dim, diam**-dim, np.ones(N), np.zeros(N), np.ones(N),
                  np.zeros((N, dim), np.int64), np.zeros(N, np.bool_), np.arange(N))  # fmt: skip
    b = kn.Bounds(np.zeros(dim), np.zeros(dim), np.zeros((0, dim)), np.zeros((0, dim)), np.zeros(dim))
    nb = kn.Verlet(start, nb_j, nb_img, geo, np.zeros((N, dim)), np.zeros(dim), np.zeros(4, np.int64))
    m = kn.Model(N, float(L), K, 0, 0, 0.0, 0.0, (0.0,) * dim, 0.0, 0.01, 0.2, 100, 1e-8, 1e-8, 1.0)
    kn.forces_kernel(g, b, nb, m, False)
    assert np.abs(F).max() > 1.0  # the configuration really is compressed
    # every pair force enters twice with opposite signs: the sum is round-off, ~ eps * sum|F|
    assert np.abs(F.sum(axis=0)).max() < 1e-12 * np.abs(F).sum()
