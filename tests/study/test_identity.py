"""The identity of a run and of a results directory: caps are not identity, parameters that change outcomes
are; a directory made before directories recorded their study has it inferred from its tasks, or is refused
with a message that says how to proceed when it already mixes studies."""

import pytest

from grainshear.errors import SweepSpecError
from grainshear.params import ShearParams
from grainshear.sweep import SweepSpec, run_sweep
from grainshear.sweep.identity import differences, run_key, study_identity
from grainshear.sweep.layout import db_path
from grainshear.sweep.store import Store

from ..sweep.conftest import study_text


def test_caps_are_not_identity_and_the_rest_is():
    base = ShearParams(L=5, sigma=0.1).to_dict()
    assert run_key(base, 1) == run_key(
        ShearParams(L=5, sigma=0.1, strain_cap=0.5, max_steps_shear=10).to_dict(), 1
    )
    for change in ({"kappa": 500.0}, {"dt_factor": 0.2}, {"finish": "fire"}, {"Gamma": 3.0}):
        assert run_key(base, 1) != run_key(ShearParams(L=5, sigma=0.1, **change).to_dict(), 1)
    assert run_key(base, 1) != run_key(base, 2)
    # a study is the same study at other L, Sigma and caps; not at another kappa or dim
    other_point = study_identity(ShearParams(L=9, sigma=0.3, strain_cap=1.0).to_dict())
    assert differences(study_identity(base), other_point) == []
    diff = differences(study_identity(base), study_identity(ShearParams(L=5, sigma=0.1, dim=3).to_dict()))
    assert ("dim", 2, 3) in diff


def _old_directory(tmp_path, *texts):
    """A store as a version before study identities wrote it: its tasks, no recorded identity."""
    out = tmp_path / "old"
    out.mkdir()
    store = Store.open(db_path(out))
    session = store.begin_session(pid=1)
    for k, text in enumerate(texts):
        (tmp_path / f"s{k}.toml").write_text(text)
        store.add_study(SweepSpec.from_toml(tmp_path / f"s{k}.toml"), session)
    store.conn.execute("DELETE FROM meta WHERE key = 'study_identity'")
    store.close()
    return out


def test_an_older_directory_has_its_identity_inferred(tmp_path):
    out = _old_directory(tmp_path, study_text(L=(5,), sigma=(0.1,), runs=1))
    (tmp_path / "k.toml").write_text(study_text(L=(5,), sigma=(0.1,), runs=1, params={"kappa": 500.0}))
    with pytest.raises(SweepSpecError, match=r"kappa = 1000\.0 in old against 500\.0"):
        run_sweep(str(tmp_path / "k.toml"), out, workers=1)


def test_an_older_directory_that_mixes_studies_is_refused_with_a_way_out(tmp_path):
    out = _old_directory(
        tmp_path,
        study_text(L=(5,), sigma=(0.1,), runs=1),
        study_text(L=(5,), sigma=(0.1,), runs=1, params={"kappa": 500.0}),
    )
    (tmp_path / "a.toml").write_text(study_text(L=(5,), sigma=(0.2,), runs=1))
    with pytest.raises(SweepSpecError, match=r"2 different studies .*kappa.*grainshear merge"):
        run_sweep(str(tmp_path / "a.toml"), out, workers=1)
