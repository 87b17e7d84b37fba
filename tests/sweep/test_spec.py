"""Study files: expansion into statepoints, content-hash ids, shared preparations, and one test per bad-input
rule (each names the key and the reason)."""

import re

import pytest

from grainshear.errors import SweepSpecError
from grainshear.params import ShearParams
from grainshear.sweep import SweepSpec, prep_id, task_id

from .conftest import ROOT, study_text


def spec_of(text, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return SweepSpec.from_toml(p)


def test_expansion_seeds_and_order(tmp_path):
    spec = spec_of(study_text(L=(5, 7), sigma=(0.15, 0.05), runs=3, base_seed=10), tmp_path)
    pts = spec.statepoints()
    assert spec.n_runs == len(pts) == 12
    assert [p.seed for p in pts[:4]] == [10] * 4 and sorted({p.seed for p in pts}) == [10, 11, 12]
    assert [(p.L, p.sigma) for p in pts[:4]] == [(7, 0.05), (7, 0.15), (5, 0.05), (5, 0.15)]
    assert len({p.task_id for p in pts}) == 12
    # one preparation per (L, seed), shared by every Sigma
    assert len({p.prep_id for p in pts}) == 6
    for p in pts:
        assert p.params == ShearParams(dim=2, L=p.L, sigma=p.sigma).to_dict()
        assert p.prep_params["sigma"] == 0.0


def test_ids_are_content_hashes(tmp_path):
    a = spec_of(study_text(sigma=(0.1,), runs=1), tmp_path).statepoints()[0]
    # the same run spelled differently (a default given explicitly, an int for a float) has the same id
    b = spec_of(
        study_text(sigma=(0.1,), runs=1, params={"kappa": 1000, "strain_cap": 10.0}), tmp_path
    ).statepoints()[0]
    assert a.task_id == b.task_id and a.prep_id == b.prep_id
    assert a.task_id == task_id(ShearParams(L=5, sigma=0.1).to_dict(), 0)
    # a model parameter or the seed changes the id; a drive-only one keeps the preparation
    c = spec_of(study_text(sigma=(0.1,), runs=1, params={"kappa": 2000.0}), tmp_path).statepoints()[0]
    d = spec_of(study_text(sigma=(0.1,), runs=1, params={"strain_cap": 5.0}), tmp_path).statepoints()[0]
    e = spec_of(study_text(sigma=(0.1,), runs=1, base_seed=1), tmp_path).statepoints()[0]
    assert len({a.task_id, c.task_id, d.task_id, e.task_id}) == 4
    assert d.prep_id == a.prep_id and c.prep_id != a.prep_id and e.prep_id != a.prep_id
    assert prep_id(ShearParams(L=5, sigma=0.3, max_steps_shear=7), 0) == a.prep_id


def test_ids_of_earlier_sweeps_unchanged():
    """Fields added later (finish, fire_*) are left out of the ids at their defaults, so a sweep started
    before they existed resumes with the same task and preparation ids (values recorded from 0.1.0)."""
    p = ShearParams(L=5, sigma=0.1)
    assert task_id(p.to_dict(), 3) == "d60f76bdcbe56bc2"
    assert prep_id(p, 3) == "0181637d88e5f072"
    # with finish = "damped" the FIRE settings do nothing and do not name the run
    assert task_id(p.replace(fire_switch=0.5).to_dict(), 3) == "d60f76bdcbe56bc2"
    fire = p.replace(finish="fire")
    assert task_id(fire.to_dict(), 3) != task_id(p.to_dict(), 3) and prep_id(fire, 3) != prep_id(p, 3)
    assert task_id(fire.replace(fire_switch=0.5).to_dict(), 3) != task_id(fire.to_dict(), 3)
    # the driven stage's FIRE settings do not touch the preparation: runs differing in them share it
    assert prep_id(fire.replace(fire_switch=0.5, fire_verify=0.2), 3) == prep_id(fire, 3)
    assert prep_id(fire.replace(fire_switch_prepare=0.5), 3) != prep_id(fire, 3)


def test_riverbed_by_name(tmp_path):
    spec = spec_of(
        study_text(L=(20,), sigma=(0.3, 0.5), runs=1, geometry="riverbed", params={"delta_cap": 50.0}),
        tmp_path,
    )
    pts = spec.statepoints()
    assert {p.geometry for p in pts} == {"riverbed"} and pts[0].params["delta_cap"] == 50.0
    assert pts[0].prep_id == pts[1].prep_id  # Sigma' and delta_cap act only in the driven stage


def test_example_tiny_2d():
    spec = SweepSpec.from_toml(f"{ROOT}/examples/tiny-2d.toml")
    pts = spec.statepoints()
    assert len(pts) == 24 and len({p.prep_id for p in pts}) == 8
    assert spec.L == (5, 7) and spec.sigma == (0.05, 0.1, 0.15) and spec.dim == 2


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        (study_text() + "sigmas = [0.1]\n", "sigmas", "unknown key"),
        (study_text(L=(-4,)), "L[0]", "integer >= 2"),
        (study_text(L=(5, 1)), "L[1]", "integer >= 2"),
        ("L = 5\nsigma = []\nruns = 2\n", "sigma", "non-empty"),
        ("L = []\nsigma = 0.1\nruns = 2\n", "L", "non-empty"),
        ("L = 5\nsigma = 0.1\nruns = '4'\n", "runs", "integer >= 1"),
        ("L = 5\nsigma = 0.1\nruns = 0\n", "runs", "integer >= 1"),
        ("L = 5.0\nsigma = 0.1\nruns = 2\n", "L", "integer"),
        ("L = true\nsigma = 0.1\nruns = 2\n", "L", "integer"),
        ("L = 5\nsigma = ['a']\nruns = 2\n", "sigma[0]", "real number"),
        ("L = 5\nsigma = [0.1, 0.1]\nruns = 2\n", "sigma", "repeated"),
        ("L = 5\nsigma = 0.1\n", "runs", "missing"),
        ("L = 5\nsigma = 0.1\nruns = 2\ndim = 4\n", "dim", "2 or 3"),
        ("L = 5\nsigma = 0.1\nruns = 2\nbase_seed = -1\n", "base_seed", ">= 0"),
        ("L = 5\nsigma = 0.1\nruns = 2\nkeep_packings = 'yes'\n", "keep_packings", "true or false"),
        ("L = 5\nsigma = 0.1\nruns = 2\ngeometry = 'hopper'\n", "geometry", "must be one of"),
        ("L = 20\nsigma = 0.1\nruns = 2\ngeometry = 'riverbed'\ndim = 3\n", "dim", "2D only"),
        ("L = 5\nsigma = 0.1\nruns = 2\nparams = 3\n", "params", "table"),
        (study_text(params={"kappa": -1.0}), "params.kappa", "kappa must be > 0"),
        (study_text(params={"kapa": 1.0}), "params", "unknown parameter"),
        (study_text(params={"L": 7}), "params.L", "top level"),
        (study_text(params={"floor": "sand"}), "params.floor", "floor must be one of"),
        (study_text(sigma=(12.0,)), "sigma=12", "sigma must be <= 10"),
        (
            study_text(params={"delta_cap": 5.0}),
            "params",
            "unknown parameter",
        ),  # a riverbed key in a shear study
        ("L = [5\n", "", "not a valid TOML"),
    ],
)
def test_bad_study_names_key_and_reason(tmp_path, text, key, reason):
    with pytest.raises(SweepSpecError) as info:
        spec_of(text, tmp_path)
    msg = str(info.value)
    assert str(tmp_path / "s.toml") in msg
    assert key in msg and reason in msg


