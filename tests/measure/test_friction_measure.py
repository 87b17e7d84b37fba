"""Measurements of frictional packings: tangential forces in the stresses, torques, the sliding fraction."""

import functools

import numpy as np
import pytest

from grainshear.engine.friction import FrictionalSimulation
from grainshear.measure import find_contacts, measure_packing, net_contact_torques, sliding_fraction
from grainshear.model.geometry import get_geometry
from grainshear.params import ShearParams
from grainshear.protocols import prepare_packing, shear_to_ms

PARAMS = ShearParams(dim=2, L=7, sigma=0.2, friction=0.3, placement="pushed", phi0=0.6, dt_factor=0.4)


@functools.cache
def _ms():
    prep = prepare_packing(PARAMS, 1)
    res = shear_to_ms(prep.packing, PARAMS, 1)
    assert res.status == "ms"
    return res.final


def test_ms_packing_balances_forces_torques_and_the_load():
    """At a frictional MS packing: every grain's force and torque / radius below F_tol, and the
    boundary-included stress equal to the applied load (p, -tau) up to (N + n_plate) F_tol / L^(d-1): the
    tangential wall forces carry part of tau, so leaving them out would break this."""
    m = measure_packing(_ms())
    assert m["force_residual"] < PARAMS.F_tol
    assert m["torque_residual"] < PARAMS.F_tol
    tol = (PARAMS.N + PARAMS.L) * PARAMS.F_tol / PARAMS.L
    assert m["sigma_bnd_yy"] == pytest.approx(1.0, abs=tol)
    assert m["sigma_bnd_yx"] == pytest.approx(-PARAMS.sigma, abs=tol)
    assert m["friction"] == 0.3 and m["z_iso"] == 3.0
    assert 0.0 <= m["sliding_fraction"] <= 1.0


def test_without_tangential_forces_the_balance_fails():
    """The same packing measured as frictionless (its contact history dropped): forces are out of balance."""
    p = _ms().copy()
    p.contacts = None
    m = measure_packing(p)
    assert m["force_residual"] > 1e-4
    assert np.isnan(m["sliding_fraction"]) and m["z_iso"] == 4.0


def test_coulomb_limit_sliding_fraction_and_torques():
    """On a stirred state in which contacts slide (mu = 0.05): every contact keeps |F_t| <= mu |F_n| (to
    round-off), some are at that limit (the sliding fraction counts them, and is larger than at MS with
    mu = 0.3), and the measured torques are the engine's."""
    p = _ms().copy()
    p.vel = 0.05 * np.random.default_rng(0).standard_normal(p.vel.shape)
    params = PARAMS.replace(friction=0.05)
    p.meta = dict(p.meta, params=params.to_dict())
    sim = FrictionalSimulation(p, get_geometry("shear").engine_config(params, p, True))
    sim.run(50, check=False)
    q = sim.packing(p.meta)
    sim.contact_energies()  # no update: the torques of the stored stretches, as the packing holds them
    c = find_contacts(q)
    for g in (c.grain, c.plate, c.floor):
        ft = np.sqrt((g.tangential_force**2).sum(axis=1))
        assert (ft <= 0.05 * g.normal_force * (1 + 1e-9) + 1e-15).all()
    assert sliding_fraction(c) > measure_packing(_ms())["sliding_fraction"]
    T = net_contact_torques(c, q.diam)
    np.testing.assert_allclose(T, sim.T, rtol=0, atol=1e-9 * np.abs(sim.T).max())
