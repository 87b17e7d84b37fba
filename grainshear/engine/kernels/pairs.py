"""The neighbour loop, written once: the contacts of one row of the half Verlet list.

The half list holds, for grain i, only grains j > i and wall particles. :func:`contact_row` walks row i:
the pair vector from the list's per-pair constants (``nb.geo``: the periodic shift of j and D_ij), the
normal law of :mod:`.contact`, and, for frictional grains (``fric`` not None), the sliding velocity of the
contact point, the tangential spring and the torques. It returns the row's force on grain i (the caller
adds it where its scheme needs it) and subtracts each pair's force from particle j, so when row i is done
the force on grain i is complete. Every force evaluation of the engine (the fused frictionless step, the
full frictionless evaluation, the frictional one) is this loop over rows.

``three`` must be a compile-time constant (``len(m.plate_ext) == 3``) and ``fric`` None or a tuple: numba
then compiles the 2D and 3D, frictionless and frictional loops from this one source, each without the terms
it does not use. Units are the caller's.
"""

import math

from numba import njit

from .contact import pair_energy_kernel, pair_force_kernel, tangential_force


@njit(cache=True, inline="always", error_model="numpy")
def contact_row(x, F, nb, k0, k1, xi, yi, zi, fxi, fyi, fzi, K, law, three, want_energy, acc, fric):
    """Row i (entries k0..k1 of ``nb``) of grain i at (xi, yi, zi), its force sums starting at (fxi, fyi,
    fzi).

    ``acc`` = (U, U_t, W_f, contacts, sliding): running sums (normal energy if ``want_energy``, spring
    energy, frictional work, counts), returned updated. ``fric`` None (frictionless) or
    (i, v, w, T, hist, plate_vel, diam, N, n_plate, kt_ratio, mu, arm, dt, update): the frictional grains'
    velocities (N, dim), angular velocities and torques (N, 1 or 3), each pair's stretch, and the tangential
    law's constants (:func:`.contact.tangential_force`); the torques are added to ``T`` here, and a listed
    pair out of contact forgets its stretch. Returns (fxi, fyi, fzi, overlap error, acc).
    """
    U, Ut, Wf, nc, ns = acc
    bad = False
    for kk in range(k0, k1):
        j = nb.j[kk]
        dx = xi - x[j, 0] - nb.geo[kk, 0]
        dy = yi - x[j, 1]
        dz = 0.0
        r2 = dx * dx + dy * dy
        if three:
            dz = zi - x[j, 2] - nb.geo[kk, 2]
            r2 += dz * dz
        dij = nb.geo[kk, 1]
        q = dij * dij
        if r2 < q:
            bad |= r2 < 0.25 * q  # the same bits as 0.25 * dij * dij
            fr = pair_force_kernel(r2, dij, K, law)
            if want_energy:
                U += pair_energy_kernel(r2, dij, K, law)
            fx = fr * dx
            fy = fr * dy
            fz = fr * dz
            if fric is not None:
                i, v, w, T, hist, plate_vel, diam, N, n_plate, kt_ratio, mu, arm, dt, update = fric
                r = math.sqrt(r2)
                inv_r = 1.0 / r
                fn = fr * r
                nx = dx * inv_r
                ny = dy * inv_r
                nz = dz * inv_r
                ai = 0.5 * diam[i]
                aj = 0.5 * diam[j]
                # relative velocity of i's and j's material points at the contact
                vjx = 0.0
                vjy = 0.0
                vjz = 0.0
                wjx = 0.0
                wjy = 0.0
                wjz = 0.0
                if j < N:
                    vjx = v[j, 0]
                    vjy = v[j, 1]
                    if three:
                        vjz = v[j, 2]
                        wjx = w[j, 0]
                        wjy = w[j, 1]
                        wjz = w[j, 2]
                    else:
                        wjz = w[j, 0]
                elif j < N + n_plate:
                    vjx = plate_vel[0]
                    vjy = plate_vel[1]
                    if three:
                        vjz = plate_vel[2]
                vrx = v[i, 0] - vjx
                vry = v[i, 1] - vjy
                vrz = 0.0
                if three:
                    vrz = v[i, 2] - vjz
                    wrx = ai * w[i, 0] + aj * wjx
                    wry = ai * w[i, 1] + aj * wjy
                    wrz = ai * w[i, 2] + aj * wjz
                else:
                    wrx = 0.0
                    wry = 0.0
                    wrz = ai * w[i, 0] + aj * wjz
                vnn = vrx * nx + vry * ny + vrz * nz
                # v_t - (wr x n)
                vtx = vrx - vnn * nx - (wry * nz - wrz * ny)
                vty = vry - vnn * ny - (wrz * nx - wrx * nz)
                vtz = vrz - vnn * nz - (wrx * ny - wry * nx)
                kt = kt_ratio * K / dij
                fcrit = mu * fn
                hz = 0.0
                if three:
                    hz = hist[kk, 2]
                fsx, fsy, fsz, hx, hy, hz, slid, wf = tangential_force(
                    hist[kk, 0], hist[kk, 1], hz, nx, ny, nz, vtx, vty, vtz, kt, fcrit, dt, update
                )
                nc += 1
                if slid:
                    ns += 1
                    Wf += wf
                hist[kk, 0] = hx
                hist[kk, 1] = hy
                if three:
                    hist[kk, 2] = hz
                if want_energy:
                    Ut += 0.5 * kt * (hx * hx + hy * hy + hz * hz)
                fx = fr * dx + fsx
                fy = fr * dy + fsy
                fz = fr * dz + fsz
                # n x F_t, and the torque arms
                ci = ai
                cj = aj
                if arm == 1:
                    ci = ai - 0.5 * (dij - r)
                    cj = aj - 0.5 * (dij - r)
                tx = ny * fsz - nz * fsy
                ty = nz * fsx - nx * fsz
                tz = nx * fsy - ny * fsx
                if three:
                    T[i, 0] -= ci * tx
                    T[i, 1] -= ci * ty
                    T[i, 2] -= ci * tz
                    if j < N:
                        T[j, 0] -= cj * tx
                        T[j, 1] -= cj * ty
                        T[j, 2] -= cj * tz
                else:
                    T[i, 0] -= ci * tz
                    if j < N:
                        T[j, 0] -= cj * tz
            fxi += fx
            fyi += fy
            F[j, 0] -= fx
            F[j, 1] -= fy
            if three:
                fzi += fz
                F[j, 2] -= fz
        elif fric is not None:
            hist = fric[4]
            hist[kk, 0] = 0.0
            hist[kk, 1] = 0.0
            if three:
                hist[kk, 2] = 0.0
    return fxi, fyi, fzi, bad, (U, Ut, Wf, nc, ns)
