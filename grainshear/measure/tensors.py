"""Stress and contact-fabric tensors of a packing (Eqs. 8-9) and the anisotropies of Sec. III B.

Stress in units of p, fabric dimensionless. Axes: x the shear direction, y the wall normal (compression
p along -y on the plate), z the vorticity direction (3D).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..model.state import Packing
from .contacts import ContactGroup, Contacts, find_contacts


def _as_contacts(obj) -> Contacts:
    if isinstance(obj, Contacts):
        return obj
    if isinstance(obj, Packing):
        return find_contacts(obj)
    raise ParameterError(f"expected a Packing or Contacts (got {type(obj).__name__})")


def _dyadic_sum(g: ContactGroup, dim: int) -> np.ndarray:
    """(dim, dim) sum over the group's contacts of branch_a force_b."""
    if g.n == 0:
        return np.zeros((dim, dim))
    return g.branch.T @ g.force


def bulk_volume(contacts: Contacts) -> float:
    """V = L^(d-1) h with h = y_plate - 1 (the spec's gap between floor and plate particle surfaces), in D^d.

    Raises ParameterError for a packing without a plate (the riverbed: use ``volume=`` explicitly).
    """
    if not np.isfinite(contacts.plate_y):
        raise ParameterError(
            "the packing has no plate, so V = L^(d-1) h is undefined; pass volume= explicitly"
        )
    return contacts.L ** (contacts.dim - 1) * (contacts.plate_y - 1.0)


def stress_tensor(packing_or_contacts, volume: float | None = None) -> np.ndarray:
    """Contact stress tensor of Eq. (8), grain-grain contacts only, each contact once.

    Parameters
    ----------
    packing_or_contacts : Packing or Contacts.
    volume : float or None, V in D^d; default L^(d-1) h, h = y_plate - 1 (:func:`bulk_volume`).

    Returns
    -------
    (dim, dim) float64, sigma_ab = (1/V) sum_c r_a F_b, in p.

    Notes
    -----
    r = r_i - r_j (minimum image) and F is the force on i from j, so repulsive contacts give sigma_yy > 0 and
    an MS packing at Sigma gives sigma_yy ~ p, sigma_xy / sigma_yy ~ -Sigma, both up to O(D/h): the grains'
    contacts with the walls carry the load across the layers next to the walls, which this sum leaves out.
    The paper's double sum over i != j counts each contact twice; the spec keeps the normalisation that gives
    sigma_yy ~ p. For central forces each term r_a F_b is symmetric, so sigma is symmetric exactly.
    """
    c = _as_contacts(packing_or_contacts)
    V = bulk_volume(c) if volume is None else float(volume)
    return _dyadic_sum(c.grain, c.dim) / V


def boundary_stress_tensor(packing_or_contacts) -> np.ndarray:
    """Stress tensor including the grain-wall contacts, over the volume between the walls' reference planes.

    Parameters
    ----------
    packing_or_contacts : Packing or Contacts (with a plate).

    Returns
    -------
    (dim, dim) float64 in p: (1/V_b) [sum_gg r_a F_b + sum_gw (r_i - r_w)_a F_b], V_b = L^(d-1) y_plate.

    Notes
    -----
    y is not periodic, so sum_gg r_y F_b = sum_i y_i (sum of grain-grain forces on i). At an MS packing
    this equals -sum_i y_i (sum of wall forces on i) up to the grains' residual forces; adding the
    grain-wall terms leaves -sum_gw y_w F_b = -y_plate (force of the plate on the grains), since the floor's
    reference plane (lattice centres, or the flat wall) is y = 0. The plate's balance makes that force
    F_ext = (tau, -p, 0) L^(d-1), so sigma_yx = -tau, sigma_yy = p, sigma_yz = 0 exactly, with an error at
    most (N + n_plate) F_tol / L^(d-1) from the residual forces (N grains each below F_tol, and the plate's
    net force below F_tol in total or per particle). With the flat no-slip floor, its tangential forces
    are not central and the tensor is not symmetric (they enter sigma_yx, not sigma_xy).
    """
    c = _as_contacts(packing_or_contacts)
    if not np.isfinite(c.plate_y):
        raise ParameterError("the boundary-included stress needs a plate (the packing has none)")
    V_b = c.L ** (c.dim - 1) * c.plate_y
    s = _dyadic_sum(c.grain, c.dim) + _dyadic_sum(c.plate, c.dim) + _dyadic_sum(c.floor, c.dim)
    return s / V_b


def fabric_tensor(packing_or_contacts) -> np.ndarray:
    """Contact fabric tensor of Eq. (9).

    Parameters
    ----------
    packing_or_contacts : Packing or Contacts.

    Returns
    -------
    (dim, dim) float64, R_ab = (1/N) sum over ordered grain-grain pairs (i, j) in contact of n_a n_b,
    n = r/|r|; dimensionless, symmetric, with trace R = z (grain-grain contacts per grain, N counting
    every grain, rattlers included).
    """
    c = _as_contacts(packing_or_contacts)
    if c.grain.n == 0 or c.N == 0:
        return np.zeros((c.dim, c.dim))
    n = c.grain.normal
    return 2.0 * (n.T @ n) / c.N


