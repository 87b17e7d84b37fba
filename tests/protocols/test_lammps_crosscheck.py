"""Reproduce LAMMPS's gamma_ms and step counts on its own Sigma = 0 packings (tests/data/README.md).

The runs are short and not chaotic, so an engine implementing the same model, integrator and stopping rule
agrees to round-off amplified by the run: the reference asks for 1e-9 relative, and the step counts exactly
(the CSV prints gamma to 12 significant digits, so 1e-9 is far above its rounding).
"""

import csv
import os

import pytest

from grainshear.model.state import Packing
from grainshear.params import ShearParams
from grainshear.protocols import shear_to_ms
from tests.conftest import DATA

REF = os.path.join(DATA, "lammps-crosscheck")
with open(os.path.join(REF, "gamma_ms.csv"), newline="") as _fh:
    ROWS = list(csv.DictReader(_fh))


@pytest.mark.parametrize(
    "row",
    # the 3D run takes a few times all the 2D ones together: the slow tier
    [pytest.param(r, marks=pytest.mark.slow) if r["packing"].startswith("3d") else r for r in ROWS],
    ids=[f"{r['packing']}-{r['sigma']}" for r in ROWS],
)
def test_gamma_ms_matches_lammps(row):
    packing = Packing.from_npz(os.path.join(REF, row["packing"] + ".npz"))
    params = ShearParams(dim=packing.dim, L=int(packing.L), sigma=float(row["sigma"]))
    res = shear_to_ms(packing, params)
    assert res.status == "ms"
    assert res.gamma_ms == pytest.approx(float(row["gamma_ms"]), rel=1e-9)
    assert res.steps == int(row["steps"])


def test_spec_literal_plate_rule_stops_earlier():
    """The spec words the plate's MS test per plate particle; LAMMPS (and our default) test the total.
    The per-particle rule is looser by L^(d-1), so it stops earlier at a slightly different strain."""
    row = ROWS[3]  # 2d_L10_seed1, Sigma = 0.05
    packing = Packing.from_npz(os.path.join(REF, row["packing"] + ".npz"))
    params = ShearParams(dim=2, L=10, sigma=float(row["sigma"]), plate_check="per_particle")
    res = shear_to_ms(packing, params)
    assert res.steps < int(row["steps"])
    assert res.gamma_ms == pytest.approx(float(row["gamma_ms"]), rel=1e-5)
