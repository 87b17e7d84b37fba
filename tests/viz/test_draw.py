"""Packing pictures: valid PNGs, force-line widths proportional to the forces, periodic images, rattlers, the
slab of a 3D packing, and the Fig. 6a/e tensors of one grain."""

import io

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from PIL import Image

from grainshear.errors import ParameterError
from grainshear.measure import find_contacts, find_rattlers, stress_tensor
from grainshear.measure.tensors import bulk_volume
from grainshear.viz import draw_packing, grain_tensors, paper_style
from grainshear.viz.packing import SHEAR_FORCE_WIDTH
from grainshear.viz.style import COLORS
from tests.conftest import make_packing

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def by_gid(fig, gid):
    return [a for ax in fig.axes for a in ax.get_children() if a.get_gid() == gid]


def png_bytes(fig, dpi=80):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def assert_real_png(data):
    assert data[:8] == PNG_MAGIC
    img = np.asarray(Image.open(io.BytesIO(data)).convert("L"), dtype=float)
    assert img.shape[0] > 50 and img.shape[1] > 50
    assert img.std() > 10  # not a blank canvas


def pts_per_D(fig, L):
    ax = fig.axes[0]
    return ax.get_position().width * fig.get_figwidth() * 72.0 / L


def test_2d_picture_is_a_png_with_every_element(small_packing):
    pk = small_packing(2, 7, 1)
    with paper_style():
        fig = draw_packing(pk)
        data = png_bytes(fig)
    assert_real_png(data)
    (grains,) = by_gid(fig, "grains")
    (walls,) = by_gid(fig, "walls")
    (forces,) = by_gid(fig, "forces")
    # every grain is drawn at least once, to scale (EllipseCollection widths are diameters in data units)
    assert set(grains.particle_index) == set(range(pk.N))
    assert len(walls.get_offsets()) >= pk.plate_offsets.shape[0] + pk.floor_pos.shape[0]
    c = find_contacts(pk)
    assert len(forces.get_segments()) >= c.grain.n + c.plate.n + c.floor.n


def test_small_and_large_grains_have_different_faces(small_packing):
    pk = small_packing(2, 7, 1)
    fig = draw_packing(pk, rattlers=False)
    (grains,) = by_gid(fig, "grains")
    faces = grains.get_facecolors()
    large = pk.diam[grains.particle_index] > 1.2
    assert large.any() and (~large).any()
    assert np.allclose(faces[large], to_rgba(COLORS["large"]))
    assert np.allclose(faces[~large], to_rgba(COLORS["small"]))


def test_force_line_widths_proportional_to_known_forces():
    # three grains in a row, no walls: overlaps 0.10 and 0.05 give F = K (D/r - 1) with K = 1000 (meta default)
    L = 10.0
    pos = [[2.0, 5.0], [2.9, 5.0], [3.85, 5.0]]
    pk = make_packing(pos, [1.0, 1.0, 1.0], L)
    F = 1000.0 * (np.array([1 / 0.9, 1 / 0.95]) - 1.0)
    fig = draw_packing(pk, force_width=0.1, load=False)
    (lc,) = by_gid(fig, "forces")
    lw = np.sort(np.asarray(lc.get_linewidths()))
    assert lw.shape == (2,)
    expected = np.sort(0.1 * F * pts_per_D(fig, L))
    np.testing.assert_allclose(lw, expected, rtol=1e-9)
    # and the segments join the centres
    seg = sorted(tuple(map(tuple, s.round(12))) for s in lc.get_segments())
    assert seg == [((2.0, 5.0), (2.9, 5.0)), ((2.9, 5.0), (3.85, 5.0))]


def test_force_line_widths_follow_every_contact_of_a_packing(small_packing):
    pk = small_packing(2, 7, 1)
    c = find_contacts(pk)
    mags = np.concatenate([np.linalg.norm(g.force, axis=1) for g in (c.grain, c.plate, c.floor)])
    fig = draw_packing(pk, images=False)  # without periodic copies: one line per contact
    (lc,) = by_gid(fig, "forces")
    lw = np.asarray(lc.get_linewidths())
    assert lw.size == mags.size
    ratio = np.sort(lw) / np.sort(mags)
    np.testing.assert_allclose(ratio, SHEAR_FORCE_WIDTH * pts_per_D(fig, pk.L), rtol=1e-9)