def normal_anisotropies(tensor: np.ndarray) -> tuple[float, float]:
    """Excess normal components relative to yy: (T_xx/T_yy - 1, T_zz/T_yy - 1).

    Parameters
    ----------
    tensor : (dim, dim), a stress (giving lambda_x, lambda_z) or fabric tensor (rho_x, rho_z).

    Returns
    -------
    (float, float), dimensionless; the z entry is nan in 2D.
    """
    T = np.asarray(tensor, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ax = T[0, 0] / T[1, 1] - 1.0
        az = T[2, 2] / T[1, 1] - 1.0 if T.shape[0] == 3 else np.nan
    return float(ax), float(az)


def shear_ratio(tensor: np.ndarray) -> float:
    """T_xy / T_yy: sigma_xy / sigma_yy (-> -Sigma, Fig. 6b) or R_xy / R_yy (-> -a Sigma, Fig. 6f)."""
    T = np.asarray(tensor, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(T[0, 1] / T[1, 1])


def internal_anisotropy(tensor: np.ndarray) -> tuple[float, float]:
    """Internal anisotropy Sigma_i = tau_i / p_i of the x-y block and the angle theta' of its major axis.

    Parameters
    ----------
    tensor : (dim, dim), a stress or fabric tensor; only T_xx, T_yy, T_xy (= T_yx) enter.

    Returns
    -------
    Sigma_i : float, (sigma_1 - sigma_2) / (sigma_1 + sigma_2) of the x-y eigenvalues sigma_1 >= sigma_2;
        dimensionless.
    theta : float, radians in (-pi/2, pi/2]: angle from the compression direction (x_hat - y_hat)/sqrt(2)
        to the major eigenvector, positive towards +x.

    Notes
    -----
    For T = [[a, b], [b, c]]: p_i = (a + c)/2, tau_i = sqrt(((a - c)/2)^2 + b^2), and the major eigenvector
    lies at angle (1/2) atan2(2b, a - c) from x_hat. The compression direction of simple shear with tau > 0
    (sigma_xy = -tau < 0) is at -pi/4, so theta' = (1/2) atan2(2b, a - c) + pi/4 = (1/2) atan2(a - c, -2b).
    With Eq. (10), T = p [[1 + lambda_x, -Sigma], [-Sigma, 1]], these are
    Sigma_i = sqrt(4 Sigma^2 + lambda_x^2) / (2 + lambda_x) and theta' = (1/2) atan2(lambda_x, 2 Sigma), the
    closed forms of :func:`internal_anisotropy_closed_form` and :func:`theta_closed_form`; measured here,
    Sigma is in effect -T_xy / T_yy. For an isotropic block (a = c, b = 0) theta' is 0 by the atan2
    convention and meaningless.
    """
    T = np.asarray(tensor, dtype=float)
    a, b, c = T[0, 0], 0.5 * (T[0, 1] + T[1, 0]), T[1, 1]
    p_i = 0.5 * (a + c)
    tau_i = np.hypot(0.5 * (a - c), b)
    with np.errstate(divide="ignore", invalid="ignore"):
        sig_i = tau_i / p_i
    theta = 0.5 * np.arctan2(a - c, -2.0 * b)
    return float(sig_i), float(theta)


def internal_anisotropy_closed_form(sigma, lambda_x):
    """Sigma_i = sqrt(4 Sigma^2 + lambda_x^2) / (2 + lambda_x), Sec. III B, from Eq. (10).

    Parameters
    ----------
    sigma : float or array, Sigma = tau/p (or, for a fabric tensor, -R_xy/R_yy).
    lambda_x : float or array, sigma_xx/sigma_yy - 1 (or rho_x).

    Returns
    -------
    float or array, dimensionless. Its minimum over lambda_x is Sigma / sqrt(1 + Sigma^2), at
    lambda_x = 2 Sigma^2 (:func:`minimal_internal_anisotropy`).
    """
    sigma = np.asarray(sigma, dtype=float)
    lambda_x = np.asarray(lambda_x, dtype=float)
    out = np.sqrt(4.0 * sigma**2 + lambda_x**2) / (2.0 + lambda_x)
    return float(out) if out.ndim == 0 else out


def theta_closed_form(sigma, lambda_x):
    """theta' = (1/2) atan2(lambda_x, 2 Sigma), the major axis of Eq. (10) from the compression direction.

    Parameters
    ----------
    sigma, lambda_x : float or array, as in :func:`internal_anisotropy_closed_form`.

    Returns
    -------
    float or array, radians in (-pi/2, pi/2]. For small lambda_x / Sigma it is
    lambda_x / (4 Sigma) - (lambda_x / Sigma)^3 / 48 + ..., the paper's
    theta' = lambda_x / (4 Sigma) + O[(lambda_x / Sigma)^3].

    Notes
    -----
    The x-y block p [[1 + lambda_x, -Sigma], [-Sigma, 1]] has principal axes at angles psi with
    tan(2 psi) = -2 Sigma / lambda_x; the major one is psi_1 = (1/2) atan2(-2 Sigma, lambda_x), which is
    -pi/4 (the compression direction) for lambda_x = 0, and theta' = psi_1 + pi/4.
    """
    out = 0.5 * np.arctan2(np.asarray(lambda_x, dtype=float), 2.0 * np.asarray(sigma, dtype=float))
    return float(out) if np.ndim(out) == 0 else out


def minimal_internal_anisotropy(sigma) -> tuple:
    """(lambda_x*, Sigma_i^min) = (2 Sigma^2, Sigma / sqrt(1 + Sigma^2)): the lambda_x that minimises
    :func:`internal_anisotropy_closed_form` at fixed Sigma, and the minimum (Sec. III B)."""
    sigma = np.asarray(sigma, dtype=float)
    lam, smin = 2.0 * sigma**2, sigma / np.sqrt(1.0 + sigma**2)
    if lam.ndim == 0:
        return float(lam), float(smin)
    return lam, smin
