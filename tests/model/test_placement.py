"""The pushed placement (grainshear.model.placement): valid (no overlap beyond its tolerance, inside the
slab, the mixture unchanged), its pair search exact, its work O(N) (counted, not timed), and the shear
geometry's fast preparation built on it."""

import numpy as np
import pytest

from grainshear.errors import ParameterError
from grainshear.model.geometry import get_geometry
from grainshear.model.packing import bidisperse_diameters, grain_volume, packing_height_for
from grainshear.model.placement import PlacementStats, overlapping_pairs, pushed_placement
from grainshear.params import ShearParams, fast_settings


def _slab(dim, L, phi, seed, ratio=None, gap=0.0):
    rng = np.random.default_rng(seed)
    N = L**dim
    ratio = ratio or (1.4 if dim == 2 else 1.2)
    diam = bidisperse_diameters(N, round(N / 3), ratio, rng)
    h = packing_height_for(float(grain_volume(diam, dim).sum()), L, dim, phi)
    return diam, 0.5, 0.5 + h, rng


def _brute_overlaps(pos, diam, L, dim):
    d = pos[None, :, :] - pos[:, None, :]
    for k in range(dim):
        if k != 1:
            d[..., k] -= L * np.round(d[..., k] / L)
    r = np.sqrt((d * d).sum(axis=-1))
    contact = 0.5 * (diam[None, :] + diam[:, None])
    i, j = np.nonzero(np.triu(r < contact, 1))
    return set(zip(i.tolist(), j.tolist())), (contact - r)[np.triu_indices(len(diam), 1)] / contact[
        np.triu_indices(len(diam), 1)
    ]


@pytest.mark.parametrize(("dim", "L"), [(2, 2), (2, 3), (2, 7), (3, 2), (3, 3), (3, 4)])
def test_pair_search_is_exact(dim, L):
    """Every overlapping pair, each once, also with fewer than three cells along a periodic axis."""
    diam, lo, hi, rng = _slab(dim, L, 0.7 if dim == 2 else 0.5, seed=L)
    pos = rng.random((len(diam), dim))
    pos[:, [k for k in range(dim) if k != 1]] *= L
    pos[:, 1] = lo + pos[:, 1] * (hi - lo)
    i, j, sep, dist, contact = overlapping_pairs(pos, diam, L, dim, lo, hi)
    want, _ = _brute_overlaps(pos, diam, L, dim)
    assert set(zip(i.tolist(), j.tolist())) == want and len(i) == len(want)
    np.testing.assert_allclose(dist, np.linalg.norm(sep, axis=1))
    assert np.all(dist < contact)


@pytest.mark.parametrize(("dim", "L", "phi"), [(2, 8, 0.6), (2, 5, 0.7), (3, 4, 0.5), (3, 3, 0.45)])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_placement_is_valid(dim, L, phi, seed):
    diam, lo, hi, rng = _slab(dim, L, phi, seed)
    before = np.sort(diam)
    tol = 1e-3
    pos = pushed_placement(diam, L, dim, lo, hi, rng, tol=tol)
    assert pos.shape == (L**dim, dim) and np.all(np.isfinite(pos))
    assert np.array_equal(np.sort(diam), before)  # the mixture as drawn: N/3 large grains
    assert int((diam > 1).sum()) == round(L**dim / 3)
    r = 0.5 * diam
    assert np.all(pos[:, 1] >= lo + r - 1e-12) and np.all(pos[:, 1] <= hi - r + 1e-12)
    for k in range(dim):
        if k != 1:
            assert np.all((pos[:, k] >= 0) & (pos[:, k] < L))
    _, rel = _brute_overlaps(pos, diam, L, dim)
    assert rel.max() <= tol  # no pair overlaps by more than tol of its contact distance
    # the packing fraction asked for: grain volume over the slab
    assert abs(grain_volume(diam, dim).sum() / (L ** (dim - 1) * (hi - lo)) - phi) < 1e-12


def test_gap_leaves_a_margin():
    diam, lo, hi, rng = _slab(2, 6, 0.55, 4)
    pos = pushed_placement(diam, 6, 2, lo, hi, rng, tol=1e-3, gap=0.05)
    _, rel = _brute_overlaps(pos, diam * 1.05, 6, 2)
    assert rel.max() <= 1e-3  # pushed apart to 1.05 contact distances


def test_work_is_linear_in_N():
    """Pair checks per grain and per sweep stay bounded as N grows 16-fold (a quadratic search would grow
    16-fold), and sweeps do not grow with N beyond a small factor."""
    rates, sweeps = [], []
    for L in (8, 32):
        diam, lo, hi, rng = _slab(2, L, 0.6, 5)
        st = PlacementStats()
        pushed_placement(diam, L, 2, lo, hi, rng, tol=1e-3, stats=st)
        rates.append(st.pair_checks / (len(diam) * st.sweeps))
        sweeps.append(st.sweeps)
    assert rates[1] < 1.5 * rates[0]
    assert sweeps[1] < 3 * sweeps[0]
    assert rates[1] * 32**2 < 0.05 * (32**2) ** 2 / 2  # far below all pairs


def test_too_dense_is_a_clear_error():
    diam, lo, hi, rng = _slab(2, 4, 0.6, 1)
    with pytest.raises(ParameterError, match="phi0"):
        pushed_placement(diam, 4, 2, lo, lo + 0.5, rng)  # thinner than a grain
    diam, lo, hi, rng = _slab(2, 5, 0.6, 1)
    with pytest.raises(ParameterError, match="phi0"):
        pushed_placement(diam, 5, 2, lo, lo + 0.5 * (hi - lo), rng, max_sweeps=50)  # phi 1.2


@pytest.mark.parametrize(("dim", "L"), [(2, 6), (3, 4)])
def test_geometry_uses_the_placement(dim, L):
    p = ShearParams(dim=dim, L=L, **fast_settings("shear", dim, preparation="fast"))
    assert p.placement == "pushed"
    pk = get_geometry("shear").initial_packing(p, 3)
    _, rel = _brute_overlaps(pk.pos, pk.diam, L, dim)
    assert rel.max() <= 1.0 / p.kappa
    assert pk.meta["params"]["placement"] == "pushed"
    # the default stays random sequential addition, bit for bit as before
    q = ShearParams(dim=dim, L=L)
    a, b = get_geometry("shear").initial_packing(q, 3), get_geometry("shear").initial_packing(q, 3)
    assert q.placement == "rsa" and np.array_equal(a.pos, b.pos)
    _, rel = _brute_overlaps(a.pos, a.diam, L, dim)
    assert rel.max() < 0
