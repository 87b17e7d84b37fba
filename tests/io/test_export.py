"""Export to extended XYZ, GSD and VTK, each read back by an independent reader (ASE, gsd, meshio)."""

import sys
from pathlib import Path

import ase.io
import gsd.hoomd
import meshio
import numpy as np
import pytest

from grainshear.errors import ParameterError
from grainshear.io import TYPES, export_packing, export_run, format_from_path

CASES = [(2, 7), (3, 4)]


def expected_particles(pk):
    """Positions (M, 3) and radii (M,) computed here from the Packing: grains, plate (x wrapped), floor."""
    plate = pk.plate_pos[None, :] + pk.plate_offsets
    pos = np.concatenate([pk.pos, plate, pk.floor_pos])
    pos[:, 0] = np.mod(pos[:, 0], pk.L)
    if pk.dim == 3:
        pos[:, 2] = np.mod(pos[:, 2], pk.L)
    pos3 = np.zeros((pos.shape[0], 3))
    pos3[:, : pk.dim] = pos
    radius = 0.5 * np.concatenate([pk.diam, np.ones(plate.shape[0] + pk.floor_pos.shape[0])])
    kinds = (
        ["small" if d < 1.1 else "large" for d in pk.diam]
        + ["plate"] * plate.shape[0]
        + ["floor"] * pk.floor_pos.shape[0]
    )
    return pos3, radius, np.array(kinds)


def plate_rows(pk):
    return slice(pk.N, pk.N + pk.plate_offsets.shape[0])


