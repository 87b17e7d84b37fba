"""Bad input raises ParameterError naming the parameter (one test per rule)."""

import math

import pytest

from grainshear.errors import ParameterError, PhysicsWarning
from grainshear.model.geometry import get_geometry
from grainshear.params import ShearParams, params_from_dict


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"L": 1}, "L"),
        ({"L": -4}, "L"),
        ({"L": 7.5}, "L"),
        ({"L": 7.0}, "L"),
        ({"L": "7"}, "L"),
        ({"sigma": -0.1}, "sigma"),
        ({"sigma": math.nan}, "sigma"),
        ({"sigma": math.inf}, "sigma"),
        ({"kappa": 0.0}, "kappa"),
        ({"kappa": -5.0}, "kappa"),
        ({"dim": 4}, "dim"),
        ({"dim": 1}, "dim"),
        ({"floor": "sandpaper"}, "floor"),
        ({"damping": "x"}, "damping"),
        ({"force_law": "hertz"}, "force_law"),
        ({"Gamma": -1.0}, "Gamma"),
        ({"dt_factor": 0.0}, "dt_factor"),
        ({"F_tol": 0.0}, "F_tol"),
        ({"n_check": 0}, "n_check"),
        ({"strain_cap": 0.0}, "strain_cap"),
        ({"phi0": 0.9}, "phi0"),
        ({"skin": 0.0}, "skin"),
        ({"plate_check": "mean"}, "plate_check"),
        ({"max_steps_shear": 0}, "max_steps_shear"),
        ({"finish": "minimise"}, "finish"),
        ({"fire_switch": 0.0}, "fire_switch"),
        ({"fire_switch": math.nan}, "fire_switch"),
        ({"fire_verify": 2.0}, "fire_verify"),
        ({"fire_switch_prepare": -1.0}, "fire_switch_prepare"),
    ],
)
def test_bad_shear_params(kw, name):
    with pytest.raises(ParameterError, match=name):
        ShearParams(**kw)


def test_soft_or_underdamped_warns():
    with pytest.warns(PhysicsWarning):
        ShearParams(kappa=100.0)
    with pytest.warns(PhysicsWarning):
        ShearParams(Gamma=1.0)


def test_unknown_geometry_and_keys():
    with pytest.raises(ParameterError, match="geometry"):
        get_geometry("couette")
    with pytest.raises(ParameterError, match="geometry"):
        params_from_dict({"geometry": "couette"})
    with pytest.raises(ParameterError, match="bogus"):
        params_from_dict({"geometry": "shear", "bogus": 1})


def test_to_dict_round_trip():
    p = ShearParams(dim=3, L=4, sigma=0.1, kappa=2000.0)
    q = params_from_dict(p.to_dict())
    assert q == p.replace(diameter_ratio=1.2, v_tol=1e-8)


def test_fast_settings():
    from grainshear.params import fast_settings

    prep = {"placement": "pushed", "fire_switch_prepare": 1.0}
    dt = {"dt_factor": 0.4}  # validated as ensembles (benchmarks/ensembles.py)
    assert fast_settings("shear", 2) == {"finish": "fire", "phi0": 0.6, **prep, **dt}
    # in 3D the fast preparation is opt-in: it shifts z_nr a little
    assert fast_settings("shear", 3) == {"finish": "fire", **dt}
    assert fast_settings("shear", 3, fast_preparation=True) == {"finish": "fire", "phi0": 0.45, **prep, **dt}
    assert fast_settings("shear", 3, larger_dt=False) == {"finish": "fire"}
    assert fast_settings("shear", 2, fast_preparation=False) == {"finish": "fire", "phi0": 0.45, **dt}
    assert fast_settings("shear", 2, larger_dt=False) == {"finish": "fire", "phi0": 0.6, **prep}
    assert fast_settings("riverbed", 2) == {"finish": "fire", **dt}
    assert "phi0" not in fast_settings("riverbed", 2)
    ShearParams(dim=3, L=4, **fast_settings("shear", 3))  # valid parameters
    with pytest.raises(ParameterError, match="geometry"):
        fast_settings("couette", 2)