def test_periodic_images_of_grains_and_contacts_at_the_edges():
    L = 8.0
    # grain 0 crosses x = 0, grain 1 crosses x = L and touches grain 0 across the boundary; grain 2 is inside
    pos = [[0.3, 4.0], [L - 0.35, 4.0], [4.0, 4.0]]
    pk = make_packing(pos, [1.0, 1.0, 1.0], L)
    fig = draw_packing(pk, load=False)
    (grains,) = by_gid(fig, "grains")
    off = [tuple(np.round(o, 9)) for o in grains.get_offsets()]
    assert (0.3, 4.0) in off and (0.3 + L, 4.0) in off
    assert (L - 0.35, 4.0) in off and (-0.35, 4.0) in off
    assert off.count((4.0, 4.0)) == 1 and len(off) == 5
    (lc,) = by_gid(fig, "forces")
    xs = sorted(tuple(sorted(np.round(s[:, 0], 9))) for s in lc.get_segments())
    assert xs == [(-0.35, 0.3), (L - 0.35, L + 0.3)]
    # without images: each grain and each contact once
    fig = draw_packing(pk, load=False, images=False)
    (grains,) = by_gid(fig, "grains")
    assert len(grains.get_offsets()) == 3
    (lc,) = by_gid(fig, "forces")
    assert len(lc.get_segments()) == 1


def test_plate_particles_beyond_L_are_wrapped(small_packing):
    pk = small_packing(2, 7, 1)
    pk.plate_pos[0] += 3.0 * pk.L + 0.25  # a plate that has moved by more than L
    fig = draw_packing(pk, images=False)
    (walls,) = by_gid(fig, "walls")
    x = walls.get_offsets()[:, 0]
    assert np.all((x >= 0) & (x < pk.L))


def test_rattlers_are_drawn_hollow(small_packing):
    pk = small_packing(2, 7, 1)
    rat = find_rattlers(find_contacts(pk))
    assert rat.any()
    fig = draw_packing(pk)
    (grains,) = by_gid(fig, "grains")
    white = np.all(np.isclose(grains.get_facecolors(), to_rgba(COLORS["rattler"])), axis=1)
    np.testing.assert_array_equal(white, rat[grains.particle_index])
    fig = draw_packing(pk, rattlers=False)
    (grains,) = by_gid(fig, "grains")
    assert not np.all(np.isclose(grains.get_facecolors(), to_rgba(COLORS["rattler"])), axis=1).any()


def test_flat_floor_packing_is_drawn(small_packing):
    pk = small_packing(2, 7, 1, floor="flat_noslip")
    assert pk.floor_pos.shape[0] == 0
    assert_real_png(png_bytes(draw_packing(pk)))


def test_3d_slab_holds_the_grains_near_the_plane_and_projection_all(small_packing):
    pk = small_packing(3, 4, 1)
    z0, w = 2.0, 1.0
    fig = draw_packing(pk, slab_z=z0, slab_width=w)
    assert_real_png(png_bytes(fig))
    (grains,) = by_gid(fig, "grains")
    dz = pk.pos[:, 2] - z0
    dz -= pk.L * np.round(dz / pk.L)
    assert set(grains.particle_index) == set(np.flatnonzero(np.abs(dz) <= w / 2))
    assert 0 < len(set(grains.particle_index)) < pk.N
    fig = draw_packing(pk, view="projection")
    (grains,) = by_gid(fig, "grains")
    assert set(grains.particle_index) == set(range(pk.N))
    assert "projected" in fig.axes[0].get_title()


