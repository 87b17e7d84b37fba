"""The report a physicist reads in one minute: the verdict per geometry first, then figures, comparison, fit
details and provenance, in the same order on both pages; the 95 % intervals and the consistency verdict
shown when the analysis gives them and "not computed" when it does not; warnings grouped by kind, never
shouted; no path of the machine's file system."""

import dataclasses
import html as htmllib
import re
from pathlib import Path

import numpy as np
import pytest

from grainshear.report import build_report
from grainshear.report.comparison import format_value
from grainshear.study import paper_values

pytestmark = pytest.mark.slow  # builds a whole report (every figure) of three synthetic studies

HTML_SECTIONS = (
    '<section id="verdict">',
    '<h2 id="figures">',
    '<h2 id="comparison">',
    '<h2 id="fits">',
    '<h3 id="warnings">',
    '<h2 id="studies">',
    '<h2 id="provenance">',
)
MD_SECTIONS = (
    "## Does this study reproduce the paper?",
    "## Figures",
    "## Published numbers beside",
    "## Fit details",
    "### Fit warnings",
    "## Studies",
    "## Provenance",
)


class WithIntervals:
    """A fit result as the analysis will give it with intervals: the FitResult's attributes plus
    sigma_c_ci95, nu_ci95, beta_over_nu_ci95 and points_excluded."""

    def __init__(self, fit, excluded):
        self._fit = fit
        self.points_excluded = excluded
        for name in ("sigma_c", "nu", "beta_over_nu"):
            v, e = getattr(fit, name), getattr(fit, f"{name}_err")
            setattr(self, f"{name}_ci95", [v - 1.96 * e, v + 1.96 * e])

    def __getattr__(self, name):
        return getattr(self._fit, name)


def build(analyses, out, **kw):
    return build_report(
        analyses,
        out / "report",
        scale="smoke",
        command=f"grainshear reproduce --scale smoke --out {out}",
        version="9.9.9",
        paper=paper_values(),
        **kw,
    )


def pages(rep):
    return Path(rep.index_html).read_text(encoding="utf-8"), Path(rep.report_md).read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def plain(report):
    """The shared report's two pages (three synthetic studies, a planner's line for 2D shear only)."""
    return pages(report)


def test_sections_in_the_order_a_reader_digs_on_both_pages(plain):
    html, md = plain
    pos = [html.index(s) for s in HTML_SECTIONS]
    assert pos == sorted(pos)
    pos = [md.index(s) for s in MD_SECTIONS]
    assert pos == sorted(pos)


def test_first_screen_has_each_geometry_beside_the_paper(plain, analyses):
    html, md = plain
    first = html.split('<h2 id="figures">', 1)[0]
    md_first = md.split("## Figures", 1)[0]
    for title in ("3D simple shear", "2D simple shear", "2D riverbed"):
        assert title in first and title in md_first
    assert first.count("<th>Σ_c</th>") == 2 and first.count("<th>Σ&#39;_c</th>") == 1
    for a in analyses.values():
        f = a.fit
        for page in (first, md_first):
            for name in ("sigma_c", "nu", "beta_over_nu"):
                assert format_value(getattr(f, name), getattr(f, f"{name}_err")) in page
    # the paper's numbers are there (3D: Sigma_c = 0.109 +- 0.005)
    assert "0.1090 ± 0.0050" in first and "0.1090 ± 0.0050" in md_first
    # cost, and the planner's line: given for 2D shear, said plainly not computed for the others
    n = analyses["shear2d"].counts["named"]
    assert f"{n} runs" in first and "core-hours" in first
    assert first.count("What more data would buy: not computed") == 2
    assert md_first.count("What more data would buy: not computed") == 2
    assert (
        "What more data would buy: twice the runs at L = 14 halve sd(ν)" in first
        and "halve sd(ν)" in md_first
    )
    # the fits are real FitResults: their 95 % intervals are on the first screen, on both pages
    from grainshear.report.headline import fit_interval, format_interval

    for a in analyses.values():
        for name in ("sigma_c", "nu", "beta_over_nu"):
            shown = format_interval(fit_interval(a.fit, name))
            assert shown in first and shown in md_first
    # what this analysis lacks is said plainly, never left blank (the planner's line of two geometries); the
    # consistency test against the paper is computed for each geometry (or said not computed where the data
    # cannot take it)
    assert first.count("not computed") >= 2
    verdicts = first.lower().count("consistent with the paper") + first.count(
        "against the paper's (Σ_c, ν, β/ν): not"
    )
    assert verdicts >= 3


