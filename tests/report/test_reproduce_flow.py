"""reproduce() without simulations: the sweeps it hands to run_sweep (one per geometry, on one client, with
the caller's options), the study copies, and the partial report of a directory where nothing has run."""

import contextlib
import os
from pathlib import Path

import pytest

from grainshear import reproduce as R
from grainshear.errors import ParameterError


@pytest.fixture
def fake_sweeps(monkeypatch):
    calls = []

    @contextlib.contextmanager
    def connected(workers=None, scheduler=None, dashboard=False):
        calls.append(("connect", workers, scheduler))
        yield "client"

    def run_sweep(spec, out, **kw):
        calls.append(("sweep", spec.name, os.path.basename(out), kw["scheduler"], kw["retry_failed"]))

        class S:
            done = censored = failed = executed = bundles = 0
            wall_seconds = 0.0

        return S()

    from grainshear import sweep
    from grainshear.sweep import cluster

    monkeypatch.setattr(sweep, "run_sweep", run_sweep)
    monkeypatch.setattr(cluster, "connected", connected)
    return calls


def test_one_sweep_per_geometry_on_one_client(tmp_path, fake_sweeps):
    res = R.reproduce(
        "smoke",
        tmp_path / "o",
        workers=2,
        geometries=("riverbed", "shear2d"),
        retry_failed=True,
        command="test",
    )
    assert fake_sweeps == [
        ("connect", 2, None),
        ("sweep", "shear2d-smoke", "shear2d", "client", True),
        ("sweep", "riverbed-smoke", "riverbed", "client", True),
    ]
    assert sorted(os.listdir(tmp_path / "o" / "studies")) == ["riverbed.toml", "shear2d.toml"]
    # nothing ran: a partial report that says so, every figure skipped with its reason
    assert not res.complete and res.failed == 0
    md = Path(res.report_md).read_text(encoding="utf-8")
    assert "This report is partial" in md and "no run has finished" in md
    assert all(e.skipped for e in res.figures)


def test_report_only_runs_no_sweep(tmp_path, fake_sweeps):
    """A report-only call never sweeps; on a folder that holds no reproduce study it is refused, saying so."""
    with pytest.raises(ParameterError, match=r"--report-only: .* holds no reproduce study"):
        R.reproduce("smoke", tmp_path / "o", geometries=("shear3d",), run=False)
    assert fake_sweeps == []


def test_sessions_of_an_empty_directory(tmp_path):
    from grainshear.study import sweep_sessions

    s = sweep_sessions(tmp_path)
    assert s.empty and "wall_seconds" in s.columns


def test_a_report_only_call_reports_on_the_study_files_as_run(tmp_path, fake_sweeps):
    """A study directory whose study file differs from the shipped one (its own fast settings, or a shipped
    study changed since): --report-only reports on that file and never writes the shipped one over it."""
    out = tmp_path / "o"
    R.reproduce("smoke", out, geometries=("shear2d",), command="test")  # the study copy
    from grainshear.sweep.layout import db_path
    from grainshear.sweep.store import Store

    (out / "sweeps" / "shear2d").mkdir(parents=True)  # the (fake) sweep ran nothing: an empty store
    Store.open(db_path(out / "sweeps" / "shear2d")).conn.close()
    study = out / "studies" / "shear2d.toml"
    text = study.read_text(encoding="utf-8").replace('name = "shear2d-smoke"', 'name = "shear2d-as-run"')
    assert text != study.read_text(encoding="utf-8")
    study.write_text(text, encoding="utf-8")
    said = []
    res = R.reproduce("smoke", out, geometries=("shear2d",), run=False, log=said.append)
    assert study.read_text(encoding="utf-8") == text
    assert res.analyses["shear2d"].spec.name == "shear2d-as-run"
    assert any("as run" in m for m in said)
