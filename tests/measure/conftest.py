"""Fixtures of the measurement tests: real MS packings (sheared by the engine, and the LAMMPS cross-check's)."""

import functools
import os

import pytest

from grainshear.model.state import Packing
from tests.measure.builders import CROSSCHECK


@functools.cache
def _sheared(dim, L, sigma, seed, floor):
    from grainshear.params import ShearParams
    from grainshear.protocols import prepare_packing, shear_to_ms

    params = ShearParams(dim=dim, L=L, sigma=sigma, floor=floor)
    prep = prepare_packing(params, seed)
    assert prep.converged
    res = shear_to_ms(prep.packing, params)
    assert res.status == "ms", res.status
    return prep.packing, res.final


@pytest.fixture
def sheared_ms():
    """Factory: (Sigma = 0 packing, MS packing at Sigma) from prepare_packing + shear_to_ms, cached."""

    def build(dim=2, L=7, sigma=0.1, seed=2, floor="frozen_lattice"):
        initial, final = _sheared(dim, L, sigma, seed, floor)
        return initial.copy(), final.copy()

    return build


@pytest.fixture
def crosscheck():
    """Factory: a LAMMPS cross-check packing (a Sigma = 0 MS packing; its meta keeps kappa at top level)."""

    def build(name="2d_L7_seed1"):
        return Packing.from_npz(os.path.join(CROSSCHECK, name + ".npz"))

    return build
