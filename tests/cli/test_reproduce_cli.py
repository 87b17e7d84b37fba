"""``grainshear reproduce``: bad input exits 2 before anything is written; the shipped studies are listed;
the execution options (bundles, checkpoints) reach the sweeps; the smoke scale end to end: every figure named by the report exists as a valid,
non-empty PNG and PDF, and the table has every published number."""

import os
import re
import subprocess
import sys

import pytest
from PIL import Image

from grainshear.cli import main
from grainshear.study import GEOMETRIES, paper_values
from grainshear.study.scales import SCALES, load_study

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PNG = b"\x89PNG\r\n\x1a\n"


def published_keys():
    keys = []
    for sec, body in paper_values().items():
        for k, v in body.items():
            keys += (
                [f"{sec}.{k}.{s}" for s in v] if isinstance(v, dict) and "value" not in v else [f"{sec}.{k}"]
            )
    return keys


@pytest.mark.parametrize(
    "args",
    [
        ["--scale", "huge"],
        ["--scale", "smoke", "--workers", "0"],
        ["--scale", "smoke", "--workers", "-3"],
        ["--scale", "smoke", "--workers", "two"],
        ["--scale", "smoke", "--workers", "1", "--scheduler", "tcp://127.0.0.1:1"],
        ["--scale", "smoke", "--geometry", "shear4d"],
        ["--scale"],
        ["--workers", "2"],
        ["--scale", "smoke", "--checkpoint-every", "0"],
        ["--scale", "smoke", "--bundle-seconds", "-5"],
        ["--scale", "smoke", "--retries", "-1"],
        ["--scale", "smoke", "--handback-margin", "-1"],
        ["--scale", "smoke", "--slurm-jobs", "2"],
        ["--scale", "smoke", "--slurm-option", "walltime=01:00:00"],
        ["--scale", "smoke", "--slurm", "--slurm-option", "colour=blue"],
        ["--scale", "smoke", "--slurm", "--slurm-jobs", "0"],
        ["--scale", "smoke", "--slurm", "--workers", "2"],
    ],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, args):
    out = tmp_path / "out"
    try:
        rc = main(["reproduce", *args, "--out", str(out)])
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    assert rc == 2
    assert "error" in capsys.readouterr().err
    assert not out.exists() and os.listdir(tmp_path) == []


def test_out_is_a_file_or_missing(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["reproduce", "--scale", "smoke", "--out", str(f)]) == 2
    assert "not a directory" in capsys.readouterr().err
    assert f.read_text() == "x"
    assert main(["reproduce", "--scale", "smoke"]) == 2
    assert "--out" in capsys.readouterr().err


def test_bad_scale_as_a_process(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "grainshear.cli", "reproduce", "--scale", "huge", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert r.returncode == 2 and "huge" in r.stderr and "smoke" in r.stderr
    assert not out.exists()


def test_show_studies(capsys):
    assert main(["reproduce", "--scale", "paper", "--show-studies"]) == 0
    paths = capsys.readouterr().out.split()
    assert [os.path.basename(p) for p in paths] == [f"{g}-paper.toml" for g in GEOMETRIES]
    assert all(os.path.isfile(p) for p in paths)


def test_show_every_study_and_scale_required(tmp_path, capsys):
    assert main(["reproduce", "--show-studies"]) == 0
    paths = capsys.readouterr().out.split()
    assert len(paths) == 3 * len(SCALES) and all(os.path.isfile(p) for p in paths)
    assert main(["reproduce", "--out", str(tmp_path / "o")]) == 2
    assert "--scale is required" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_help_names_the_scales(capsys):
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    out = capsys.readouterr().out
    assert "smoke" in out and "small" in out and "paper" in out and "--scheduler" in out


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_bundles_and_checkpoints_reach_the_sweeps(tmp_path, capsys):
    # the riverbed's smoke study (short runs) in bundles of about 5 core-seconds, with checkpoints every 0.01 s (written, then removed)
    n = load_study("smoke", "riverbed").n_runs
    out = tmp_path / "out"
    argv = ["reproduce", "--scale", "smoke", "--geometry", "riverbed", "--out", str(out), "--workers", "1"]
    rc = main([*argv, "--bundle-seconds", "5", "--checkpoint-every", "0.01"])
    err = capsys.readouterr().err
    assert rc == 0, err
    bundles = re.search(rf"sweep riverbed: {n} done .* {n} run now in (\d+) bundles", err)
    assert bundles, err
    assert 1 <= int(bundles.group(1)) < n  # many runs a task
    md = (out / "report" / "report.md").read_text()
    command = next(line for line in md.splitlines() if "grainshear reproduce" in line)
    assert (
        "--bundle-seconds 5" in command and "--checkpoint-every 0.01" in command
    )  # stated in the provenance
    assert (out / "sweeps" / "riverbed" / "checkpoints").is_dir()
    assert (
        os.listdir(out / "sweeps" / "riverbed" / "checkpoints") == []
    )  # each removed once its rows were stored


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_smoke_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo-out"
    # the budget (5 minutes on 2 cores, compile included) is held by the smoke design, checked in
    # tests/report/test_studies.py; the timeout only stops a hung run
    rc = main(["reproduce", "--scale", "smoke", "--out", str(out), "--workers", "2", "--quiet"])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    rep = out / "report"
    html = (rep / "index.html").read_text()
    md = (rep / "report.md").read_text()
    assert str(rep / "index.html") in printed

    # every figure the page shows or links exists, is a valid non-empty image, and the other page names it
    srcs = re.findall(r'<img src="([^"]+)"', html)
    links = re.findall(r'<a href="(figures/[^"]+)"', html)
    assert len(srcs) >= 15 and set(srcs) <= set(links)
    for f in links:
        assert f in md, f
        path = rep / f
        assert path.stat().st_size > 1000, f
        if f.endswith(".png"):
            assert path.read_bytes()[:8] == PNG
            with Image.open(path) as im:
                im.verify()
            with Image.open(path) as im:
                assert im.size[0] >= 300 and im.size[1] >= 200
        else:
            assert f.endswith(".pdf") and path.read_bytes()[:5] == b"%PDF-"
    # every file in figures/ is named by the page, and each figure comes as PNG and PDF
    on_disk = sorted(f"figures/{n}" for n in os.listdir(rep / "figures"))
    assert on_disk == sorted(set(links))
    stems = {f.rsplit(".", 1)[0] for f in links}
    assert {f"{s}.png" for s in stems} | {f"{s}.pdf" for s in stems} == set(links)
    for name in ("fig2a", "fig2c", "fig3a", "fig4a", "fig5", "fig6"):  # drawn whatever the fits do
        assert f"figures/{name}.png" in srcs, name
    # a figure that could not be drawn is named with the reason
    blocks = html.split('<figure id="')[1:]
    assert len(blocks) >= 20
    for block in blocks:
        name, body = block.split('"', 1)[0], block.split("</figure>", 1)[0]
        assert f'src="figures/{name}.png"' in body or "Not drawn</strong>: " in body, name
    # nothing names the machine's file system: the study directory is DIR
    assert str(tmp_path) not in html and str(tmp_path) not in md
    assert "--out DIR" in md

    # the table has every published number, with a verdict
    for key in published_keys():
        assert key in html and key in md, key
    assert "Smoke scale" in md and "core-hours" in md and "grainshear reproduce --scale smoke" in md
    assert "complete: every run finished" in md

    # the study files used, and the sweeps (resumable directories)
    for g in GEOMETRIES:
        assert (out / "studies" / f"{g}.toml").is_file()
        assert (out / "sweeps" / g / "sweep.sqlite").is_file()
