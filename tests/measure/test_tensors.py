"""Internal anisotropy Sigma_i and angle theta' of Sec. III B: the tensor functions against the closed forms
derived from Eq. (10), and both against an independent eigen-decomposition."""

import numpy as np
import pytest

from grainshear.measure import (
    internal_anisotropy,
    internal_anisotropy_closed_form,
    minimal_internal_anisotropy,
    normal_anisotropies,
    shear_ratio,
    theta_closed_form,
)

COMPRESSION = np.array([1.0, -1.0]) / np.sqrt(2.0)  # direction of compression for tau > 0


def eq10(sigma, lambda_x, lambda_z=0.0, p=1.0):
    """<sigma> of Eq. (10)."""
    return p * np.array([[1 + lambda_x, -sigma, 0], [-sigma, 1, 0], [0, 0, 1 + lambda_z]])


def eigen_reference(T):
    """(Sigma_i, theta') from numpy's eigh of the x-y block: the major eigenvector's angle from COMPRESSION
    (at -pi/4), counter-clockwise positive (that is, towards +x), reduced modulo pi into (-pi/2, pi/2]."""
    w, v = np.linalg.eigh(T[:2, :2])
    s1, s2 = w[1], w[0]
    e1 = v[:, 1]
    ang = np.arctan2(e1[1], e1[0]) + np.pi / 4
    ang = -((-ang + np.pi / 2) % np.pi - np.pi / 2)  # into (-pi/2, pi/2]
    return (s1 - s2) / (s1 + s2), ang


# lambda_x > 0 must rotate the major axis from (1, -1) towards +x: check the reference's sign convention
def test_reference_sign_convention():
    T = np.diag([2.0, 1.0, 1.0])  # major axis x: pi/4 from compression, towards +x
    assert eigen_reference(T)[1] == pytest.approx(np.pi / 4)


@pytest.mark.parametrize("sigma", [0.02, 0.11, 0.3, 1.0])
@pytest.mark.parametrize("lambda_x", [-0.3, -0.01, 0.0, 0.005, 0.08, 0.5, 2.0])
def test_closed_forms_match_eigenvectors_of_eq10(sigma, lambda_x):
    T = eq10(sigma, lambda_x, lambda_z=0.4, p=0.7)  # p cancels; the z block does not enter
    Si, th = internal_anisotropy(T)
    Si_ref, th_ref = eigen_reference(T)
    assert Si == pytest.approx(Si_ref, rel=1e-12)
    assert th == pytest.approx(th_ref, abs=1e-12)
    assert Si == pytest.approx(internal_anisotropy_closed_form(sigma, lambda_x), rel=1e-12)
    assert th == pytest.approx(theta_closed_form(sigma, lambda_x), abs=1e-12)
    assert normal_anisotropies(T) == pytest.approx((lambda_x, 0.4), rel=1e-12)
    assert shear_ratio(T) == pytest.approx(-sigma, rel=1e-12)


def test_lambda_zero_gives_sigma_and_alignment():
    for s in (0.05, 0.11, 0.4):
        assert internal_anisotropy_closed_form(s, 0.0) == pytest.approx(s, rel=1e-14)
        assert theta_closed_form(s, 0.0) == 0.0
        assert internal_anisotropy(eq10(s, 0.0))[1] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("sigma", [0.05, 0.11, 0.3])
def test_minimum_of_internal_anisotropy(sigma):
    lam_star, smin = minimal_internal_anisotropy(sigma)
    assert lam_star == pytest.approx(2 * sigma**2) and smin == pytest.approx(sigma / np.sqrt(1 + sigma**2))
    lam = np.linspace(-0.5, 1.0, 200001)
    f = internal_anisotropy_closed_form(sigma, lam)
    assert f.min() == pytest.approx(smin, rel=1e-9)
    assert lam[f.argmin()] == pytest.approx(lam_star, abs=2e-5)  # grid spacing 7.5e-6
    assert internal_anisotropy_closed_form(sigma, lam_star) < sigma  # Sigma_i < Sigma is reachable


@pytest.mark.parametrize("sigma", [0.05, 0.11])
def test_theta_small_lambda_expansion(sigma):
    # theta' = lambda/(4 Sigma) + O[(lambda/Sigma)^3]; the cubic term is -(lambda/Sigma)^3/48
    for x in (1e-3, 1e-2, 5e-2):
        lam = x * sigma
        th = theta_closed_form(sigma, lam)
        # next term +x^5/320, a relative 0.15 x^2 of the cubic one
        assert th - lam / (4 * sigma) == pytest.approx(-(x**3) / 48, rel=1e-6 + 0.2 * x**2)


def test_fabric_like_tensor_uses_its_own_ratio():
    # a fabric tensor R_yy [[1 + rho, -a Sigma], [-a Sigma, 1]]: Sigma -> a Sigma in the closed forms
    a, s, rho, Ryy = 0.33, 0.1, 0.07, 1.8
    R = Ryy * np.array([[1 + rho, -a * s], [-a * s, 1.0]])
    Si, th = internal_anisotropy(R)
    assert Si == pytest.approx(internal_anisotropy_closed_form(a * s, rho), rel=1e-12)
    assert th == pytest.approx(theta_closed_form(a * s, rho), abs=1e-12)


def test_closed_forms_are_vectorised():
    s = np.array([0.05, 0.1])
    lam = np.array([0.0, 0.02])
    np.testing.assert_allclose(
        internal_anisotropy_closed_form(s, lam),
        [internal_anisotropy_closed_form(a, b) for a, b in zip(s, lam)],
    )
    np.testing.assert_allclose(theta_closed_form(s, lam), [theta_closed_form(a, b) for a, b in zip(s, lam)])
