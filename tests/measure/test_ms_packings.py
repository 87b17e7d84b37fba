"""Identities of the stress and fabric tensors at real MS packings (engine-sheared and LAMMPS cross-check).

Force tolerance of these packings: every grain's net force and the plate's total net force below
F_tol = 1e-8 (the spec's MS rule; ShearParams' default plate_check "total").
"""

import math

import numpy as np
import pytest

from grainshear.measure import (
    boundary_stress_tensor,
    coordination,
    fabric_tensor,
    find_contacts,
    measure_packing,
    net_contact_forces,
    stress_tensor,
)

F_TOL = 1e-8

CASES = [
    # (label, builder arguments)
    ("2d_L7_sheared", dict(dim=2, L=7, sigma=0.1, seed=2)),
    ("2d_L7_prepared", dict(dim=2, L=7, sigma=0.1, seed=2, initial=True)),
    ("3d_L4_sheared", dict(dim=3, L=4, sigma=0.1, seed=2)),
    ("2d_L7_flat_floor", dict(dim=2, L=7, sigma=0.1, seed=1, floor="flat_noslip")),
    ("2d_L7_crosscheck", dict(name="2d_L7_seed1")),
    ("3d_L8_crosscheck", dict(name="3d_L8_seed1")),
]


@pytest.fixture(params=CASES, ids=[c[0] for c in CASES])
def ms_packing(request, sheared_ms, crosscheck):
    kw = dict(request.param[1])
    if "name" in kw:
        return crosscheck(kw["name"])
    initial = kw.pop("initial", False)
    a, b = sheared_ms(**kw)
    return a if initial else b


def applied_sigma(p):
    return float(p.meta.get("sigma", 0.0))


def test_contact_forces_balance_every_grain(ms_packing):
    # our contact list and force law reproduce the engine's MS state: every grain's net force below F_tol
    # (the 1e-12 covers the rounding of a different summation order)
    F = net_contact_forces(find_contacts(ms_packing))
    assert np.sqrt((F**2).sum(axis=1)).max() < F_TOL + 1e-12


def test_wall_forces_sum_to_external_force(ms_packing):
    # spec: the grains' forces on the plate sum to -F_ext, on the floor to +F_ext, F_ext = (tau, -p) A;
    # here the forces on the grains, from the plate (+F_ext) and from the floor (-F_ext)
    p = ms_packing
    c = find_contacts(p)
    A = p.L ** (p.dim - 1)
    F_ext = np.zeros(p.dim)
    F_ext[0], F_ext[1] = applied_sigma(p) * A, -A
    np.testing.assert_allclose(c.plate.total_force, F_ext, rtol=0, atol=F_TOL)  # the plate's own balance
    np.testing.assert_allclose(c.floor.total_force, -F_ext, rtol=0, atol=(p.N + 1) * F_TOL)  # + every grain's


def test_tensors_symmetric_and_trace_is_z(ms_packing):
    c = find_contacts(ms_packing)
    s, R = stress_tensor(c), fabric_tensor(c)
    # central forces: every term r_a F_b is symmetric, so only rounding remains
    assert np.abs(s - s.T).max() <= 1e-13 * np.abs(s).max()
    assert np.abs(R - R.T).max() <= 1e-13 * np.abs(R).max()
    z = coordination(c).z
    assert np.trace(R) == pytest.approx(z, rel=1e-13)
    assert z == pytest.approx(2.0 * c.grain.n / ms_packing.N, rel=1e-15)


def test_grain_grain_sigma_yy_is_p_to_order_one_over_h(ms_packing):
    # sigma_yy V = p A (y_plate - dt - db), dt (db) the force-weighted mean y distance from the grains to
    # the plate (floor) particles at their contacts, each in (0, max D_ij) (positive weights: every wall
    # force on a grain points away from the wall). So sigma_yy - p lies in (-(2 D_w - 1)/h, 1/h) p, D_w the
    # largest grain-wall contact distance (1.2 in 2D, 1.1 in 3D): a bound of order D/L.
    p = ms_packing
    c = find_contacts(p)
    h = p.plate_pos[1] - 1.0
    D_w = max(float(c.plate.d_ij.max()), float(c.floor.d_ij.max()) if c.floor.n else 0.0)
    syy = stress_tensor(c)[1, 1]
    slack = (p.N + 1) * F_TOL * p.plate_pos[1] / p.L ** (p.dim - 1)  # the grains' and plate's residual forces
    assert -(2.0 * D_w - 1.0) / h - slack < syy - 1.0 < 1.0 / h + slack
    assert abs(syy - 1.0) > 1e-3  # the walls' share is really left out (sanity: not the boundary version)


def test_stress_ratio_is_minus_sigma_to_order_one_over_h(ms_packing):
    # sigma_yx V = -tau A y_plate + sum over wall contacts of (y distance) F_x: |ratio + Sigma| is O(D/h).
    # Measured |ratio + Sigma| h <= 0.06 over 4 seeds x Sigma in {0.05, 0.1} at 2D L = 7 and 3D L = 4 with the
    # lattice floor, 0.07 with the flat wall. 0.3 / h keeps a margin while a wrong sign (error 2 Sigma h ~ 1.7)
    # fails (double counting cancels in the ratio; the sigma_yy test catches it).
    p = ms_packing
    s = stress_tensor(p)
    bound = 0.3 / (p.plate_pos[1] - 1.0)
    assert abs(s[0, 1] / s[1, 1] + applied_sigma(p)) < bound


def test_boundary_included_stress_is_exact(ms_packing):
    # sigma_b,yb = (-tau, p, 0) up to (N + 1) F_tol / A (the grains' residual forces and the plate's)
    p = ms_packing
    sb = boundary_stress_tensor(p)
    tol = (p.N + 1) * F_TOL / p.L ** (p.dim - 1)
    expect = np.zeros(p.dim)
    expect[0], expect[1] = -applied_sigma(p), 1.0
    np.testing.assert_allclose(sb[1], expect, rtol=0, atol=tol)


def _translated(p, shift, axes):
    q = p.copy()
    for k in axes:
        q.pos[:, k] += shift
        q.plate_pos[k] += shift
        if q.floor_pos.shape[0]:
            q.floor_pos[:, k] += shift
    return q


@pytest.mark.parametrize("shift", ["L", "fraction"])
def test_translation_along_periodic_axes_leaves_every_scalar(ms_packing, shift):
    p = ms_packing
    axes = (0,) if p.dim == 2 else (0, 2)
    amount = p.L if shift == "L" else 0.37 * p.L
    a = measure_packing(p)
    for k in axes:
        b = measure_packing(_translated(p, amount, (k,)))
        assert b.keys() == a.keys()
        for key in a:
            if math.isnan(a[key]):
                assert math.isnan(b[key]), key
            else:
                # wrapping x + shift back into [0, L) rounds positions by ~1e-15 L; forces K * overlap then
                # move by ~1e-12, and the residual (1e-9) by as much
                assert b[key] == pytest.approx(a[key], rel=1e-9, abs=1e-11), key
