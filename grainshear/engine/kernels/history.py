"""The tangential history of frictional grains through neighbour-list rebuilds.

Every listed pair carries the integer key img + image_i - image_j (x, and z in 3D), which a wrap does not
change (pos + image L is the unwrapped position), so after a rebuild each new pair takes the stretch xi of
the old pair with the same (i, j, key). Frictional grains are not re-sorted, so indices are stable. Plate
particles count image shift / L, floor particles 0. A pair that is not in the new list forgets its xi.
"""

import numpy as np
from numba import njit

from .containers import Spin, Verlet
from .neighbours import build_verlet, set_reference, wrap_kernel


@njit(cache=True)
def pair_keys_kernel(image, plate_shift, N, n_plate, L, dim, nb_start, nb_j, nb_img, key):
    """key[k] = img + image_i - image_j (x, z) of every listed pair: invariant under wrapping."""
    for i in range(N):
        for kk in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[kk]
            jx = 0
            jz = 0
            if j < N:
                jx = image[j, 0]
                if dim == 3:
                    jz = image[j, 2]
            elif j < N + n_plate:
                jx = int(round(plate_shift[j - N, 0] / L))
                if dim == 3:
                    jz = int(round(plate_shift[j - N, 2] / L))
            key[kk, 0] = nb_img[kk, 0] + image[i, 0] - jx
            key[kk, 1] = 0
            if dim == 3:
                key[kk, 1] = nb_img[kk, 1] + image[i, 2] - jz


@njit(cache=True)
def carry_history_kernel(N, dim, o_start, o_j, o_key, o_hist, n_start, n_j, n_key, n_hist):
    """Give each pair of the new list the xi of the old pair with the same (i, j, key), else zero."""
    for i in range(N):
        for kk in range(n_start[i], n_start[i + 1]):
            for d in range(dim):
                n_hist[kk, d] = 0.0
            j = n_j[kk]
            for oo in range(o_start[i], o_start[i + 1]):
                if o_j[oo] == j and o_key[oo, 0] == n_key[kk, 0] and o_key[oo, 1] == n_key[kk, 1]:
                    for d in range(dim):
                        n_hist[kk, d] = o_hist[oo, d]
                    break


@njit(cache=True)
def friction_rebuild_kernel(g, b, nb, spin, N, L, dim, skin):
    """Wrap, rebuild the half list (grown 1.5 times when full) and carry each contact's xi over; reset the
    displacement references and count the rebuild in ``nb.counters[0]``.

    Returns (nb, spin): the Verlet with new arrays (the old ones are read for the history) and the Spin with
    the new stretches."""
    n_plate = b.plate_off.shape[0]
    o_start = nb.start.copy()
    o_j = nb.j.copy()
    o_hist = spin.hist.copy()
    o_key = np.empty((nb.j.shape[0], 2), np.int64)
    pair_keys_kernel(g.image, b.plate_shift, N, n_plate, L, dim, o_start, o_j, nb.img, o_key)
    wrap_kernel(g.x, g.image, N, n_plate, b.plate_pos, b.plate_off, b.plate_shift, L, dim)
    nb = build_verlet(g.x, g.diam, N, L, dim, skin, nb)
    new_hist = np.zeros((nb.j.shape[0], dim))
    n_key = np.empty((nb.j.shape[0], 2), np.int64)
    pair_keys_kernel(g.image, b.plate_shift, N, n_plate, L, dim, nb.start, nb.j, nb.img, n_key)
    carry_history_kernel(N, dim, o_start, o_j, o_key, o_hist, nb.start, nb.j, n_key, new_hist)
    set_reference(g.x, b.plate_pos, N, dim, nb)
    return nb, Spin(spin.w, spin.theta, spin.T, spin.inv_I, spin.br, new_hist, spin.work)


def new_verlet(nb: Verlet, counters) -> Verlet:
    """``nb`` with other counters (a Python-side rebuild counts into a scratch array)."""
    return Verlet(nb.start, nb.j, nb.img, nb.geo, nb.x_ref, nb.plate_ref, counters)
