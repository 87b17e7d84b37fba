"""Packing fraction, coordination, fabric and stress of hand-built crystals against their exact values."""

import numpy as np
import pytest

from grainshear.measure import (
    boundary_stress_tensor,
    coordination,
    fabric_tensor,
    find_contacts,
    measure_packing,
    packing_fraction,
    stress_tensor,
)
from tests.measure.builders import CRYSTAL_D, hexagonal_crystal, square_crystal

# Exact up to float64 rounding of sums of O(N) terms of size 1.
TIGHT = 1e-12
# The contact force of two crystal grains, K (D/r - 1) with r = 1 (not exactly 1.0 in floats: 1.001 - 1).
F_GG = 1000.0 * (CRYSTAL_D - 1.0)
# A grain on a wall particle: D_ij = (1 + 1.001)/2, r = 1.
F_GW = 1000.0 * ((1.0 + CRYSTAL_D) / 2.0 - 1.0)


@pytest.mark.parametrize(("L", "n_rows"), [(5, 4), (6, 7)])
def test_square_crystal(L, n_rows):
    p = square_crystal(L, n_rows, dim=2)
    c = find_contacts(p)
    n = n_rows
    assert c.grain.n == L * n + L * (n - 1)  # horizontal (across the periodic edge too) + vertical
    assert c.plate.n == L and c.floor.n == L  # each top/bottom grain on the wall particle below/above it
    assert packing_fraction(p) == pytest.approx(np.pi * CRYSTAL_D**2 / 4.0, rel=TIGHT)
    co = coordination(c)
    assert co.z == pytest.approx(4.0 - 2.0 / n, rel=TIGHT)
    assert co.n_rattlers == 0 and co.z_nr == co.z
    R = fabric_tensor(c)
    np.testing.assert_allclose(R, np.diag([2.0, 2.0 - 2.0 / n]), atol=TIGHT)
    assert np.trace(R) == pytest.approx(co.z, rel=TIGHT)
    # stress: V = L h = L n; x contacts L n of r_x F_x = F_GG, y contacts L (n - 1)
    np.testing.assert_allclose(stress_tensor(c), np.diag([F_GG, F_GG * (n - 1) / n]), atol=TIGHT)
    # walls add 2 L contacts of r_y F_y = F_GW over V_b = L y_plate = L (n + 1)
    sb = boundary_stress_tensor(c)
    np.testing.assert_allclose(
        sb, np.diag([F_GG * n / (n + 1), (F_GG * (n - 1) + 2 * F_GW) / (n + 1)]), atol=TIGHT
    )


@pytest.mark.parametrize(("L", "n_rows"), [(6, 4), (8, 6)])
def test_hexagonal_crystal(L, n_rows):
    p = hexagonal_crystal(L, n_rows)
    c = find_contacts(p)
    n = n_rows
    # each grain: 2 in-row neighbours, 2 in the row above, 2 below (none beyond the outer rows)
    assert c.grain.n == L * n + 2 * L * (n - 1)
    assert c.plate.n == L and c.floor.n == L
    assert packing_fraction(p) == pytest.approx(np.pi * CRYSTAL_D**2 / (2.0 * np.sqrt(3.0)), rel=TIGHT)
    co = coordination(c)
    assert co.z == pytest.approx(6.0 - 4.0 / n, rel=TIGHT)
    assert co.n_rattlers == 0
    R = fabric_tensor(c)
    # in-row contacts n = (1, 0); inter-row n = (+-1/2, sqrt(3)/2), the +- pairs cancelling in R_xy
    np.testing.assert_allclose(R, np.diag([2.0 + (n - 1) / n, 3.0 * (n - 1) / n]), atol=TIGHT)
    assert np.trace(R) == pytest.approx(co.z, rel=TIGHT)


@pytest.mark.parametrize(("L", "n_rows"), [(3, 3), (4, 5)])
def test_simple_cubic_crystal(L, n_rows):
    p = square_crystal(L, n_rows, dim=3)
    c = find_contacts(p)
    n = n_rows
    assert c.grain.n == 2 * L * L * n + L * L * (n - 1)
    assert c.plate.n == L * L and c.floor.n == L * L
    assert packing_fraction(p) == pytest.approx(np.pi * CRYSTAL_D**3 / 6.0, rel=TIGHT)
    co = coordination(c)
    assert co.z == pytest.approx(6.0 - 2.0 / n, rel=TIGHT)
    R = fabric_tensor(c)
    np.testing.assert_allclose(R, np.diag([2.0, 2.0 - 2.0 / n, 2.0]), atol=TIGHT)
    np.testing.assert_allclose(stress_tensor(c), np.diag([F_GG, F_GG * (n - 1) / n, F_GG]), atol=TIGHT)
    m = measure_packing(p)
    assert m["rho_x"] == pytest.approx(2.0 / (2.0 - 2.0 / n) - 1.0, rel=1e-10)
    assert m["rho_z"] == pytest.approx(m["rho_x"], rel=1e-12)
    assert m["fabric_ratio_xy"] == 0.0 and m["R_xz"] == 0.0


def test_square_crystal_removed_grain_leaves_exact_counts():
    # removing one bulk grain removes its 4 contacts; its neighbours keep >= 3, so there are no rattlers
    p = square_crystal(6, 5, dim=2)
    k = 2 * 6 + 3  # row 3 (y = 3), column 3
    keep = np.arange(p.N) != k
    p.pos, p.vel, p.diam, p.mass, p.image = (
        p.pos[keep],
        p.vel[keep],
        p.diam[keep],
        p.mass[keep],
        p.image[keep],
    )
    c = find_contacts(p)
    assert c.grain.n == 6 * 5 + 6 * 4 - 4
    co = coordination(c)
    assert co.n_rattlers == 0
    assert co.z == pytest.approx(2.0 * c.grain.n / (p.N), rel=TIGHT)