def test_grain_tensors_sum_to_the_packing_stress(small_packing):
    # each grain-grain contact enters the sums of both its grains: sum_i s_i = 2 V sigma (Eq. 8)
    pk = small_packing(2, 7, 1)
    c = find_contacts(pk)
    total = sum(grain_tensors(c, i, walls=False).stress for i in range(pk.N))
    np.testing.assert_allclose(total, 2.0 * bulk_volume(c) * stress_tensor(c), rtol=1e-10, atol=1e-9)
    T = grain_tensors(c, 0)
    n0 = int(((c.grain.i == 0) | (c.grain.j == 0)).sum() + (c.plate.i == 0).sum() + (c.floor.i == 0).sum())
    assert T.n_contacts == n0 and np.trace(T.fabric) == pytest.approx(n0)


def test_eigenvectors_of_a_grain_squeezed_along_x():
    # the middle grain is pressed hard from left and right and lightly from above: sigma_1 and R_1 along x
    L = 10.0
    pos = [[4.0, 5.0], [3.1, 5.0], [4.9, 5.0], [4.0, 5.98]]
    pk = make_packing(pos, [1.0] * 4, L)
    c = find_contacts(pk)
    T = grain_tensors(c, 0)
    w, v = np.linalg.eigh(T.stress)
    assert abs(v[0, -1]) == pytest.approx(1.0, abs=1e-9)  # major axis along x
    assert w[-1] > 0 and T.n_contacts == 3
    fig = draw_packing(pk, eigen="both", grain=0, zoom=2.0)
    assert len(by_gid(fig, "eigen-stress")) == 2 and len(by_gid(fig, "eigen-fabric")) == 2
    arrow = by_gid(fig, "eigen-stress")[0]  # sigma_1 first
    (a, b) = arrow._posA_posB
    assert abs(b[1] - a[1]) < 1e-9 and abs(b[0] - a[0]) > 0.5
    assert_real_png(png_bytes(fig))


def test_default_eigen_grain_is_central_and_not_a_rattler(small_packing):
    pk = small_packing(2, 7, 1)
    fig = draw_packing(pk, eigen="stress")
    text = [t.get_text() for t in fig.axes[0].texts if t.get_text().startswith("grain ")]
    (label,) = text
    gi = int(label.split()[1])
    assert not find_rattlers(find_contacts(pk))[gi]
    assert abs(pk.pos[gi, 0] - pk.L / 2) < 2.5


@pytest.mark.parametrize(
    "kw",
    [
        dict(eigen="strain"),
        dict(view="side"),
        dict(grain=10**6, eigen="stress"),
        dict(slab_width=0.0),
        dict(force_width=-1.0),
        dict(zoom=-2.0),
    ],
)
def test_bad_options_raise(small_packing, kw):
    with pytest.raises(ParameterError):
        draw_packing(small_packing(2, 7, 1), **kw)


def test_draw_into_given_axes(small_packing):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    axs = fig.subplots(1, 2)
    out = draw_packing(small_packing(2, 7, 1), ax=axs[1], legend=True)
    assert out is fig
    assert by_gid(fig, "grains") and not axs[0].collections


def test_riverbed_forces_scaled_to_their_mean_and_flat_floor_drawn(tmp_path):
    from grainshear.params import params_from_dict
    from grainshear.protocols import prepare_packing

    pk = prepare_packing(params_from_dict({"geometry": "riverbed", "L": 6, "sigma": 0.35}), 1).packing
    assert pk.plate_offsets.shape[0] == 0
    c = find_contacts(pk)
    fig = draw_packing(pk, images=False)
    (lc,) = by_gid(fig, "forces")
    lw = np.asarray(lc.get_linewidths())
    mags = np.concatenate([np.linalg.norm(g.force, axis=1) for g in (c.grain, c.plate, c.floor)])
    # forces in m g' grow with depth: the mean grain-grain force is drawn MEAN_FORCE_WIDTH wide
    from grainshear.viz.packing import MEAN_FORCE_WIDTH

    scale = MEAN_FORCE_WIDTH / np.linalg.norm(c.grain.force, axis=1).mean() * pts_per_D(fig, pk.L)
    np.testing.assert_allclose(np.sort(lw), np.sort(mags) * scale, rtol=1e-9)
    assert "\\Sigma'" in fig.axes[0].get_title()
    assert not by_gid(fig, "walls")  # a flat floor, no particles
    assert_real_png(png_bytes(fig))