class Centred(WithIntervals):
    """A fit with given best values, 95 % intervals best +- half and uncorrelated errors."""

    def __init__(self, fit, excluded, best, half):
        super().__init__(fit, excluded)
        names = ("sigma_c", "nu", "beta_over_nu")
        for n, v in zip(names, best):
            setattr(self, n, v)
        self.ci95 = {n: [v - h, v + h] for n, v, h in zip(names, best, half)}
        self.profile_ci = None
        self.open_intervals = {}
        self.reliable, self.reliability = True, "Reliable: a clean fit."
        self.covariance = np.diag([*(np.asarray(half) / 1.96) ** 2, 1.0, 1.0, 1.0, 1.0])


def test_intervals_points_excluded_and_the_one_verdict(analyses, tmp_path):
    """The headline's verdict is the one rule (both uncertainties, one p-value), its rows say the same."""
    a = analyses["shear2d"]
    excluded = [{"sigma": 0.06, "L": 5, "reason": "rejects the exponential form"}]
    fit = WithIntervals(a.fit, excluded)
    html, md = pages(build({"shear2d": dataclasses.replace(a, fit=fit)}, tmp_path / "a"))
    lo, hi = fit.ci95["sigma_c"]
    for page in (htmllib.unescape(html), md):
        assert f"[{lo:.3g}, {hi:.3g}]" in page
        assert "1 point(s) left out by the fit's rules" in page and "rejects the exponential form" in page
    # at the paper's 2D values with small intervals: consistent, every row inside
    good = Centred(a.fit, [], (0.11, 1.84, 0.57), (0.005, 0.1, 0.02))
    html, md = pages(build({"shear2d": dataclasses.replace(a, fit=good)}, tmp_path / "b"))
    assert '<span class="badge agrees">consistent with the paper</span>' in html
    for page in (htmllib.unescape(html), md):
        assert "Consistent with the paper's values (p = 1" in page and "both uncertainties counted" in page
        assert "Within the paper's band: Σ_c, ν, β/ν" in page
    # Sigma_c 0.05 away with a small error: not consistent, and its row says outside
    bad = Centred(a.fit, [], (0.16, 1.84, 0.57), (0.005, 0.1, 0.02))
    html, md = pages(build({"shear2d": dataclasses.replace(a, fit=bad)}, tmp_path / "c"))
    assert '<span class="badge disagrees">not consistent with the paper</span>' in html
    for page in (htmllib.unescape(html), md):
        assert "Not consistent with the paper's values" in page and "outside it: Σ_c" in page
    # the same good numbers from a fit that says it is not reliable: the badge and the first lines say so
    shaky = Centred(a.fit, [], (0.11, 1.84, 0.57), (0.005, 0.1, 0.02))
    shaky.reliable, shaky.reliability = False, "measure Sigma values above 0.13."
    html, md = pages(build({"shear2d": dataclasses.replace(a, fit=shaky)}, tmp_path / "d"))
    assert (
        '<span class="badge unknown">consistent with the paper, from a fit that is not reliable</span>'
        in html
    )
    assert "### 2D simple shear: consistent with the paper, from a fit that is not reliable" in md
    for page in (htmllib.unescape(html), md):
        assert "Not reliable: measure Sigma values above 0.13." in page and "reliable: not" not in page


def test_warnings_grouped_by_kind_said_once_and_never_shouted(plain, analyses):
    html, md = plain
    warnings = [w for a in analyses.values() for w in a.fit.warnings]
    assert warnings  # the synthetic studies do warn (too few points in the narrow windows at least)
    fits = html.split('<h2 id="fits">', 1)[1].split('<h2 id="studies">', 1)[0]
    table = fits.split('<table class="warnings">', 1)[1].split("</table>", 1)[0]
    kinds = re.findall(r"<summary>(.*?)</summary>", table)
    assert kinds and len(kinds) == len(set(kinds))
    # the verbatim per-window text of every warning is there, but only inside a folded <details>
    for w in warnings:
        detail = w.replace("'", "&#39;").replace("<", "&lt;").replace(">", "&gt;")
        assert detail in table
        assert detail not in fits.replace(table, "")
    for page in (html, md):
        assert not re.search(r"\b[A-Z]{4,}(?: [A-Z']{2,}){2,}", page.replace("PDF", "").replace("PNG", ""))


def test_no_path_of_the_machine(plain, study_dir):
    html, md = plain
    for page in (html, md):
        assert str(study_dir.parent.parent) not in page
        assert "--out DIR" in page
    assert not re.search(r'(?:src|href)="/', html)
