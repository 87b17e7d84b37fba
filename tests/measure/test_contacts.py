"""Contact detection against an O(N^2) oracle, contact forces against the engine, and the rattler rule."""

import numpy as np
import pytest

from grainshear.engine.integrate import Simulation
from grainshear.errors import ParameterError
from grainshear.measure import coordination, find_contacts, find_rattlers, net_contact_forces
from grainshear.measure.contacts import ContactGroup, Contacts, contact_model
from tests.conftest import make_config


def jiggled(packing, seed, amplitude=0.06, swell=1.03):
    """An MS packing with every grain displaced at random and swollen by 3 %: many contacts of unequal
    forces (overlaps ~ 0.03 D instead of p/K ~ 0.001 D), no deep overlaps (the engine refuses r < D_ij/2)."""
    p = packing.copy()
    p.diam = p.diam * swell
    rng = np.random.default_rng(seed)
    p.pos = p.pos + amplitude * (2.0 * rng.random(p.pos.shape) - 1.0)
    p.pos[:, 1] = np.maximum(p.pos[:, 1], 0.3)  # keep above the flat wall's y = 0
    return p


def brute_force_pairs(packing):
    """Set of (kind, i, j) with r < D_ij by an explicit loop over all pairs and the minimum image."""
    N, dim = packing.pos.shape
    L = packing.L
    walls = {"plate": packing.plate_particles, "floor": packing.floor_pos}
    out = set()

    def mi(d):
        d = d.copy()
        d[..., 0] -= L * np.round(d[..., 0] / L)
        if dim == 3:
            d[..., 2] -= L * np.round(d[..., 2] / L)
        return np.sqrt((d**2).sum(-1))

    for i in range(N):
        r = mi(packing.pos[i] - packing.pos[i + 1 :])
        for k in np.flatnonzero(r < 0.5 * (packing.diam[i] + packing.diam[i + 1 :])):
            out.add(("grain", i, i + 1 + int(k)))
        for name, w in walls.items():
            if w.shape[0]:
                r = mi(packing.pos[i] - w)
                for k in np.flatnonzero(r < 0.5 * (packing.diam[i] + 1.0)):
                    out.add((name, i, int(k)))
    return out


def as_set(c):
    return (
        {("grain", int(a), int(b)) for a, b in zip(c.grain.i, c.grain.j)}
        | {("plate", int(a), int(b)) for a, b in zip(c.plate.i, c.plate.j)}
        | {("floor", int(a), int(b)) for a, b in zip(c.floor.i, c.floor.j)}
    )


@pytest.mark.parametrize(("dim", "name"), [(2, "2d_L7_seed1"), (3, "3d_L8_seed1")])
def test_contacts_equal_brute_force(crosscheck, dim, name):
    p = jiggled(crosscheck(name), seed=dim, amplitude=0.02)
    # shift by half a box so that many grains and wall particles straddle the periodic edges
    p.pos[:, 0] += 0.5 * p.L
    p.plate_pos[0] += 0.5 * p.L
    p.floor_pos[:, 0] += 0.5 * p.L
    c = find_contacts(p)
    assert as_set(c) == brute_force_pairs(p)
    assert c.grain.n > p.N and c.plate.n > 0 and c.floor.n > 0  # the comparison is not vacuous


@pytest.mark.parametrize("law", ["inverse", "linear"])
@pytest.mark.parametrize(("dim", "name"), [(2, "2d_L10_seed1"), (3, "3d_L8_seed1")])
def test_contact_forces_equal_engine_lattice_floor(crosscheck, dim, name, law):
    p = jiggled(crosscheck(name), seed=5)
    sim = Simulation(p, make_config(p.N, dim, law=law))  # computes forces at construction
    c = find_contacts(p, law=law)
    # the engine sums the same pair forces in another order: agreement to rounding of O(10) terms of
    # size K * overlap ~ 100
    np.testing.assert_allclose(net_contact_forces(c), sim.grain_forces, rtol=0, atol=1e-10)
    np.testing.assert_allclose(-c.plate.total_force, sim.plate_contact_force, rtol=0, atol=1e-10)
    np.testing.assert_allclose(-c.floor.total_force, sim.floor_contact_force, rtol=0, atol=1e-10)


def test_contact_forces_equal_engine_flat_floor(sheared_ms):
    initial, _ = sheared_ms(dim=2, L=7, sigma=0.1, seed=1, floor="flat_noslip")
    p = jiggled(initial, seed=3, amplitude=0.03)
    p.pos[:, 1] = np.maximum(p.pos[:, 1], 0.35)  # some grains deep in the wall, none near y = 0
    sim = Simulation(p, make_config(p.N, 2, floor="flat_noslip"))
    c = find_contacts(p)
    assert c.floor_kind == "flat_noslip" and c.floor.n >= 3 and np.all(c.floor.j == -1)
    # the engine zeroes the tangential force of touching grains; our wall's tangential force does the same
    np.testing.assert_allclose(net_contact_forces(c), sim.grain_forces, rtol=0, atol=1e-10)
    np.testing.assert_allclose(c.floor.branch[:, 1], p.pos[c.floor.i, 1])


