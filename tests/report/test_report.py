"""The report built from analysed synthetic studies: both pages, every figure as a valid PNG and PDF named
by the pages, every published number in the table, partial and failed studies said plainly."""

import os
import re
from pathlib import Path

import pytest
from PIL import Image

from grainshear.report import build_report
from grainshear.report.comparison import format_value
from grainshear.report.figures import pick_sigmas
from grainshear.study import analyse_table, paper_values

from .conftest import make_spec, make_table
from .test_comparison import leaves

PNG = b"\x89PNG\r\n\x1a\n"


#: every figure and page of a report drawn (a minute or more): the slow tier
pytestmark = pytest.mark.slow


def check_image(path):
    """A valid, non-empty PNG or PDF."""
    assert os.path.getsize(path) > 1000, path
    with open(path, "rb") as fh:
        head = fh.read(8)
    if path.endswith(".png"):
        assert head == PNG
        with Image.open(path) as im:
            im.verify()
        with Image.open(path) as im:
            assert im.size[0] >= 300 and im.size[1] >= 200
    else:
        assert head[:5] == b"%PDF-"
        with open(path, "rb") as fh:
            assert b"%%EOF" in fh.read()[-64:]


def build(analyses, tmp_path, **kw):
    return build_report(
        analyses,
        tmp_path / "report",
        scale=kw.pop("scale", "smoke"),
        command="grainshear reproduce --scale smoke --out x",
        version="9.9.9",
        paper=paper_values(),
        **kw,
    )


def test_every_figure_drawn_and_named_by_both_pages(report):
    html = Path(report.index_html).read_text(encoding="utf-8")
    md = Path(report.report_md).read_text(encoding="utf-8")
    drawn = [e for e in report.figures if not e.skipped]
    assert not [e.name for e in report.figures if e.skipped]
    names = {e.name for e in drawn}
    for ref in (
        "fig2a",
        "fig2b",
        "fig2c",
        "fig2d",
        "fig3a",
        "fig3b",
        "fig4a",
        "fig4b",
        "fig5",
        "fig6",
        "fig7a",
        "fig7b",
        "fig8",
        "fig9",
        "fig10",
    ):
        assert ref in names, ref
    for e in drawn:
        assert [f.rsplit(".", 1)[1] for f in e.files] == ["png", "pdf"]
        for f in e.files:
            assert f in html and f in md, f
            check_image(os.path.join(report.report_dir, f))
    # every figure file on disk is named by the pages (nothing drawn and left unmentioned)
    on_disk = sorted(os.listdir(os.path.join(report.report_dir, "figures")))
    assert on_disk == sorted(f.split("/", 1)[1] for e in drawn for f in e.files)
    srcs = re.findall(r'<img src="([^"]+)"', html)
    assert set(srcs) == {e.files[0] for e in drawn}
    # the grid shows each figure once; the first screen shows the two that carry each geometry's result
    grid = html.split('<h2 id="figures">', 1)[1]
    assert sorted(re.findall(r'<img src="([^"]+)"', grid)) == sorted(e.files[0] for e in drawn)
    first = html.split('<h2 id="figures">', 1)[0]
    assert re.findall(r'<img src="figures/([^".]+)\.png"', first) == [
        "fig2c",
        "fig2d",
        "fig3a",
        "fig3b",
        "fig4a",
        "fig4b",
    ]


def test_table_has_every_published_number(report):
    html = Path(report.index_html).read_text(encoding="utf-8")
    md = Path(report.report_md).read_text(encoding="utf-8")
    paper = paper_values()
    for sec, key in leaves(paper):
        assert f"{sec}.{key}" in html and f"{sec}.{key}" in md, (sec, key)
    assert len(report.comparison) >= len(leaves(paper))
    assert os.path.exists(os.path.join(report.report_dir, "tables", "comparison.csv"))


