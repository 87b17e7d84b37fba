"""Sweeps on the batched backend: the same store and rows as the serial backend (each run's steps exactly,
gamma_ms to round-off), resumable, and settings it does not run refused before anything is written."""

import subprocess

import pytest

from grainshear.errors import ParameterError
from grainshear.sweep import SweepSpec, load_results, run_sweep

from .conftest import ROOT, sweep_command

pytest.importorskip("warp")


def _numbers(out):
    return load_results(out).set_index("task_id").sort_index()


def test_a_batched_sweep_stores_the_serial_rows_and_resumes(tmp_path, write_study, cluster):
    from distributed import Client

    study = write_study(L=(5,), sigma=(0.1, 0.15), runs=3, keep_packings=True)
    spec = SweepSpec.from_toml(study)
    with Client(cluster) as client:
        serial = run_sweep(spec, tmp_path / "serial", scheduler=client)
        batched = run_sweep(spec, tmp_path / "batched", scheduler=client, backend="batched", device="cpu")
        again = run_sweep(spec, tmp_path / "batched", scheduler=client, backend="batched", device="cpu")
    assert serial.done == batched.done == 6 and batched.bundles == 1  # one point: one task
    assert again.executed == 0 and again.skipped == 6
    a, b = _numbers(tmp_path / "serial"), _numbers(tmp_path / "batched")
    assert list(a.index) == list(b.index)
    assert (a.status == b.status).all() and (a.steps == b.steps).all()
    assert (a.prepare_steps == b.prepare_steps).all()
    assert b.gamma_ms.to_numpy() == pytest.approx(a.gamma_ms.to_numpy(), rel=1e-9)
    assert b.phi_ms.to_numpy() == pytest.approx(a.phi_ms.to_numpy(), rel=1e-9)
    assert len(list((tmp_path / "batched" / "packings" / "final").iterdir())) == 6


def test_settings_the_batched_backend_does_not_run_are_refused_before_anything_is_written(
    tmp_path, write_study
):
    study = write_study(L=(5,), sigma=(0.1,), runs=1, params={"friction": 0.3})
    with pytest.raises(ParameterError, match=r"friction = 0.3.*allowed: 0.0"):
        run_sweep(study, tmp_path / "a", backend="batched")
    assert not (tmp_path / "a").exists()
    plain = write_study(L=(5,), sigma=(0.1,), runs=1)
    with pytest.raises(ParameterError, match="checkpoint_every"):
        run_sweep(plain, tmp_path / "b", backend="batched", checkpoint_every=5.0)
    with pytest.raises(ParameterError, match="backend must be"):
        run_sweep(plain, tmp_path / "c", backend="gpu")
    assert not (tmp_path / "b").exists() and not (tmp_path / "c").exists()
    cli = subprocess.run(
        sweep_command(study, "--out", tmp_path / "d", "--backend", "batched"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert cli.returncode == 2 and "friction" in cli.stderr
    assert not (tmp_path / "d").exists()


def test_reproduce_with_the_batched_backend_refuses_the_riverbed_before_writing(tmp_path):
    from grainshear.reproduce import reproduce

    with pytest.raises(ParameterError, match="geometry riverbed: geometry = 'riverbed'"):
        reproduce("smoke", tmp_path / "a", backend="batched")
    assert not (tmp_path / "a").exists()