def test_missing_file(tmp_path):
    with pytest.raises(SweepSpecError, match="cannot read"):
        SweepSpec.from_toml(tmp_path / "nope.toml")


def test_runs_per_L_table_gives_each_L_its_own_seeds():
    spec = SweepSpec.from_dict({"L": [5, 7], "sigma": [0.1, 0.2], "runs": {"5": 3, "7": 2}, "base_seed": 4})
    seeds = {L: sorted({sp.seed for sp in spec.statepoints() if sp.L == L}) for L in (5, 7)}
    assert seeds == {5: [4, 5, 6], 7: [4, 5]}
    assert spec.n_runs == len(spec.statepoints()) == 2 * (3 + 2)
    assert spec.runs_of(5) == 3 and spec.runs_of(7) == 2
    # the same numbers for every L is the plain form: the same runs, the same study
    same = SweepSpec.from_dict({"L": [5, 7], "sigma": [0.1], "runs": {"5": 2, "7": 2}})
    plain = SweepSpec.from_dict({"L": [5, 7], "sigma": [0.1], "runs": 2})
    assert same.study_hash == plain.study_hash and same.runs_per_L == ()


@pytest.mark.parametrize(
    ("runs", "message"),
    [
        ({"5": 3}, "no runs for L = [7]"),
        ({"5": 3, "7": 2, "9": 1}, "runs.9: is not an L of the study"),
        ({"5": 3, "7": 0}, "runs.7: must be an integer >= 1"),
        ({"5": 3, "x": 2}, "runs.x: must be keyed by an L"),
    ],
)
def test_runs_per_L_table_bad_input_names_the_key(runs, message):
    with pytest.raises(SweepSpecError, match=re.escape(message)):
        SweepSpec.from_dict({"L": [5, 7], "sigma": [0.1], "runs": runs})