def test_translation_by_L_gives_the_same_contacts(crosscheck):
    p = crosscheck("3d_L8_seed1")
    q = p.copy()
    for k in (0, 2):
        q.pos[:, k] += p.L
        q.plate_pos[k] += p.L
        q.floor_pos[:, k] -= p.L
    a, b = find_contacts(p), find_contacts(q)
    assert as_set(a) == as_set(b)
    np.testing.assert_allclose(b.grain.force, a.grain.force, atol=1e-9)


def _graph_contacts(N, dim, pairs, walls=()):
    """Contacts with the given grain-grain pairs and grain-wall contacts (unit branches and forces)."""

    def group(i, j):
        n = len(i)
        return ContactGroup(
            i=np.asarray(i, np.int64),
            j=np.asarray(j, np.int64),
            branch=np.ones((n, dim)),
            d_ij=np.ones(n),
            force=np.ones((n, dim)),
        )

    gi, gj = zip(*pairs) if pairs else ((), ())
    wi = list(walls)
    return Contacts(
        grain=group(gi, gj),
        plate=group(wi, [0] * len(wi)),
        floor=group([], []),
        N=N,
        dim=dim,
        L=10.0,
        plate_y=5.0,
        K=1000.0,
        law="inverse",
        floor_kind="frozen_lattice",
    )


def test_rattlers_removed_iteratively():
    # 2D (a grain needs >= 3 contacts). 0-1-2-3 is a 4-clique (3 contacts each): never rattlers.
    # 4 touches 0, 1 and 5; 5 touches 4 and 6; 6 touches only 5; 7 touches nothing.
    # Round 1 removes 6 (1 contact) and 7 (0); then 5 has 1 -> removed; then 4 has 2 -> removed.
    pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (0, 4), (1, 4), (4, 5), (5, 6)]
    c = _graph_contacts(8, 2, pairs)
    r = find_rattlers(c)
    assert r.tolist() == [False] * 4 + [True] * 4
    co = coordination(c)
    assert co.z == pytest.approx(2 * len(pairs) / 8)
    assert co.z_nr == pytest.approx(2 * 6 / 4)
    assert co.n_rattlers == 4


def test_wall_contacts_count_against_rattling():
    # the same graph, but 5 also touches the plate and 6 touches the plate twice (two plate particles):
    # 6 has 3 contacts, 5 has 3, 4 has 3: nobody rattles except the isolated 7
    pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (0, 4), (1, 4), (4, 5), (5, 6)]
    c = _graph_contacts(8, 2, pairs, walls=[5, 6, 6])
    assert find_rattlers(c).tolist() == [False] * 7 + [True]
    # in 3D the threshold is 4 contacts: the clique's 3 contacts are not enough, and the removal cascades
    c3 = _graph_contacts(8, 3, pairs, walls=[5, 6, 6])
    assert find_rattlers(c3).all()


def test_meta_at_top_level_and_under_params(crosscheck):
    p = crosscheck("2d_L7_seed1")  # LAMMPS layout: kappa, force_law "K(D_ij/r_ij - 1)" at top level
    assert contact_model(p) == (1000.0, "inverse", "frozen_lattice")
    p.meta = {"params": {"kappa": 500.0, "force_law": "linear", "floor": "frozen_lattice"}, "kappa": 1.0}
    assert contact_model(p) == (500.0, "linear", "frozen_lattice")
    c = find_contacts(p)
    assert c.K == 500.0 and c.law == "linear"


@pytest.mark.parametrize(
    ("meta", "match"),
    [
        ({"force_law": "hertz"}, "force_law"),
        ({"kappa": -3.0}, "kappa"),
        ({"floor": "sticky"}, "floor"),
    ],
)
def test_bad_meta_raises(crosscheck, meta, match):
    p = crosscheck("2d_L7_seed1")
    p.meta = meta
    with pytest.raises(ParameterError, match=match):
        find_contacts(p)


def test_lattice_floor_without_particles_raises(crosscheck):
    p = crosscheck("2d_L7_seed1")
    p.floor_pos = np.zeros((0, 2))
    with pytest.raises(ParameterError, match="no floor particles"):
        find_contacts(p)
    # without a floor entry in meta an empty floor means the flat wall
    p.meta = {"kappa": 1000.0}
    assert find_contacts(p).floor_kind == "flat_noslip"


def test_box_too_small_for_minimum_image_raises(crosscheck):
    p = crosscheck("2d_L7_seed1")
    p.box[0] = 2.0  # below 2 * 1.4
    with pytest.raises(ParameterError, match="minimum image"):
        find_contacts(p)