@pytest.mark.parametrize(("dim", "L"), CASES)
def test_extxyz_read_by_ase(small_packing, tmp_path, dim, L):
    pk = small_packing(dim, L, 1)
    pk.plate_pos[0] += 3 * L  # the same contacts, but plate particles beyond L must come out wrapped
    out = export_packing(pk, tmp_path / "p.xyz", "extxyz")
    atoms = ase.io.read(out, format="extxyz")
    pos, radius, kinds = expected_particles(pk)
    np.testing.assert_allclose(atoms.positions, pos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(atoms.arrays["radius"], radius, rtol=0, atol=0)
    names = np.array([TYPES[t - 1] for t in atoms.arrays["type"]])
    np.testing.assert_array_equal(names, kinds)
    assert list(atoms.pbc) == [True, False, dim == 3]
    assert atoms.cell.lengths()[0] == pytest.approx(L)
    np.testing.assert_array_equal(atoms.arrays["id"], np.arange(1, len(atoms) + 1))
    # force column: the grains push the plate up with p L^(d-1) in total (p = 1) at an MS packing at Sigma = 0
    F = atoms.arrays["force"]
    assert F.shape == (len(atoms), 3)
    np.testing.assert_allclose(F[plate_rows(pk)].sum(axis=0)[:2], [0.0, L ** (dim - 1)], atol=1e-5)
    assert np.abs(F[: pk.N]).max() < 1e-6  # net force on each grain below F_tol-scale at MS
    assert np.all(atoms.arrays["force_sum"][: pk.N][atoms.arrays["rattler"][: pk.N] == 0] > 0)


@pytest.mark.parametrize(("dim", "L"), CASES)
def test_gsd_read_by_gsd(small_packing, tmp_path, dim, L):
    pk = small_packing(dim, L, 1)
    out = export_packing(pk, tmp_path / "p.gsd", "gsd")
    pos, radius, kinds = expected_particles(pk)
    with gsd.hoomd.open(out, mode="r") as traj:
        assert len(traj) == 1
        f = traj[0]
    assert f.particles.N == pos.shape[0]
    assert f.configuration.dimensions == dim
    box = np.asarray(f.configuration.box)
    assert box[0] == pytest.approx(L) and (box[2] == 0.0 if dim == 2 else box[2] == pytest.approx(L))
    gpos = np.asarray(f.particles.position, dtype=float)
    # inside HOOMD's centred box, and back to our coordinates with the stored offset (float32 positions)
    half = 0.5 * box[:3]
    assert np.all(np.abs(gpos[:, :2]) <= half[:2] + 1e-5)
    if dim == 2:
        assert np.all(gpos[:, 2] == 0.0)
    np.testing.assert_allclose(gpos + f.log["grainshear/offset"], pos, rtol=0, atol=2e-5)
    np.testing.assert_allclose(np.asarray(f.particles.diameter, dtype=float), 2 * radius, rtol=1e-7)
    names = np.array([f.particles.types[t] for t in f.particles.typeid])
    np.testing.assert_array_equal(names, kinds)
    assert f.log["particles/net_force"].shape == (pos.shape[0], 3)


@pytest.mark.parametrize(("dim", "L"), CASES)
def test_vtk_read_by_meshio(small_packing, tmp_path, dim, L):
    pk = small_packing(dim, L, 1)
    out = export_packing(pk, tmp_path / "p.vtk", "vtk")
    m = meshio.read(out)
    pos, radius, kinds = expected_particles(pk)
    np.testing.assert_allclose(m.points, pos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.ravel(m.point_data["radius"]), radius, rtol=0, atol=0)
    np.testing.assert_array_equal(np.array(TYPES)[np.ravel(m.point_data["type"]).astype(int)], kinds)
    assert m.point_data["force"].shape == (pos.shape[0], 3)
    assert m.cells[0].type == "vertex" and len(m.cells[0].data) == pos.shape[0]


def test_export_from_a_file_and_suffix(small_packing, tmp_path):
    pk = small_packing(2, 7, 1)
    src = tmp_path / "p.npz"
    pk.to_npz(src)
    a = export_packing(src, tmp_path / "a.xyz", None)
    b = export_packing(pk, tmp_path / "b.extxyz", "extxyz")
    assert Path(a).read_text() == Path(b).read_text()
    assert format_from_path("x.GSD") == "gsd" and format_from_path("x.vtk") == "vtk"


def test_bad_input_writes_nothing(small_packing, tmp_path):
    pk = small_packing(2, 7, 1)
    with pytest.raises(ParameterError, match="fmt"):
        export_packing(pk, tmp_path / "p.xyz", "pdb")
    with pytest.raises(ParameterError, match="cannot tell"):
        export_packing(pk, tmp_path / "p.pdb", None)
    with pytest.raises(ParameterError, match="no such"):
        export_packing(tmp_path / "missing.npz", tmp_path / "p.xyz", "extxyz")
    junk = tmp_path / "junk.npz"
    junk.write_text("not a packing")
    with pytest.raises(ParameterError, match="not a grainshear packing"):
        export_packing(junk, tmp_path / "p.xyz", "extxyz")
    with pytest.raises(ParameterError, match="directory"):
        export_packing(pk, tmp_path / "nodir" / "p.xyz", "extxyz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.npz"]


def test_gsd_missing_is_a_clear_error(small_packing, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "gsd", None)
    monkeypatch.setitem(sys.modules, "gsd.hoomd", None)
    with pytest.raises(ParameterError, match="pip install gsd"):
        export_packing(small_packing(2, 7, 1), tmp_path / "p.gsd", "gsd")
    assert not list(tmp_path.iterdir())


def test_run_trajectories(small_packing, tmp_path):
    from grainshear.io import read_run, record_run
    from grainshear.params import ShearParams

    pk = small_packing(2, 7, 1)
    record_run(pk, ShearParams(dim=2, L=7, sigma=0.05), tmp_path / "r", every_strain=0.03)
    n = len(read_run(tmp_path / "r"))
    frames = ase.io.read(export_run(tmp_path / "r", tmp_path / "t.xyz"), index=":")
    assert len(frames) == n
    with gsd.hoomd.open(export_run(tmp_path / "r", tmp_path / "t.gsd"), mode="r") as traj:
        assert len(traj) == n
        assert traj[n - 1].configuration.step == read_run(tmp_path / "r").step[-1]
    with pytest.raises(ParameterError, match="one packing per file"):
        export_run(tmp_path / "r", tmp_path / "t.vtk")
