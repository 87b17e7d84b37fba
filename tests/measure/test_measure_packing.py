"""measure_packing: the flat dict of columns the sweeps store."""

import math

import numpy as np
import pytest

from grainshear.measure import COLUMNS, measure_packing, phi_ms
from grainshear.measure.tensors import internal_anisotropy_closed_form
from grainshear.model.geometry.shear_plate import phi_ms as geometry_phi_ms
from tests.measure.builders import packing_from_arrays

Z_COLUMNS = {"sigma_zz", "sigma_xz", "sigma_yz", "R_zz", "R_xz", "R_yz", "lambda_z", "rho_z"}


@pytest.mark.parametrize("name", ["2d_L7_seed1", "3d_L8_seed1"])
def test_columns_are_stable_plain_floats(crosscheck, name):
    p = crosscheck(name)
    m = measure_packing(p)
    assert tuple(m) == COLUMNS
    assert all(type(v) is float for v in m.values())
    nan = {k for k, v in m.items() if math.isnan(v)}
    # frictionless packings: no sliding fraction
    assert nan == (Z_COLUMNS if p.dim == 2 else set()) | {"sliding_fraction"}


def test_values_agree_with_their_definitions(sheared_ms):
    _, p = sheared_ms(dim=2, L=7, sigma=0.1, seed=2)
    m = measure_packing(p)
    assert phi_ms is geometry_phi_ms  # one implementation of phi_ms
    assert m["phi_ms"] == phi_ms(p)
    assert m["h"] == p.plate_pos[1] - 1.0
    assert m["stress_ratio_xy"] == pytest.approx(m["sigma_xy"] / m["sigma_yy"], rel=1e-14)
    assert m["fabric_ratio_xy"] == pytest.approx(m["R_xy"] / m["R_yy"], rel=1e-14)
    assert m["lambda_x"] == pytest.approx(m["sigma_xx"] / m["sigma_yy"] - 1.0, rel=1e-14)
    assert m["rho_x"] == pytest.approx(m["R_xx"] / m["R_yy"] - 1.0, rel=1e-14)
    assert m["R_xx"] + m["R_yy"] == pytest.approx(m["z"], rel=1e-14)
    # Sigma_i from the tensor is the closed form with Sigma -> -sigma_xy/sigma_yy
    assert m["Sigma_i"] == pytest.approx(
        internal_anisotropy_closed_form(-m["stress_ratio_xy"], m["lambda_x"]), rel=1e-12
    )
    assert m["Sigma_i_fabric"] == pytest.approx(
        internal_anisotropy_closed_form(-m["fabric_ratio_xy"], m["rho_x"]), rel=1e-12
    )
    assert m["z_nr"] >= m["z"] - 1e-12 and m["n_rattlers"] >= 0  # removing rattlers removes low-z grains
    assert m["sigma_bnd_yy"] == pytest.approx(1.0, abs=1e-6)
    assert m["sigma_bnd_yx"] == pytest.approx(-0.1, abs=1e-6)
    assert -np.pi / 2 < m["theta_stress"] <= np.pi / 2 and -np.pi / 2 < m["theta_fabric"] <= np.pi / 2


def test_packing_without_plate_is_measured_with_the_bed_height():
    # a riverbed-like packing (no plate, flat floor): the volume uses the bed's top, the boundary stress is nan
    s = np.sqrt(3.0) / 2.0
    pos = [[x + 0.5 * (r % 2) + 0.25, 0.499 + r * s * 0.999] for r in range(4) for x in range(6)]
    p = packing_from_arrays(
        pos,
        1.0,
        6,
        np.zeros(2),
        np.zeros((0, 2)),
        np.zeros((0, 2)),
        meta={"geometry": "riverbed", "params": {"kappa": 1000.0, "floor": "flat_noslip"}},
    )
    m = measure_packing(p)
    assert math.isnan(m["sigma_bnd_yy"]) and math.isnan(m["sigma_bnd_yx"])
    assert m["h"] == pytest.approx(0.499 + 3 * s * 0.999 + 0.5)
    assert m["n_contacts_floor"] == 6.0 and m["n_contacts_plate"] == 0.0
    assert m["z"] > 0 and math.isfinite(m["sigma_yy"]) and math.isfinite(m["phi_ms"])
