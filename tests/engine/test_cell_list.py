"""The Verlet list built through the cell list equals the O(N^2) brute-force oracle, with periodic images,
grains near the periodic edges, and boxes with fewer than three cells along an edge."""

import numpy as np
import pytest

from grainshear.engine import kernels as kn
from tests.conftest import random_dense


def pair_set_from_list(x, diam, N, L, dim, skin):
    start = np.zeros(N + 1, kn.NB_START_DTYPE)
    cap = 64 * len(x)
    nb_j = np.zeros(cap, kn.NB_INDEX_DTYPE)
    nb_img = np.zeros((cap, 2), np.int8)
    n = kn.build_list_kernel(x, diam, N, L, dim, skin, start, nb_j, nb_img)
    assert n <= cap
    out = set()
    for i in range(N):
        for k in range(start[i], start[i + 1]):
            out.add((i, int(nb_j[k]), int(nb_img[k, 0]), int(nb_img[k, 1])))
    assert len(out) == n  # no pair image listed twice
    return out


def pair_set_brute(x, diam, N, L, dim, skin):
    cap = 64 * len(x)
    oi = np.zeros(cap, np.int64)
    oj = np.zeros(cap, np.int64)
    oimg = np.zeros((cap, 2), np.int64)
    n = kn.brute_force_pairs_kernel(x, diam, N, L, dim, skin, oi, oj, oimg)
    return {(int(oi[k]), int(oj[k]), int(oimg[k, 0]), int(oimg[k, 1])) for k in range(n)}


def with_walls(pos, diam, L, dim, top):
    """Append a plate layer at y = top and a floor layer at y = 0 (unit particles on the lattice)."""
    s = np.arange(L) + 0.5
    if dim == 2:
        layer = np.column_stack([s, np.zeros(L)])
    else:
        gx, gz = np.meshgrid(s, s, indexing="ij")
        layer = np.column_stack([gx.ravel(), np.zeros(L * L), gz.ravel()])
    plate = layer.copy()
    plate[:, 1] = top
    x = np.vstack([pos, plate, layer])
    d = np.concatenate([diam, np.ones(2 * len(layer))])
    return np.ascontiguousarray(x), d


@pytest.mark.parametrize(
    ("dim", "L", "seed"), [(2, 8, 1), (2, 3, 2), (2, 2, 3), (3, 4, 4), (3, 3, 5), (3, 2, 6)]
)
@pytest.mark.parametrize("skin", [0.05, 0.3])
def test_list_equals_brute_force(dim, L, seed, skin):
    pos, diam = random_dense(dim, L, seed, phi_like=0.8, height=6.0)
    # push a third of the grains to within 0.05 D of a periodic edge
    rng = np.random.default_rng(seed)
    edge = rng.random(len(pos)) < 1 / 3
    near = rng.random(edge.sum()) * 0.05
    pos[edge, 0] = np.where(rng.random(edge.sum()) < 0.5, near, L - near)
    x, d = with_walls(pos, diam, L, dim, top=6.0)
    N = len(pos)
    got = pair_set_from_list(x, d, N, float(L), dim, skin)
    want = pair_set_brute(x, d, N, float(L), dim, skin)
    assert got == want
    assert len(want) > N // 2  # the test is not vacuous


def test_list_counts_each_grain_wall_pair():
    pos = np.array([[0.5, 0.9], [3.0, 5.1]])
    x, d = with_walls(pos, np.array([1.0, 1.0]), 4, 2, top=6.0)
    got = pair_set_from_list(x, d, 2, 4.0, 2, 0.2)
    # grain 0 at (0.5, 0.9) is within 1.2 of floor particles at x = 0.5 only (x = 1.5 and 3.5 are farther)
    assert {(0, j, i0, i1) for (g, j, i0, i1) in got if g == 0 and j >= 2 + 4} == {(0, 6, 0, 0)}
    # grain 1 at (3.0, 5.1) is within 1.2 of the plate particles at x = 2.5 and 3.5
    assert {j for (g, j, _, _) in got if g == 1 and 2 <= j < 6} == {4, 5}
