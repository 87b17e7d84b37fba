"""Contacts of a packing: which grains touch, along which branch vector, and with which force.

Grain-grain, grain-plate and grain-floor contacts are kept apart, so that the stress of Eq. (8) can exclude
the walls (as the paper does) or include them (exact force balance). Found with a periodic k-d tree:
O(N log N). Units: D = m = p = 1, so forces are in p D^(d-1) and K = kappa.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import ParameterError
from ..model.laws import FLOORS, FORCE_LAWS
from ..model.state import Packing

#: Names under which packings record the contact law: the registry's (:mod:`grainshear.model.laws`) and the
#: LAMMPS cross-check's printed forms of the same laws.
LAW_ALIASES = {
    **{name: name for name in FORCE_LAWS},
    "K(D_ij/r_ij - 1)": "inverse",
    "K(1 - r_ij/D_ij)": "linear",
}
FLOOR_KINDS = FLOORS


@dataclass(frozen=True)
class ContactGroup:
    """Contacts of one kind (grain-grain, grain-plate or grain-floor), one row per contact.

    Attributes
    ----------
    i : (n,) int64, the grain.
    j : (n,) int64, its partner: a grain index (grain-grain, i < j, each contact once), a plate or floor
        particle index (into ``Packing.plate_offsets`` / ``Packing.floor_pos``), or -1 for the flat wall.
    branch : (n, dim) float64, r_i - r_j under the minimum image in x (and z), in D. For the flat wall,
        r_j is the contact point (x_i, 0, z_i), so the branch is (0, y_i, 0).
    d_ij : (n,) float64, contact distance (D_i + D_j)/2, in D (flat wall: D_i, the mirror image's).
    force : (n, dim) float64, the contact force on grain i from j, in p D^(d-1). Flat wall: the normal
        force of the contact law with r = 2 y_i plus the tangential force that the no-slip wall carries
        (minus the tangential part of the grain's other contact forces; frictional packings: the force that
        balances the grain's contact torque). Frictional packings: the normal force plus the tangential
        spring's, -k_t xi (k_t = kt_ratio K / D_ij).
    tangential : (n, dim) float64, the tangential part of ``force`` (zeros for frictionless packings).
    """

    i: np.ndarray
    j: np.ndarray
    branch: np.ndarray
    d_ij: np.ndarray
    force: np.ndarray
    tangential: np.ndarray | None = None

    @property
    def tangential_force(self) -> np.ndarray:
        """(n, dim) the tangential part of ``force`` (zeros without friction)."""
        return np.zeros_like(self.force) if self.tangential is None else self.tangential

    @property
    def normal_force(self) -> np.ndarray:
        """(n,) the normal force's magnitude, in p D^(d-1)."""
        fn = self.force - self.tangential_force
        return np.sqrt((fn**2).sum(axis=1))

    @property
    def n(self) -> int:
        """Number of contacts."""
        return int(self.i.shape[0])

    @property
    def distance(self) -> np.ndarray:
        """(n,) |branch|, in D."""
        return np.sqrt((self.branch**2).sum(axis=1))

    @property
    def normal(self) -> np.ndarray:
        """(n, dim) unit vectors branch / |branch|."""
        return self.branch / self.distance[:, None]

    @property
    def total_force(self) -> np.ndarray:
        """(dim,) sum of the forces on the grains from their partners, in p D^(d-1)."""
        return self.force.sum(axis=0)


@dataclass(frozen=True)
class Contacts:
    """Every contact of one packing, by kind, with what the tensors need to normalise.

    Attributes
    ----------
    grain, plate, floor : ContactGroup, grain-grain, grain-plate and grain-floor contacts.
    N : int, number of grains; dim : int, 2 or 3; L : float, periodic edge in D.
    plate_y : float, height of the plate particles' centres above y = 0, in D (nan without a plate).
    K : float, contact stiffness in p D^(d-1) (= kappa); law : "inverse" or "linear";
    floor_kind : "frozen_lattice" or "flat_noslip"; friction : the packing's mu (0: frictionless).
    """

    grain: ContactGroup
    plate: ContactGroup
    floor: ContactGroup
    N: int
    dim: int
    L: float
    plate_y: float
    K: float
    law: str
    floor_kind: str
    friction: float = 0.0

    @property
    def boundary_groups(self) -> tuple[ContactGroup, ContactGroup]:
        return (self.plate, self.floor)


def contact_model(packing: Packing) -> tuple[float, str, str]:
    """Contact stiffness, law and floor kind recorded in a packing's meta.

    Reads ``meta["params"]`` (grainshear's packings) or the top level of ``meta`` (the LAMMPS cross-check's
    packings). Missing entries take the spec's defaults (kappa = 1000, the inverse law of Eq. A3, a frozen
    lattice floor when the packing has floor particles, else the flat wall).

    Parameters
    ----------
    packing : Packing.

    Returns
    -------
    K : float, in p D^(d-1) (numerically kappa).
    law : "inverse" or "linear".
    floor_kind : "frozen_lattice" or "flat_noslip".

    Raises
    ------
    ParameterError
        For an unknown law or floor, a non-positive kappa, or a lattice floor without floor particles.
    """
    meta = packing.meta or {}
    raw = meta.get("params")
    params: dict = raw if isinstance(raw, dict) else {}

    def get(key, default):
        if key in params:
            return params[key]
        return meta.get(key, default)

    kappa = get("kappa", 1000.0)
    if (
        not isinstance(kappa, (int, float))
        or isinstance(kappa, bool)
        or not kappa > 0
        or not math.isfinite(kappa)
    ):
        raise ParameterError(f"kappa must be a positive number (got {kappa!r} in the packing's meta)")
    law_name = get("force_law", "inverse")
    if law_name not in LAW_ALIASES:
        raise ParameterError(f"force_law must be one of {sorted(LAW_ALIASES)} (got {law_name!r})")
    default_floor = "frozen_lattice" if packing.floor_pos.shape[0] else "flat_noslip"
    floor_kind = get("floor", default_floor)
    if floor_kind not in FLOOR_KINDS:
        raise ParameterError(f"floor must be one of {FLOOR_KINDS} (got {floor_kind!r})")
    if floor_kind == "frozen_lattice" and packing.floor_pos.shape[0] == 0:
        raise ParameterError("the packing's meta says floor='frozen_lattice' but it has no floor particles")
    return float(kappa), LAW_ALIASES[law_name], floor_kind


def contact_force_magnitude(r: np.ndarray, d_ij: np.ndarray, K: float, law: str) -> np.ndarray:
    """Repulsive normal force of the contact law at centre distance ``r`` < ``d_ij``.

    Parameters
    ----------
    r, d_ij : (n,) float64, centre distance and contact distance, in D.
    K : float, stiffness in p D^(d-1).
    law : "inverse" (Eq. A3, F = K (D_ij/r - 1)) or "linear" (App. A2, F = K (1 - r/D_ij)).

    Returns
    -------
    (n,) float64, |F| in p D^(d-1), zero where r >= d_ij.

    Notes
    -----
    The same laws as ``grainshear.engine.kernels.pair_force_kernel`` (vectorised here; the tests compare the
    two on dense random configurations).
    """
    r = np.asarray(r, dtype=float)
    d_ij = np.asarray(d_ij, dtype=float)
    if law == "inverse":
        f = K * (d_ij / r - 1.0)
    elif law == "linear":
        f = K * (1.0 - r / d_ij)
    else:
        raise ParameterError(f"law must be 'inverse' or 'linear' (got {law!r})")
    return np.where(r < d_ij, f, 0.0)


def _wrap(x: np.ndarray, L: float) -> np.ndarray:
    """Map into [0, L) (np.mod can return L itself for tiny negative inputs)."""
    x = np.mod(x, L)
    x[x >= L] -= L
    return x


def _empty_group(dim: int) -> ContactGroup:
    return ContactGroup(
        i=np.zeros(0, np.int64),
        j=np.zeros(0, np.int64),
        branch=np.zeros((0, dim)),
        d_ij=np.zeros(0),
        force=np.zeros((0, dim)),
    )


def find_contacts(
    packing: Packing,
    K: float | None = None,
    law: str | None = None,
    floor_kind: str | None = None,
    min_force: float = 0.0,
) -> Contacts:
    """Every contact (centre distance r < D_ij) of a packing, by kind.

    Parameters
    ----------
    packing : Packing. Grain x (and z) need not be wrapped; plate particles sit at plate_pos +
        plate_offsets (diameter 1), floor particles at floor_pos (diameter 1).
    K, law, floor_kind : override the packing's meta (see :func:`contact_model`).
    min_force : float >= 0, in p D^(d-1) (riverbed: m g'): keep only contacts whose force exceeds it
        (default 0: every overlapping pair, the spec's "in contact"). At an MS packing, contacts with a
        force of the order of F_tol are not resolved by the protocol: whether a rattler ends touching a
        neighbour depends on how the relaxation ended (damped dynamics leaves some, with forces up to a few
        F_tol; FIRE fewer), so a ``min_force`` of about 100 F_tol (1e-6) gives a contact network, z and
        fabric independent of it (measured at 2D L = 8: such contacts carry <= 2e-8, the weakest others
        >= 5e-3). The flat wall's contacts are not filtered.

    Returns
    -------
    Contacts.

    Raises
    ------
    ParameterError
        If the periodic edge is below 2 max(D_ij) (the minimum image would be ambiguous) or the meta is
        invalid.

    Notes
    -----
    All particles go into one cKDTree, periodic in x (and z) with edge L and with a y extent larger than
    the system plus the cutoff, so that nothing is found across y. Pairs closer than the largest diameter
    are queried, then kept when r < D_ij: O(N log N).
    """
    mK, mlaw, mfloor = contact_model(packing)
    K = mK if K is None else float(K)
    law = mlaw if law is None else LAW_ALIASES.get(law, law)
    floor_kind = mfloor if floor_kind is None else floor_kind
    if floor_kind not in FLOOR_KINDS:
        raise ParameterError(f"floor_kind must be one of {FLOOR_KINDS} (got {floor_kind!r})")
    N, dim = packing.pos.shape
    L = float(packing.box[0])
    plate = packing.plate_particles
    floor = packing.floor_pos if floor_kind == "frozen_lattice" else np.zeros((0, dim))
    n_plate, n_floor = plate.shape[0], floor.shape[0]
    x = np.concatenate([packing.pos, plate, floor]).astype(float, copy=True)
    diam = np.concatenate([packing.diam, np.ones(n_plate + n_floor)])
    cutoff = float(diam.max()) if diam.size else 1.0
    if L < 2.0 * cutoff:
        raise ParameterError(f"L must be >= 2 max(D_ij) = {2 * cutoff:g} for the minimum image (got {L:g})")
    periodic = [0] if dim == 2 else [0, 2]
    for k in periodic:
        x[:, k] = _wrap(x[:, k], L)
    y0 = float(x[:, 1].min()) if x.shape[0] else 0.0
    x[:, 1] -= y0
    span_y = float(x[:, 1].max()) if x.shape[0] else 0.0
    box = np.full(dim, L)
    box[1] = 2.0 * (span_y + 2.0 * cutoff) + 1.0  # no pair can reach across y
    tree = cKDTree(x, boxsize=box)
    pairs = tree.query_pairs(cutoff, output_type="ndarray").astype(np.int64)
    pairs = pairs[pairs[:, 0] < N]  # query_pairs gives i < j; drop wall-wall pairs
    i, j = pairs[:, 0], pairs[:, 1]
    branch = x[i] - x[j]
    for k in periodic:
        branch[:, k] -= L * np.round(branch[:, k] / L)
    r = np.sqrt((branch**2).sum(axis=1))
    d_ij = 0.5 * (diam[i] + diam[j])
    keep = r < d_ij
    i, j, branch, r, d_ij = i[keep], j[keep], branch[keep], r[keep], d_ij[keep]
    f_mag = contact_force_magnitude(r, d_ij, K, law)
    if min_force > 0.0:
        keep = f_mag > float(min_force)
        i, j, branch, r, d_ij, f_mag = i[keep], j[keep], branch[keep], r[keep], d_ij[keep], f_mag[keep]
    force = (f_mag / r)[:, None] * branch
    mu, kt_ratio = friction_model(packing)
    tangential = None
    if mu > 0.0:
        tangential = _tangential_forces(packing, i, j, d_ij, K * kt_ratio, n_plate + n_floor)
        force = force + tangential

    def group(mask, offset):
        order = np.lexsort((j[mask], i[mask]))
        return ContactGroup(
            i=i[mask][order],
            j=(j[mask] - offset)[order],
            branch=branch[mask][order],
            d_ij=d_ij[mask][order],
            force=force[mask][order],
            tangential=None if tangential is None else tangential[mask][order],
        )

    gg = group(j < N, 0)
    gp = group((j >= N) & (j < N + n_plate), N)
    if floor_kind == "frozen_lattice":
        gf = group(j >= N + n_plate, N + n_plate)
    else:
        gf = _flat_wall_contacts(packing, gg, gp, K, law)
    plate_y = float(packing.plate_pos[1]) if n_plate else float("nan")
    return Contacts(
        grain=gg, plate=gp, floor=gf, N=N, dim=dim, L=L, plate_y=plate_y, K=K, law=law, floor_kind=floor_kind,
        friction=mu,
    )  # fmt: skip


def friction_model(packing: Packing) -> tuple[float, float]:
    """(mu, kt_ratio) of a packing's meta (mu 0 for frictionless packings and those without contact history)."""
    raw = (packing.meta or {}).get("params")
    params: dict = raw if isinstance(raw, dict) else {}
    mu = float(params.get("friction", 0.0) or 0.0)
    if packing.contacts is None:
        mu = 0.0
    return mu, float(params.get("kt_ratio", 2.0 / 7.0))


def _tangential_forces(packing, i, j, d_ij, K_t, n_walls) -> np.ndarray:
    """(n, dim) -k_t xi of the contacts (i, j) (j numbered grains, plate, floor as in the engine), from the
    packing's contact history; zero where a contact has none. k_t = K_t / D_ij."""
    pairs, _keys, xi = packing.contacts
    out = np.zeros((i.shape[0], packing.dim))
    if pairs.shape[0] == 0 or i.shape[0] == 0:
        return out
    n_all = packing.N + n_walls
    code = pairs[:, 0] * n_all + pairs[:, 1]
    order = np.argsort(code)
    code, xi = code[order], xi[order]
    want = i * n_all + j
    at = np.clip(np.searchsorted(code, want), 0, code.size - 1)
    hit = code[at] == want
    out[hit] = -(K_t / d_ij[hit])[:, None] * xi[at[hit]]
    return out


def _flat_wall_contacts(
    packing: Packing, gg: ContactGroup, gp: ContactGroup, K: float, law: str
) -> ContactGroup:
    """Contacts with the flat no-slip wall at y = 0 (a grain touches it when y_i < D_i/2).

    The normal force is the contact law's with r = 2 y_i, D_ij = D_i (the mirror image), as in the engine;
    the tangential force is whatever makes the grain's tangential contact force zero, since the engine sets
    the tangential force of every touching grain to zero and the wall carries it. Body forces (the riverbed's
    gravity and drag) are not contact forces and are not included. Frictional packings: the grain may roll,
    and the wall's tangential force f at the contact point (-a_i e_y from the centre) is whatever makes the
    grain's contact torque zero (2D f_x = -T_z / a_i; 3D also f_z = T_x / a_i), the force the engine's
    rolling constraint exerts at MS (body forces exert no torque, so they are included there).
    """
    N, dim = packing.pos.shape
    y = packing.pos[:, 1]
    touching = np.flatnonzero(y < 0.5 * packing.diam)
    if touching.size == 0:
        return _empty_group(dim)
    other = _sum_forces(N, dim, gg, (gp,))
    force = np.zeros((touching.size, dim))
    yt = y[touching]
    fn = np.where(
        yt > 0.0, contact_force_magnitude(2.0 * np.maximum(yt, 1e-300), packing.diam[touching], K, law), 0.0
    )
    force[:, 1] = fn
    tangential = None
    if friction_model(packing)[0] > 0.0:
        T = _sum_torques(N, dim, packing.diam, ((gg, True), (gp, False)))[touching]
        a = 0.5 * packing.diam[touching]
        tangential = np.zeros((touching.size, dim))
        tangential[:, 0] = -T[:, -1] / a
        if dim == 3:
            tangential[:, 2] = T[:, 0] / a
        force += tangential
    else:
        for k in [0] if dim == 2 else [0, 2]:
            force[:, k] = -other[touching, k]
    branch = np.zeros((touching.size, dim))
    branch[:, 1] = yt
    return ContactGroup(
        i=touching.astype(np.int64),
        j=np.full(touching.size, -1, np.int64),
        branch=branch,
        d_ij=packing.diam[touching].astype(float),
        force=force,
        tangential=tangential,
    )


def _sum_forces(N: int, dim: int, grain: ContactGroup | None, walls=()) -> np.ndarray:
    """(N, dim) sum of contact forces on each grain: a grain-grain group acts on i (+F) and j (-F, Newton's
    third law); wall groups act on i only."""
    out = np.zeros((N, dim))
    for g, both in [(grain, True)] + [(w, False) for w in walls]:
        if g is None or g.n == 0:
            continue
        for k in range(dim):
            out[:, k] += np.bincount(g.i, weights=g.force[:, k], minlength=N)
            if both:
                out[:, k] -= np.bincount(g.j, weights=g.force[:, k], minlength=N)
    return out


def net_contact_forces(contacts: Contacts) -> np.ndarray:
    """(N, dim) net contact force on every grain (grain-grain, plate and floor), in p D^(d-1).

    At an MS packing of simple shear (no body forces) every row is below the force tolerance F_tol.
    """
    return _sum_forces(contacts.N, contacts.dim, contacts.grain, contacts.boundary_groups)


def net_contact_torques(contacts: Contacts, diam: np.ndarray) -> np.ndarray:
    """(N, 1) in 2D or (N, 3) in 3D: the net torque of the tangential contact forces on every grain,
    T_i = sum_c -a_i n_c x F_t,c with a_i = D_i / 2 and n_c = branch / |branch| (zeros without friction),
    in p D^d. At a frictional MS packing every |T_i| / a_i is below F_tol."""
    groups = ((contacts.grain, True), (contacts.plate, False), (contacts.floor, False))
    return _sum_torques(contacts.N, contacts.dim, diam, groups)


def _sum_torques(N: int, dim: int, diam: np.ndarray, groups) -> np.ndarray:
    """(N, 1 or 3) sum of -a_i n x F_t over (group, both) pairs (both: grain-grain, acting on j too)."""
    out = np.zeros((N, 1 if dim == 2 else 3))
    for g, both in groups:
        if g.n == 0 or g.tangential is None:
            continue
        n = g.normal
        ft = g.tangential
        c = (n[:, 0] * ft[:, 1] - n[:, 1] * ft[:, 0])[:, None] if dim == 2 else np.cross(n, ft)
        np.add.at(out, g.i, -0.5 * diam[g.i][:, None] * c)
        if both:
            np.add.at(out, g.j, -0.5 * diam[g.j][:, None] * c)
    return out


def sliding_fraction(contacts: Contacts, tol: float = 1e-6) -> float:
    """The share of contacts at the Coulomb limit, |F_t| >= (1 - tol) mu |F_n| (grain-grain, plate and
    floor contacts together; nan without contacts or friction). The flat no-slip wall's contacts are left
    out: they have no Coulomb limit (the wall holds its grains' contact points at rest)."""
    mu = contacts.friction
    ft, fn = [], []
    for g in (contacts.grain, contacts.plate, contacts.floor):
        if g is contacts.floor and contacts.floor_kind == "flat_noslip":
            continue
        if g.n:
            ft.append(np.sqrt((g.tangential_force**2).sum(axis=1)))
            fn.append(g.normal_force)
    if not ft or mu <= 0.0:
        return float("nan")
    t, n = np.concatenate(ft), np.concatenate(fn)
    return float(np.mean(t >= (1.0 - tol) * mu * n))
