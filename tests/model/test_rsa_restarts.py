"""Random sequential addition starts again when a grain finds no place (it failed outright for about 1 seed in
40 of 3D L = 3 at phi0 0.3: 9 of the medium study's 880 preparations), and is unchanged where it succeeded."""

import numpy as np
import pytest

from grainshear.errors import ParameterError
from grainshear.model.packing import _sequential_addition, random_sequential_addition
from grainshear.params import ShearParams, fast_settings
from grainshear.protocols import prepare_packing


def test_a_seed_whose_first_pass_failed_now_prepares():
    # 3D L = 3, seed 30 with the fast settings: "could not place grain 25 without overlap" before
    r = prepare_packing(ShearParams(dim=3, L=3, **fast_settings("shear", 3)), 30)
    assert r.converged and r.packing.N == 27


def test_a_first_pass_that_succeeds_is_unchanged_and_a_failing_one_is_retried():
    diam = np.where(np.arange(27) < 9, 1.2, 1.0)
    # a 3 x 7.5 x 3 slab and 100 tries a grain: the first pass fails for about 1 seed in 4, cheaply
    args = (diam, 3.0, 3, 0.0, 7.5)
    n_first_failed = 0
    for seed in range(24):
        one = _sequential_addition(*args, np.random.default_rng(seed), 100)
        full = random_sequential_addition(*args, np.random.default_rng(seed), max_tries=100)
        if one is not None:
            np.testing.assert_array_equal(full, one)
        else:
            n_first_failed += 1
        d = full[:, None, :] - full[None, :, :]
        for k in (0, 2):
            d[..., k] -= 3.0 * np.round(d[..., k] / 3.0)
        r2 = (d * d).sum(-1) + np.eye(27) * 1e9
        assert (r2 >= (0.5 * (diam[:, None] + diam[None, :])) ** 2 - 1e-12).all()
    assert n_first_failed >= 1  # the case exercises the restart


def test_an_impossible_fraction_still_raises_naming_phi0():
    diam = np.ones(40)
    with pytest.raises(ParameterError, match="phi0"):
        random_sequential_addition(diam, 3.0, 3, 0.0, 3.0, np.random.default_rng(0), max_tries=50, restarts=3)
