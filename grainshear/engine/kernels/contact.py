"""The contact law, written once: the normal force of a pair, of a grain on the flat floor, the riverbed's
body forces and the Cundall-Strack tangential spring. Small inlined numba functions over scalars.

Normal laws (``law``): 0 is Eq. (A3), F = K (D_ij / r - 1) r_hat; 1 is App. A2, F = K (1 - r / D_ij) r_hat;
both repulsive, zero for r >= D_ij. The flat floor (``floor_kind`` 1) is a mirror wall at y = 0: a grain
touches it when y_i < D_i / 2, with the normal force of the same law at r = 2 y_i and D_ij = D_i.

Tangential (frictional grains): k_t = kt_ratio K / D_ij; the stretch xi of a contact is rotated into the
tangent plane keeping its length (skipped when |xi . n| k_t <= FRAME_EPS mu F_n, as LAMMPS does), advanced by
dt v_t, and F_t = -k_t xi capped at mu F_n (then xi = -F_t / k_t, the slip counted as frictional work).
In 2D a stretch rotated into the tangent plane is a multiple xi_t of t = (-n_y, n_x), so the same law
runs on that one number (:func:`tangent_stretch_2d`, :func:`tangential_force_2d`): the same values in exact
arithmetic with two square roots and a division fewer, the last bits rounded otherwise.
"""

import math

from numba import njit

#: LAMMPS's EPSILON of the frame update of the tangential stretch
FRAME_EPS = 1e-10


@njit(cache=True, inline="always")
def pair_force_kernel(r2, dij, K, law):
    """|F| / r of one pair at squared distance r2 < dij^2: one sqrt, one division."""
    inv_r = 1.0 / math.sqrt(r2)
    if law == 0:
        return K * (dij * inv_r - 1.0) * inv_r
    return K * (inv_r - 1.0 / dij)


@njit(cache=True)
def pair_energy_kernel(r2, dij, K, law):
    """Pair energy U(r), zero at r = D_ij: K (r - D - D ln(r/D)) for law 0, K D (1 - r/D)^2 / 2 for law 1."""
    r = math.sqrt(r2)
    if law == 0:
        return K * (r - dij - dij * math.log(r / dij))
    return 0.5 * K * dij * (1.0 - r / dij) ** 2


@njit(cache=True, inline="always")
def floor_normal(yi, di, K, law, want_energy):
    """A grain at height yi < D_i / 2 on the flat floor: (normal force along y, its energy if
    ``want_energy`` else 0, overlap error: r = 2 y_i below half of D_i)."""
    r2 = 4.0 * yi * yi
    bad = r2 < 0.25 * di * di
    fy = 0.0
    U = 0.0
    if yi > 0.0:
        fr = pair_force_kernel(r2, di, K, law)
        if want_energy:
            U = pair_energy_kernel(r2, di, K, law)
        fy = fr * 2.0 * yi
    return fy, U, bad


@njit(cache=True, inline="always")
def body_force(mass_i, B_i, yi, gravity, flow_rate):
    """The riverbed's body forces on a grain: (B_i (v0/H) y_i along x, -m_i g along y)."""
    return B_i * flow_rate * yi, -(mass_i * gravity)


@njit(cache=True, inline="always")
def tangential_force(hx, hy, hz, nx, ny, nz, vtx, vty, vtz, kt, fcrit, dt, update):
    """The Cundall-Strack spring of one contact: stretch (hx, hy, hz), normal n, sliding velocity v_t.

    With ``update`` the stretch is rotated into the tangent plane and advanced by dt v_t (a step); without,
    the force is that of the stored stretch. Returns (F_t (3), new stretch (3), sliding, frictional work)."""
    if update:
        rsht = hx * nx + hy * ny + hz * nz
        if abs(rsht) * kt > FRAME_EPS * fcrit:
            shrmag = math.sqrt(hx * hx + hy * hy + hz * hz)
            hx -= rsht * nx
            hy -= rsht * ny
            hz -= rsht * nz
            prj = math.sqrt(hx * hx + hy * hy + hz * hz)
            s = shrmag / prj if prj > 0.0 else 0.0
            hx *= s
            hy *= s
            hz *= s
        hx += dt * vtx
        hy += dt * vty
        hz += dt * vtz
    fsx = -kt * hx
    fsy = -kt * hy
    fsz = -kt * hz
    magfs = math.sqrt(fsx * fsx + fsy * fsy + fsz * fsz)
    slid = False
    wf = 0.0
    if magfs > fcrit:
        shrmag = math.sqrt(hx * hx + hy * hy + hz * hz)
        if shrmag != 0.0:
            s = fcrit / magfs
            fsx *= s
            fsy *= s
            fsz *= s
            hx = -fsx / kt
            hy = -fsy / kt
            hz = -fsz / kt
            # Coulomb force times the slip (the length the spring gave up)
            wf = fcrit * (shrmag - math.sqrt(hx * hx + hy * hy + hz * hz))
        else:
            fsx = 0.0
            fsy = 0.0
            fsz = 0.0
        slid = True
    return fsx, fsy, fsz, hx, hy, hz, slid, wf


@njit(cache=True, inline="always")
def tangent_stretch_2d(hx, hy, nx, ny):
    """A 2D stretch (hx, hy) rotated into the tangent plane of n keeping its length, as the signed length
    xi_t along t = (-n_y, n_x): :func:`tangential_force`'s frame update when it applies."""
    c = nx * hy - ny * hx
    if c == 0.0:  # along n: no tangent part to keep (tangential_force's prj = 0)
        return 0.0
    return math.copysign(math.sqrt(hx * hx + hy * hy), c)


@njit(cache=True, inline="always")
def tangential_force_2d(hs, vts, kt, fcrit, dt):
    """:func:`tangential_force` in 2D on a stretch in the tangent plane, xi = hs t, advanced by dt v_t with
    v_t = vts t. Returns (F_t . t, new hs, sliding, frictional work)."""
    hs += dt * vts
    fts = -kt * hs
    slid = False
    wf = 0.0
    if abs(fts) > fcrit:
        h0 = abs(hs)
        fts = math.copysign(fcrit, fts)
        hs = -fts / kt
        wf = fcrit * (h0 - abs(hs))
        slid = True
    return fts, hs, slid, wf
