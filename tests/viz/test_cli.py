"""``grainshear show`` and ``grainshear movie``: pictures written, exit 2 and nothing written on bad input."""

import os

import numpy as np
import pytest
from PIL import Image

from grainshear.cli import main
from grainshear.io import read_run, record_run
from grainshear.params import ShearParams


@pytest.fixture
def packing_file(small_packing, tmp_path):
    path = tmp_path / "p.npz"
    small_packing(2, 7, 1).to_npz(path)
    return path


def test_show_packing_writes_png(packing_file, tmp_path, capsys):
    out = tmp_path / "fig.png"
    assert main(["show", str(packing_file), "--out", str(out), "--dpi", "60"]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 100


def test_show_options_and_default_name(packing_file, tmp_path):
    assert (
        main(["show", str(packing_file), "--eigen", "both", "--zoom", "3", "--no-legend", "--dpi", "50"]) == 0
    )
    assert (tmp_path / "p.png").is_file()


def test_show_3d_slab(small_packing, tmp_path):
    src = tmp_path / "p3.npz"
    small_packing(3, 4, 1).to_npz(src)
    out = tmp_path / "slab.pdf"
    assert main(["show", str(src), "--slab-z", "1.5", "--slab-width", "1.2", "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"%PDF"


def test_show_log_csv(small_packing, tmp_path):
    record_run(small_packing(2, 7, 1), ShearParams(dim=2, L=7, sigma=0.05), None, log=tmp_path / "log.csv")
    out = tmp_path / "log.png"
    assert main(["show", str(tmp_path / "log.csv"), "--out", str(out), "--F-tol", "1e-8", "--dpi", "50"]) == 0
    assert out.is_file()


@pytest.mark.parametrize(
    ("make", "args"),
    [
        (None, ["--out", "x.png"]),  # no such file
        ("junk.npz", ["--out", "x.png"]),  # not an npz archive
        ("junk.csv", ["--out", "x.png"]),  # not a run log
        ("junk.txt", ["--out", "x.png"]),  # neither kind
        ("good", ["--out", "x.mp3"]),  # unknown picture format
        ("good", ["--out", "x.png", "--eigen", "stress", "--grain", "9999"]),
        ("good", ["--out", "x.png", "--slab-width", "0"]),
    ],
)
def test_show_bad_input_exit_2_nothing_written(packing_file, tmp_path, capsys, make, args):
    if make is None:
        src = tmp_path / "missing.npz"
    elif make == "good":
        src = packing_file
    else:
        src = tmp_path / make
        src.write_text("1,2,3\n4,5,6\n")
    before = set(os.listdir(tmp_path))
    args = [a if a != "x.png" and a != "x.mp3" else str(tmp_path / a) for a in args]
    assert main(["show", str(src), *args]) == 2
    assert "error" in capsys.readouterr().err
    assert set(os.listdir(tmp_path)) == before


def test_movie_cli(small_packing, tmp_path, capsys):
    run = tmp_path / "run"
    record_run(small_packing(2, 7, 1), ShearParams(dim=2, L=7, sigma=0.05), run, every_strain=0.04)
    out = tmp_path / "m.gif"
    assert main(["movie", str(run), "--out", str(out), "--dpi", "30", "--fps", "4"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == len(read_run(run))


def test_movie_cli_bad_input(tmp_path, capsys):
    assert main(["movie", str(tmp_path), "--out", str(tmp_path / "m.gif")]) == 2
    assert main(["movie", str(tmp_path / "nope"), "--out", str(tmp_path / "m.gif")]) == 2
    assert not list(tmp_path.iterdir())


def test_show_palette_png(packing_file, tmp_path):
    full, pal = tmp_path / "full.png", tmp_path / "pal.png"
    assert main(["show", str(packing_file), "--out", str(full), "--dpi", "80"]) == 0
    assert main(["show", str(packing_file), "--out", str(pal), "--dpi", "80", "--png-colors", "64"]) == 0
    with Image.open(pal) as im, Image.open(full) as ref:
        assert im.mode == "P" and im.size == ref.size
        assert len(im.getcolors()) <= 64
        # the same picture: mean absolute difference of a few grey levels at most
        diff = np.abs(np.asarray(im.convert("RGB"), float) - np.asarray(ref.convert("RGB"), float)).mean()
        assert diff < 3.0
    assert pal.stat().st_size < full.stat().st_size
    assert main(["show", str(packing_file), "--out", str(tmp_path / "x.pdf"), "--png-colors", "64"]) == 2
