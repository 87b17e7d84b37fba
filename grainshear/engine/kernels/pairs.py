"""The frictionless neighbour loop, written once: the contacts of one row of the half Verlet list.

The half list holds, for grain i, only grains j > i and wall particles. :func:`contact_row` walks row i:
the pair vector from the list's per-pair constants (``nb.geo``: the periodic shift of j and D_ij) and the
normal law of :mod:`.contact`. It returns the row's force on grain i (the caller adds it where its scheme
needs it) and subtracts each pair's force from particle j, so when row i is done the force on grain i is
complete. Both frictionless force evaluations (the fused step and the full evaluation) are this loop; the
frictional one (:func:`.friction.friction_forces_kernel`) is its twin with the tangential law, over plain
arrays (see there why it is not this helper with a flag).

``len(m.plate_ext)`` is a compile-time constant: the 2D and 3D loops are compiled from this one source, the
z terms removed in 2D. Units are the caller's.
"""

from numba import njit

from .contact import pair_energy_kernel, pair_force_kernel


@njit(cache=True, inline="always", error_model="numpy")
def contact_row(x, F, nb, m, k0, k1, xi, yi, zi, fxi, fyi, fzi, want_energy, U):
    """Row entries k0..k1 of ``nb`` for the grain at (xi, yi, zi), its force sums starting at (fxi, fyi,
    fzi); ``U`` the running normal energy (added to if ``want_energy``). Returns (fxi, fyi, fzi, overlap
    error, U).

    Inlined (numba IR) into its callers; keep its array arguments few: numba reference-counts the arrays an
    inlined helper receives, which in a loop with branches costs per call (measured 2.5 to 7 times slower
    for the frictional row with its ten arrays)."""
    K, law = m.K, m.law
    three = len(m.plate_ext) == 3
    nb_j, geo = nb.j, nb.geo  # taken once a row, not in the pair loop (reference counts)
    bad = False
    for kk in range(k0, k1):
        j = nb_j[kk]
        dx = xi - x[j, 0] - geo[kk, 0]
        dy = yi - x[j, 1]
        dz = 0.0
        r2 = dx * dx + dy * dy
        if three:
            dz = zi - x[j, 2] - geo[kk, 2]
            r2 += dz * dz
        dij = geo[kk, 1]
        q = dij * dij
        if r2 < q:
            bad |= r2 < 0.25 * q  # the same bits as 0.25 * dij * dij
            fr = pair_force_kernel(r2, dij, K, law)
            if want_energy:
                U += pair_energy_kernel(r2, dij, K, law)
            fx = fr * dx
            fy = fr * dy
            fxi += fx
            fyi += fy
            F[j, 0] -= fx
            F[j, 1] -= fy
            if three:
                fz = fr * dz
                fzi += fz
                F[j, 2] -= fz
    return fxi, fyi, fzi, bad, U
