"""Recorded runs (frames every k steps or every delta-gamma, the log CSV), movies and the log plot."""

import csv
import math
import os

import numpy as np
import pytest
from PIL import Image

from grainshear.errors import ParameterError
from grainshear.io import record_run
from grainshear.model.state import Packing
from grainshear.params import ShearParams
from grainshear.protocols import shear_to_ms
from grainshear.viz import movie as movie_mod
from grainshear.viz import plot_run_log, read_log, read_run, write_movie

# L = 7, seed 1 at Sigma = 0.05 reaches MS after about 2e5 steps and gamma ~ 0.1 (a few tenths of a second)
DIM, L, SEED, SIGMA = 2, 7, 1, 0.05


@pytest.fixture
def run_setup(small_packing):
    return small_packing(DIM, L, SEED), ShearParams(dim=DIM, L=L, sigma=SIGMA)


@pytest.fixture(scope="module")
def reference():
    from tests.conftest import _prepared

    pk = _prepared(DIM, L, SEED).packing.copy()
    return shear_to_ms(pk, ShearParams(dim=DIM, L=L, sigma=SIGMA), seed=SEED)


def read_rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_frames_every_k_steps_do_not_change_the_run(run_setup, reference, tmp_path):
    pk, params = run_setup
    k = 20_000
    res = record_run(pk, params, tmp_path / "r", every_steps=k, seed=SEED)
    # blocks end only at MS checks, so the trajectory is that of shear_to_ms, bit for bit
    assert res.value == reference.value and res.steps == reference.steps and res.status == "ms"
    assert res.final.equals(reference.final)
    fr = read_run(tmp_path / "r")
    expected = [*range(0, res.steps, k), res.steps]
    assert fr.step.tolist() == expected
    assert len(os.listdir(tmp_path / "r" / "frames")) == len(expected)
    first, last = fr.packing(0), fr.packing(len(fr) - 1)
    np.testing.assert_array_equal(first.pos, pk.pos)
    np.testing.assert_array_equal(last.pos, res.final.pos)
    assert last.meta["status"] == "ms" and last.meta["strain"] == res.value
    assert fr.value[-1] == res.value and fr.value[0] == 0.0
    assert first.meta["params"]["sigma"] == SIGMA  # frames carry the contact model for drawing


def test_frames_every_delta_gamma(run_setup, reference, tmp_path):
    pk, params = run_setup
    dg = 0.02
    res = record_run(pk, params, tmp_path / "g", every_strain=dg)
    assert res.value == reference.value and res.steps == reference.steps
    fr = read_run(tmp_path / "g")
    bins = np.floor(np.abs(fr.value) / dg)
    # one frame in each new strain interval [n dg, (n+1) dg), then the final state
    assert np.all(np.diff(bins[:-1]) >= 1)
    assert len(fr) - 2 <= math.floor(res.value / dg) <= len(fr)
    assert fr.step[-1] == res.steps and len(fr) >= 4


def test_log_csv_has_one_row_per_block(run_setup, reference, tmp_path):
    pk, params = run_setup
    log = tmp_path / "elsewhere.csv"
    res = record_run(pk, params, None, log=log, block_steps=5000)
    rows = read_rows(log)
    assert list(rows[0]) == [
        "stage",
        "step",
        "strain",
        "residual",
        "max_speed",
        "steps_per_second",
        "wall_seconds",
    ]
    steps = [int(r["step"]) for r in rows]
    assert steps == [*range(5000, res.steps, 5000), res.steps]
    assert float(rows[-1]["strain"]) == res.value
    assert float(rows[-1]["residual"]) < params.F_tol * 10
    assert all(float(r["steps_per_second"]) > 0 for r in rows)
    d = read_log(log)
    assert d["value_name"] == "strain" and d["step"].size == len(rows)


@pytest.mark.parametrize(
    ("kw", "msg"),
    [
        (dict(every_steps=150), "multiple of n_check"),
        (dict(every_steps=0), "positive"),
        (dict(every_strain=-0.1), "positive"),
        (dict(every_strain=0.01, out_dir=None), "out_dir"),
    ],
)
def test_bad_recording_options_write_nothing(run_setup, tmp_path, kw, msg):
    pk, params = run_setup
    kw.setdefault("out_dir", tmp_path / "bad")
    with pytest.raises(ParameterError, match=msg):
        record_run(pk, params, **kw)
    assert not (tmp_path / "bad").exists()


def test_mismatched_params_write_nothing(run_setup, tmp_path):
    pk, _ = run_setup
    with pytest.raises(ParameterError):
        record_run(pk, ShearParams(dim=2, L=L + 1, sigma=SIGMA), tmp_path / "bad", every_steps=1000)
    assert not (tmp_path / "bad").exists()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from tests.conftest import _prepared

    out = tmp_path_factory.mktemp("movie") / "run"
    pk = _prepared(DIM, L, SEED).packing.copy()
    record_run(pk, ShearParams(dim=DIM, L=L, sigma=SIGMA), out, every_strain=0.025)
    return out


def test_gif_movie_has_one_frame_per_recorded_frame(recorded, tmp_path):
    n = len(read_run(recorded))
    path = write_movie(recorded, tmp_path / "m.gif", dpi=40)
    assert path == str(tmp_path / "m.gif")
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == n
    path = write_movie(recorded, tmp_path / "m2.gif", dpi=40, every=2)
    with Image.open(path) as im:
        assert im.n_frames == len(range(0, n, 2)) + (0 if (n - 1) % 2 == 0 else 1)


def test_mp4_falls_back_to_gif_without_ffmpeg(recorded, tmp_path, monkeypatch):
    monkeypatch.setattr(movie_mod, "ffmpeg_available", lambda: False)
    path = write_movie(recorded, tmp_path / "m.mp4", dpi=30, every=100)
    assert path == str(tmp_path / "m.gif") and os.path.isfile(path)
    assert not (tmp_path / "m.mp4").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["m.gif"]  # no temporary file left


def test_movie_bad_input(recorded, tmp_path):
    with pytest.raises(ParameterError, match="run directory"):
        write_movie(tmp_path, tmp_path / "m.gif")
    with pytest.raises(ParameterError, match="movie file"):
        write_movie(recorded, tmp_path / "m.png")
    assert not list(tmp_path.iterdir())


def test_log_plot(recorded, tmp_path):
    fig = plot_run_log(recorded / "log.csv", F_tol=1e-8)
    assert len(fig.axes) == 3
    fig.savefig(tmp_path / "log.png", dpi=60)
    with Image.open(tmp_path / "log.png") as im:
        assert im.size[0] > 100
    with pytest.raises(ParameterError):
        plot_run_log(tmp_path / "missing.csv")


def test_frames_are_packings(recorded):
    fr = read_run(recorded)
    pk = Packing.from_npz(fr.files[1])
    assert pk.meta["stage"] == "frame" and pk.meta["frame"] == 1 and pk.meta["step"] == fr.step[1]
