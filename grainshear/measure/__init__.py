"""Microstructure of MS packings (Sec. III B): packing fraction, contacts, stress and fabric tensors.

:func:`measure_packing` gives every scalar as a flat dict of floats, the columns that sweeps store for each
final (and each Sigma = 0) packing. Units: D = m = p = 1 (stresses in p, lengths in D, angles in radians).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.state import Packing
from .contacts import (
    ContactGroup,
    Contacts,
    contact_force_magnitude,
    contact_model,
    find_contacts,
    net_contact_forces,
    net_contact_torques,
    sliding_fraction,
)
from .coordination import Coordination, coordination, find_rattlers
from .packing_fraction import gap_height, packing_fraction, phi_ms
from .tensors import (
    boundary_stress_tensor,
    fabric_tensor,
    internal_anisotropy,
    internal_anisotropy_closed_form,
    minimal_internal_anisotropy,
    normal_anisotropies,
    shear_ratio,
    stress_tensor,
    theta_closed_form,
)

#: The keys of :func:`measure_packing`, in order; the same in 2D and 3D (z components are nan in 2D).
COLUMNS = (
    "phi_ms",
    "h",
    "z",
    "z_nr",
    "n_rattlers",
    "n_contacts",
    "n_contacts_plate",
    "n_contacts_floor",
    "sigma_xx",
    "sigma_yy",
    "sigma_zz",
    "sigma_xy",
    "sigma_xz",
    "sigma_yz",
    "stress_ratio_xy",
    "R_xx",
    "R_yy",
    "R_zz",
    "R_xy",
    "R_xz",
    "R_yz",
    "fabric_ratio_xy",
    "lambda_x",
    "lambda_z",
    "rho_x",
    "rho_z",
    "Sigma_i",
    "theta_stress",
    "Sigma_i_fabric",
    "theta_fabric",
    "sigma_bnd_yy",
    "sigma_bnd_yx",
    "force_residual",
    "friction",
    "z_iso",
    "sliding_fraction",
    "stress_asym",
    "torque_residual",
)
#: relative tolerance of the sliding test |F_t| >= (1 - SLIDING_TOL) mu |F_n| (the Coulomb rescaling gives
#: equality up to round-off)
SLIDING_TOL = 1e-6

_AXES = "xyz"

__all__ = [
    "COLUMNS",
    "ContactGroup",
    "Contacts",
    "Coordination",
    "boundary_stress_tensor",
    "contact_force_magnitude",
    "contact_model",
    "coordination",
    "fabric_tensor",
    "find_contacts",
    "find_rattlers",
    "gap_height",
    "internal_anisotropy",
    "internal_anisotropy_closed_form",
    "measure_packing",
    "minimal_internal_anisotropy",
    "net_contact_forces",
    "net_contact_torques",
    "sliding_fraction",
    "normal_anisotropies",
    "packing_fraction",
    "phi_ms",
    "shear_ratio",
    "stress_tensor",
    "theta_closed_form",
]


def _components(prefix: str, T: np.ndarray, out: dict) -> None:
    """Write T_xx, T_yy, T_zz, T_xy, T_xz, T_yz (nan where the dimension lacks them)."""
    dim = T.shape[0]
    for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
        key = f"{prefix}_{_AXES[a]}{_AXES[b]}"
        out[key] = float(T[a, b]) if max(a, b) < dim else math.nan


def measure_packing(packing: Packing, min_force: float = 0.0) -> dict:
    """Every microstructural scalar of one packing, as plain floats keyed by :data:`COLUMNS`.

    Parameters
    ----------
    packing : Packing, normally an MS packing of simple shear (a riverbed packing is measured too, with
        the bed's height in place of h and nan for the boundary-included stress).
    min_force : float >= 0, count only contacts carrying more than this force (see
        :func:`~grainshear.measure.contacts.find_contacts`; default 0, every overlapping pair).

    Returns
    -------
    dict of float:
        - phi_ms : packing fraction, grain volume / (L^(d-1) h) (riverbed: the whole-bed value).
        - h : y_plate - 1, in D (riverbed: bed height max(y_i + D_i/2)); the stress volume is L^(d-1) h.
        - z, z_nr, n_rattlers : grain-grain contacts per grain, with every grain and with the rattlers removed
          (rule: :func:`~grainshear.measure.coordination.find_rattlers`), and the number of rattlers.
        - n_contacts, n_contacts_plate, n_contacts_floor : grain-grain, grain-plate, grain-floor contacts.
        - sigma_ab : stress of Eq. (8), grain-grain contacts, in p; stress_ratio_xy = sigma_xy / sigma_yy.
        - R_ab : fabric tensor of Eq. (9), trace = z; fabric_ratio_xy = R_xy / R_yy.
        - lambda_x, lambda_z, rho_x, rho_z : sigma_xx/sigma_yy - 1, sigma_zz/sigma_yy - 1, and the same of R.
        - Sigma_i, theta_stress : internal anisotropy of the stress's x-y block and the angle (radians) of
          its major axis from the compression direction (x_hat - y_hat)/sqrt(2), positive towards +x;
          Sigma_i_fabric, theta_fabric likewise for R (:func:`~grainshear.measure.tensors.internal_anisotropy`).
        - sigma_bnd_yy, sigma_bnd_yx : the boundary-included stress (:func:`boundary_stress_tensor`), equal to
          p and -tau at an MS packing up to (N + n_plate) F_tol / L^(d-1).
        - force_residual : largest net contact force on a grain, in p D^(d-1) (below F_tol at MS).
        - friction : mu; z_iso : the isostatic coordination, d + 1 with friction, 2d without.
        - sliding_fraction : the share of contacts (grain-grain, plate, floor) at the Coulomb limit,
          |F_t| >= (1 - 1e-6) mu |F_n| (nan without friction).
        - stress_asym : the antisymmetric part of the contact stress, max |sigma_ab - sigma_ba| / 2, in p. With
          friction the sigma_ab columns are the symmetric part (sigma_ab + sigma_ba) / 2, and the
          antisymmetric part is reported, not folded in: torque balance of every grain makes it the torques
          of the grain-wall contacts (left out of Eq. 8's sum) over V, plus O(delta / D) from branch lengths
          r < (D_i + D_j) / 2; the boundary-included stress sigma_bnd carries the tangential wall forces.
          Frictionless stresses are symmetric and stored as they are.
        - torque_residual : largest net contact torque on a grain over its radius, in p D^(d-1) (0 without
          friction; below F_tol at a frictional MS packing).

        Components along z are nan in 2D. Counts are floats too, so that every column has one type.

    Notes
    -----
    One k-d tree query and a few vectorised sums: about 4 ms for N = 1600 (2D) and 25 ms for N = 4096 (3D).
    """
    contacts = find_contacts(packing, min_force=min_force)
    has_plate = np.isfinite(contacts.plate_y)
    h = gap_height(packing) if has_plate else float((packing.pos[:, 1] + 0.5 * packing.diam).max())
    dim = packing.dim
    volume = packing.L ** (dim - 1) * h
    coord = coordination(contacts)
    sigma = stress_tensor(contacts, volume=volume)
    mu = contacts.friction
    asym = 0.5 * float(np.abs(sigma - sigma.T).max()) if dim else 0.0
    if mu > 0.0:
        sigma = 0.5 * (sigma + sigma.T)
    R = fabric_tensor(contacts)
    out = {
        "phi_ms": packing_fraction(packing),
        "h": float(h),
        "z": coord.z,
        "z_nr": coord.z_nr,
        "n_rattlers": float(coord.n_rattlers),
        "n_contacts": float(contacts.grain.n),
        "n_contacts_plate": float(contacts.plate.n),
        "n_contacts_floor": float(contacts.floor.n),
    }
    _components("sigma", sigma, out)
    out["stress_ratio_xy"] = shear_ratio(sigma)
    _components("R", R, out)
    out["fabric_ratio_xy"] = shear_ratio(R)
    out["lambda_x"], out["lambda_z"] = normal_anisotropies(sigma)
    out["rho_x"], out["rho_z"] = normal_anisotropies(R)
    out["Sigma_i"], out["theta_stress"] = internal_anisotropy(sigma)
    out["Sigma_i_fabric"], out["theta_fabric"] = internal_anisotropy(R)
    if has_plate:
        sb = boundary_stress_tensor(contacts)
        out["sigma_bnd_yy"], out["sigma_bnd_yx"] = float(sb[1, 1]), float(sb[1, 0])
    else:
        out["sigma_bnd_yy"] = out["sigma_bnd_yx"] = math.nan
    F = net_contact_forces(contacts)
    out["force_residual"] = float(np.sqrt((F**2).sum(axis=1)).max()) if packing.N else math.nan
    out["friction"] = mu
    out["z_iso"] = float(dim + 1 if mu > 0.0 else 2 * dim)
    out["sliding_fraction"] = sliding_fraction(contacts) if mu > 0.0 else math.nan
    out["stress_asym"] = asym
    T = net_contact_torques(contacts, packing.diam)
    out["torque_residual"] = (
        float((np.sqrt((T**2).sum(axis=1)) / (0.5 * packing.diam)).max()) if packing.N else math.nan
    )
    return {k: float(out[k]) for k in COLUMNS}