def test_provenance_and_costs(report, analyses):
    md = Path(report.report_md).read_text(encoding="utf-8")
    assert "`grainshear reproduce --scale smoke --out DIR`" in md and "9.9.9" in md
    assert "Smoke scale" in md and "complete: every run finished" in md
    n = sum(a.counts["named"] for a in analyses.values())
    assert f"{n} named" in md
    core = sum(a.run_core_seconds + a.prep_core_seconds for a in analyses.values()) / 3600
    assert f"{core:.3g} core-hours" in md
    assert "censored" in md.lower()
    # the fitted exponents are in the collapse captions
    f = analyses["shear3d"].fit
    cap = next(e.caption for e in report.figures if e.name == "fig2d")
    # (as the caption writes it: rounded to its error)
    assert f"ν = {format_value(f.nu, f.nu_err)}" in cap


def test_tables_written(report, analyses):
    tables = sorted(os.listdir(os.path.join(report.report_dir, "tables")))
    for g in analyses:
        assert f"points_{g}.csv" in tables and f"windows_{g}.csv" in tables and f"fit_{g}.json" in tables


def test_partial_failed_and_unfittable_studies_said_plainly(tmp_path):
    spec = make_spec(dim=2, L=(5, 7), sigma=(0.05, 0.1), runs=6)
    table = make_table(spec, pending=3, failed=2, negative=1)
    a = analyse_table(spec, table, "shear2d", n_bootstrap=0)
    assert a.counts["pending"] == 3 and a.counts["failed"] == 2 and a.counts["negative"] == 1
    assert a.fit is None and "points" in a.fit_error
    rep = build({"shear2d": a}, tmp_path)
    md = Path(rep.report_md).read_text(encoding="utf-8")
    html = Path(rep.index_html).read_text(encoding="utf-8")
    assert "This report is partial" in md and "PARTIAL" in md and "partial" in html
    assert "No critical fit" in md and "SimulationError: overlap" in md
    assert "γ_ms < 0" in md
    skipped = [e for e in rep.figures if e.skipped]
    assert skipped and all(f"**Not drawn**: {e.skipped}" in md for e in skipped)
    # the 3D and riverbed rows exist and say the geometry was not run
    assert md.count("geometry not run in this study") >= 6


def test_report_replaces_the_old_one_whole(analyses, tmp_path):
    old = tmp_path / "report"
    old.mkdir()
    (old / "stale.txt").write_text("old")
    rep = build({"shear2d": analyses["shear2d"]}, tmp_path)
    assert not (old / "stale.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no temporary directories left
    assert os.path.exists(rep.index_html)


def test_report_failure_leaves_the_old_report(analyses, tmp_path, monkeypatch):
    rep_dir = tmp_path / "report"
    rep_dir.mkdir()
    (rep_dir / "index.html").write_text("old")
    import grainshear.report as R

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(R, "render_html", boom)
    with pytest.raises(RuntimeError):
        build({"shear2d": analyses["shear2d"]}, tmp_path)
    assert (rep_dir / "index.html").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_wider_window_fallback_is_flagged(tmp_path):
    # a Sigma grid on which the paper's windows hold fewer than 14 points but X_max = 1 holds enough
    spec = make_spec(dim=2, L=(5, 7, 10, 14), sigma=(0.04, 0.055, 0.075, 0.1, 0.135, 0.18), runs=30)
    a = analyse_table(spec, make_table(spec), "shear2d", n_bootstrap=0)
    assert a.fit is not None, a.fit_error
    # the wider scan is the analysis's own (one answer with grainshear fit), said in the fit's fallback
    assert a.fit.X_max > 0.3 and "wider X_max" in a.fit.fallback and not a.fit.reliable
    rep = build({"shear2d": a}, tmp_path)
    md = Path(rep.report_md).read_text(encoding="utf-8")
    assert "Outside the paper's method" in md and "from wider windows than the paper's" in md
    assert "WIDER" not in md and "BOUND" not in md


def test_pick_sigmas():
    assert pick_sigmas([0.05, 0.08, 0.1, 0.12, 0.14, 0.2], 0.11) == (0.08, 0.14)
    assert pick_sigmas([0.12, 0.2], 0.11) == (None, 0.12)
