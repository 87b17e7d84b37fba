"""The shipped study files (package data) of every geometry and scale, and the checks of reproduce()'s
input."""

import functools
import os

import pytest

from grainshear import reproduce as R
from grainshear import study as S
from grainshear.analysis.selection import DEFAULT_MIN_RUNS
from grainshear.errors import ParameterError
from grainshear.reproduce import check_out, check_workers, reproduce
from grainshear.study import (
    GEOMETRIES,
    PAPER_SECTIONS,
    SCALES,
    check_geometries,
    paper_values,
    paper_values_path,
    study_path,
)

#: the paper studies name ~30000 runs each, whose parameters are all built and checked on loading: once
load_study = functools.lru_cache(maxsize=None)(S.load_study)

KIND = {"shear3d": ("shear", 3), "shear2d": ("shear", 2), "riverbed": ("riverbed", 2)}


@pytest.mark.parametrize("scale", SCALES)
def test_every_scale_has_a_report_note(scale):
    """The report opens with a note on its scale: every scale reproduce takes has one (a medium study once
    ran its sweeps to the end and then failed to write its report for want of it)."""
    from grainshear.report.context import SCALE_NOTES

    assert scale in SCALE_NOTES and len(SCALE_NOTES[scale]) > 40


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_every_study_ships_and_loads(scale, geometry):
    path = study_path(scale, geometry)
    assert os.path.isfile(path) and path.endswith(f"{geometry}-{scale}.toml")
    spec = load_study(scale, geometry)
    assert (spec.geometry, spec.dim) == KIND[geometry]
    assert spec.name == f"{geometry}-{scale}"
    assert str(spec.n_runs) in spec.description  # the description states the number of runs
    assert len(spec.L) >= 2 and len(spec.sigma) >= 5


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_paper_scale_is_the_papers_design(geometry):
    spec = load_study("paper", geometry)
    sec = paper_values()[PAPER_SECTIONS[geometry]]
    assert [min(spec.L), max(spec.L)] == sec["L"]
    assert spec.runs == paper_values()["simple_shear_3d"]["runs_per_point"] == 200
    sc = sec["sigma_c"]["value"]
    X = [(s - sc) / sc for s in spec.sigma]
    assert min(X) < -0.5 and max(X) > 0.5  # |Sigma - Sigma_c|/Sigma_c beyond 0.5 on both sides
    assert sum(abs(x) < 0.3 for x in X) >= 8  # dense near Sigma_c, where the fit windows are


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_scales_grow(geometry):
    n = [load_study(s, geometry).n_runs for s in SCALES]
    assert n[0] < n[1] < n[2]
    assert max(load_study("smoke", geometry).L) <= max(load_study("small", geometry).L)


def test_smoke_is_small_enough_for_ci():
    # make demo's budget (about 6 minutes of sweeps on 2 cores) holds for these sizes: engine costs per run of
    # ~0.05-0.7 s; every point has the 8 runs it needs to enter the fit
    assert sum(load_study("smoke", g).n_runs for g in GEOMETRIES) <= 780
    assert min(load_study("smoke", g).runs for g in GEOMETRIES) >= DEFAULT_MIN_RUNS
    assert max(load_study("smoke", "shear2d").L) <= 8 and max(load_study("smoke", "shear3d").L) <= 4
    assert max(load_study("smoke", "riverbed").L) <= 10


def test_smoke_sigma_grids_hold_a_window_anywhere():
    # any Sigma_c inside the grid has >= 14 points within X < 1 (the widest window tried): 7 parameters
    for g in GEOMETRIES:
        spec = load_study("smoke", g)
        s = sorted(spec.sigma)
        for sc in s[1:-1]:
            assert sum(abs(x - sc) < sc for x in s) * len(spec.L) >= 14, (g, sc)


def test_paper_values_ship():
    assert os.path.isfile(paper_values_path())
    pv = paper_values()
    assert set(PAPER_SECTIONS.values()) <= set(pv)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: study_path("huge", "shear2d"), "scale"),
        (lambda: study_path("smoke", "shear4d"), "geometry"),
        (lambda: check_geometries([]), "at least one"),
        (lambda: check_workers(0), "workers"),
        (lambda: check_workers(-2), "workers"),
        (lambda: check_workers(True), "workers"),
        (lambda: check_workers(1.5), "workers"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


def test_check_geometries_orders_like_the_paper():
    assert check_geometries(["riverbed", "shear3d"]) == ("shear3d", "riverbed")
    assert check_workers(None) is None and check_workers(3) == 3


def test_reproduce_refuses_before_writing(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ParameterError, match="not a directory"):
        check_out(f)
    out = tmp_path / "out"
    for kw in ({"workers": 0}, {"workers": 2, "scheduler": "tcp://127.0.0.1:1"}, {"geometries": ["x"]}):
        with pytest.raises(ParameterError):
            reproduce("smoke", out, **kw)
    with pytest.raises(ParameterError, match="scale"):
        reproduce("huge", out)
    assert not out.exists()


def test_source_revision_is_stated():
    rev = R.source_revision()
    assert isinstance(rev, str) and rev
    assert rev == "not a git checkout" or len(rev.split()[0]) == 12


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_fast_studies_add_the_fast_settings(geometry):
    """reproduce --fast: every point of the study gets fast_settings, the rest of the study is unchanged, and
    the text recorded is the study as run."""
    import tomllib

    from grainshear.params import fast_settings

    plain, fast = load_study("smoke", geometry), load_study("smoke", geometry, True)
    assert (fast.L, fast.sigma, fast.runs, fast.name) == (plain.L, plain.sigma, plain.runs, plain.name)
    want = fast_settings(*KIND[geometry])
    assert tomllib.loads(fast.text)["params"] == {**want, **plain.params}
    for sp in fast.statepoints()[:5]:
        assert all(sp.params[k] == v for k, v in want.items())
    assert not {p.task_id for p in plain.statepoints()} & {p.task_id for p in fast.statepoints()}
