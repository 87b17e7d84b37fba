"""``grainshear measure``: JSON output on a good packing, exit 2 on a missing, broken or inconsistent file."""

import json
import math
import os

import numpy as np

from grainshear.cli import main
from grainshear.measure import COLUMNS, measure_packing
from grainshear.model.state import Packing
from tests.conftest import DATA

GOOD = os.path.join(DATA, "lammps-crosscheck", "2d_L7_seed1.npz")


def test_json_output_matches_measure_packing(capsys):
    assert main(["measure", GOOD, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert tuple(d) == COLUMNS
    ref = measure_packing(Packing.from_npz(GOOD))
    for k, v in ref.items():
        if math.isnan(v):
            assert d[k] is None, k  # 2D has no z components: JSON null, not the invalid NaN token
        else:
            assert d[k] == v, k  # JSON round-trips floats exactly


def test_text_output_has_one_line_per_column(capsys):
    assert main(["measure", GOOD]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split("=")[0].strip() for ln in lines] == list(COLUMNS)


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["measure", str(tmp_path / "nope.npz"), "--json"]) == 2
    captured = capsys.readouterr()
    assert "no such packing file" in captured.err and captured.out == ""


def test_not_an_npz_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a zip archive")
    assert main(["measure", str(bad)]) == 2
    assert "is not a grainshear packing" in capsys.readouterr().err


def test_npz_missing_arrays_exits_2(tmp_path, capsys):
    bad = tmp_path / "partial.npz"
    np.savez(bad, pos=np.zeros((3, 2)))
    assert main(["measure", str(bad)]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_packing_with_an_unknown_force_law_exits_2(tmp_path, capsys):
    p = Packing.from_npz(GOOD)
    p.meta = {"kappa": 1000.0, "force_law": "hertz"}
    path = tmp_path / "hertz.npz"
    p.to_npz(path)
    assert main(["measure", str(path)]) == 2
    assert "force_law" in capsys.readouterr().err


def test_min_force(capsys):
    """--min-force drops the contacts carrying less; a negative value exits 2."""
    assert main(["measure", GOOD, "--json", "--min-force", "0.05"]) == 0
    d = json.loads(capsys.readouterr().out)
    ref = measure_packing(Packing.from_npz(GOOD))
    assert d["n_contacts"] < ref["n_contacts"]
    assert d == {
        k: (None if isinstance(v, float) and math.isnan(v) else v)
        for k, v in measure_packing(Packing.from_npz(GOOD), min_force=0.05).items()
    }
    assert main(["measure", GOOD, "--min-force", "-1"]) == 2
    assert "min-force" in capsys.readouterr().err
