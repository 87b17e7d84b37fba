"""Factories shared by the tests: small systems built directly on the engine's arrays."""

import functools
import os

import numpy as np
import pytest

from grainshear.engine.integrate import EngineConfig, Simulation
from grainshear.model.state import Packing

DATA = os.path.join(os.path.dirname(__file__), "data")


def make_packing(pos, diam, L, plate=None, floor=None, vel=None):
    """A Packing with grains at ``pos`` (N, dim) and optional plate/floor particle arrays."""
    pos = np.asarray(pos, float)
    N, dim = pos.shape
    box = np.zeros(dim)
    box[0] = L
    if dim == 3:
        box[2] = L
    plate_off = np.zeros((0, dim)) if plate is None else np.asarray(plate, float)
    floor = np.zeros((0, dim)) if floor is None else np.asarray(floor, float)
    diam = np.asarray(diam, float)
    return Packing(
        pos=pos,
        vel=np.zeros((N, dim)) if vel is None else np.asarray(vel, float),
        diam=diam,
        mass=diam**dim,
        box=box,
        plate_pos=np.zeros(dim),
        plate_vel=np.zeros(dim),
        plate_offsets=plate_off,
        floor_pos=floor,
        meta={},
    )


def make_config(
    N,
    dim,
    K=1000.0,
    law="inverse",
    Gamma=5.0,
    dt=None,
    skin=0.2,
    plate_ext=None,
    floor="frozen_lattice",
    gravity=0.0,
    flow_rate=0.0,
    F_tol=1e-8,
    n_check=100,
):
    return EngineConfig(
        K=K,
        law=law,
        floor=floor,
        B_i=np.full(N, Gamma),
        dt=0.1 / np.sqrt(K) if dt is None else dt,
        skin=skin,
        F_tol=F_tol,
        v_tol=F_tol,
        n_check=n_check,
        plate_ext=np.zeros(dim) if plate_ext is None else np.asarray(plate_ext, float),
        plate_B=Gamma,
        gravity=gravity,
        flow_rate=flow_rate,
    )


def random_dense(dim, L, seed, phi_like=1.0, height=None):
    """Random (overlapping) grains in a box L^(dim-1) x height: a stress test for lists and forces."""
    rng = np.random.default_rng(seed)
    height = float(L) if height is None else height
    n = int(phi_like * L ** (dim - 1) * height)
    pos = rng.random((n, dim)) * L
    pos[:, 1] = 0.6 + rng.random(n) * (height - 1.2)
    diam = np.where(rng.random(n) < 1 / 3, 1.4 if dim == 2 else 1.2, 1.0)
    return pos, diam


@pytest.fixture
def two_grains():
    """Factory: two grains of diameter 1 along x, overlapping by ``overlap`` (in D), far from walls."""

    def build(dim=2, overlap=0.01, L=10.0):
        pos = np.zeros((2, dim))
        pos[:, 1] = 5.0
        pos[0, 0] = 3.0
        pos[1, 0] = 3.0 + 1.0 - overlap
        if dim == 3:
            pos[:, 2] = 5.0
        return make_packing(pos, [1.0, 1.0], L)

    return build


@functools.cache
def _prepared(dim, L, seed, kw=()):
    from grainshear.params import ShearParams
    from grainshear.protocols import prepare_packing

    res = prepare_packing(ShearParams(dim=dim, L=L, **dict(kw)), seed)
    assert res.converged
    return res


@pytest.fixture
def small_packing():
    """Factory: the prepared Sigma = 0 MS packing of (dim, L, seed), cached across tests (a copy each call)."""

    def build(dim=2, L=7, seed=1, **kw):
        return _prepared(dim, L, seed, tuple(sorted(kw.items()))).packing.copy()

    return build


@pytest.fixture
def sim_factory():
    def build(packing, **kw):
        return Simulation(packing, make_config(packing.N, packing.dim, **kw))

    return build
