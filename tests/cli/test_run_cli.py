"""``grainshear run``: JSON output, packing files, --from, --prepare-only, exit 2 and nothing written on bad input."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from grainshear.cli import main
from grainshear.model.state import Packing


def test_run_writes_packings_and_json(tmp_path, capsys):
    out = tmp_path / "x"
    rc = main(
        ["run", "--dim", "2", "--L", "6", "--sigma", "0.12", "--seed", "3", "--out", str(out), "--json"]
    )
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    for key in (
        "gamma_ms",
        "censored",
        "steps",
        "wall_seconds",
        "plate_initial",
        "plate_final",
        "phi_ms",
        "params",
    ):
        assert key in d
    for key in (
        "kappa",
        "Gamma",
        "dt_factor",
        "F_tol",
        "n_check",
        "strain_cap",
        "floor",
        "damping",
        "force_law",
        "phi0",
        "max_steps_prepare",
        "max_steps_shear",
    ):
        assert key in d["params"]
    ini = Packing.from_npz(out / "initial.npz")
    fin = Packing.from_npz(out / "final.npz")
    assert ini.N == 36 and fin.plate_pos[0] != ini.plate_pos[0]
    assert np.all((fin.pos[:, 0] >= 0) & (fin.pos[:, 0] < 6))  # x wrapped into [0, L)
    assert d["gamma_ms"] == pytest.approx(
        (fin.plate_pos[0] - ini.plate_pos[0]) / (0.5 * (fin.plate_pos[1] + ini.plate_pos[1])), rel=1e-12
    )
    # --from shears the saved packing again: same result bit for bit
    rc = main(["run", "--from", str(out / "initial.npz"), "--sigma", "0.12", "--json"])
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["gamma_ms"] == d["gamma_ms"]


def test_prepare_only(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["run", "--L", "5", "--seed", "1", "--prepare-only", "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["prepare_converged"] and "gamma_ms" not in d
    assert sorted(os.listdir(out)) == ["initial.npz", "result.json"]


def test_npz_round_trip_bit_for_bit(tmp_path, small_packing):
    p = small_packing(2, 7, 1)
    p.to_npz(tmp_path / "a.npz")
    q = Packing.from_npz(tmp_path / "a.npz")
    assert p.equals(q)
    with np.load(tmp_path / "a.npz", allow_pickle=False) as f:  # the layout other tools read
        for k in (
            "pos",
            "vel",
            "diam",
            "mass",
            "box",
            "plate_pos",
            "plate_vel",
            "plate_offsets",
            "floor_pos",
            "meta",
        ):
            assert k in f.files
        assert json.loads(str(f["meta"]))["geometry"] == "shear"


@pytest.mark.parametrize(
    ("argv", "word"),
    [
        (["--L", "1"], "L"),
        (["--L", "-3"], "L"),
        (["--sigma", "-0.1"], "sigma"),
        (["--sigma", "nan"], "sigma"),
        (["--kappa", "0"], "kappa"),
        (["--dim", "4"], "dim"),
        (["--floor", "ice"], "floor"),
        (["--geometry", "couette"], "geometry"),
        (["--L", "2.5"], "L"),
        (["--from", "/nonexistent.npz"], "from"),
        (["--seed", "-1"], "seed"),
        (["--finish", "minimise"], "finish"),
        (["--fire-switch", "0"], "fire_switch"),
        (["--fast", "--geometry", "couette"], "geometry"),
    ],
)
def test_bad_input_exit_2_and_nothing_written(tmp_path, capsys, argv, word):
    out = tmp_path / "never"
    assert exit_code(["run", *argv, "--out", str(out)]) == 2
    assert word in capsys.readouterr().err
    assert not out.exists()


def exit_code(argv):
    """main's return value, or the status of argparse's own SystemExit (a non-integer --L)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_cli_subprocess_exit_status(tmp_path):
    out = tmp_path / "never"
    r = subprocess.run(
        [sys.executable, "-m", "grainshear.cli", "run", "--sigma", "-1", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "sigma" in r.stderr and not out.exists()


def test_run_records_frames_and_log(tmp_path, capsys):
    out = tmp_path / "rec"
    assert (
        main(
            [
                "run",
                "--L",
                "6",
                "--sigma",
                "0.1",
                "--seed",
                "2",
                "--out",
                str(out),
                "--frames-every-steps",
                "1000",
                "--json",
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    frames = sorted(os.listdir(out / "frames"))
    # a frame at the start and one every 1000 steps (the last one at the final state)
    assert len(frames) >= d["steps"] // 1000
    assert (out / "log.csv").read_text().count("\n") >= 2
    # recording does not change the run
    assert main(["run", "--from", str(out / "initial.npz"), "--sigma", "0.1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["gamma_ms"] == d["gamma_ms"]


@pytest.mark.slow
def test_run_fast(tmp_path, capsys):
    """--fast: the fast settings are the run's parameters; an explicit flag still wins."""
    assert (
        main(["run", "--L", "5", "--sigma", "0.12", "--fast", "--dt-factor", "0.3", "--json", "--quiet"]) == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "ms"
    assert (
        d["params"]["finish"] == "fire"
        and d["params"]["prepare_finish"] == "damped"  # the spec's preparation under the fast drive
        and d["params"]["prepare_dt_factor"] == 0.1
        and d["params"]["placement"] == "rsa"
        and d["params"]["dt_factor"] == 0.3
    )
