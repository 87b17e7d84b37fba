"""The built docs site (``make docs``: docs/_build/html) in a real browser: headless Chromium opens the landing
page, a tutorial and an API page, and every image on them loads, every link to a file of the site points to a
file that exists (and to an anchor that exists in it), and no page logs a script error. A check over every
page of the site does the same for links without a browser. The probe is tested first on a page with a
missing image, a broken link and a broken anchor, so that a pass means something.

These tests skip when the site is not built (CI builds it after the test suite, then runs them:
``make docs-strict docs-check``) or Chromium is absent (``apt-get install -y chromium``), as the report's
browser check (tests/report/test_browser.py) does.
"""

from __future__ import annotations

import html
import json
import re
import subprocess
import tempfile
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

from grainshear.report.browser import WINDOW, find_chromium

SITE = Path(__file__).resolve().parents[2] / "docs" / "_build" / "html"
CHROMIUM = find_chromium()

needs_site = pytest.mark.skipif(
    not (SITE / "index.html").exists(), reason="the docs site is not built (make docs)"
)
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no chromium on this machine (apt-get install -y chromium to run the browser check)",
)

#: recorded once the page has loaded: every image and whether it loaded, every link, every error event
_PROBE = """<script>
window.__gs_errors = [];
window.addEventListener("error", function (e) {
  var t = e.target;
  window.__gs_errors.push(t && t.tagName ? ("could not load " + (t.getAttribute("src") || t.getAttribute("href")))
                                          : String(e.message));
}, true);
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var verdict = {
    images: imgs.map(function (i) { return {src: i.src, loaded: i.complete && i.naturalWidth > 0}; }),
    links: Array.prototype.slice.call(document.querySelectorAll("a[href]")).map(function (a) { return a.href; }),
    errors: window.__gs_errors
  };
  var out = document.createElement("pre");
  out.id = "gs-site-check";
  out.textContent = JSON.stringify(verdict);
  document.body.appendChild(out);
});
</script>"""
_FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run")


def open_in_chromium(page: Path) -> dict:
    """Load ``page`` (a copy with the probe in its head, beside it) in headless Chromium; the probe's record."""
    text = page.read_text(encoding="utf-8")
    probed = re.sub(r"<head>", "<head>\n" + _PROBE, text, count=1)
    copy = page.with_name(f".site-check-{page.name}")
    copy.write_text(probed, encoding="utf-8")
    try:
        with tempfile.TemporaryDirectory(prefix="gs-chromium-") as profile:
            r = subprocess.run(
                [
                    CHROMIUM,
                    *_FLAGS,
                    f"--user-data-dir={profile}",
                    f"--window-size={WINDOW[0]},{WINDOW[1]}",
                    "--virtual-time-budget=15000",
                    "--dump-dom",
                    copy.as_uri(),
                ],
                capture_output=True,
                text=True,
                timeout=120,
                check=False,
            )
    finally:
        copy.unlink()
    # the theme's scripts add attributes to <pre> elements: match the tag with any
    m = re.search(r'<pre id="gs-site-check"[^>]*>(.*?)</pre>', r.stdout, re.DOTALL)
    assert m is not None, (
        f"{page} did not finish loading in Chromium (exit {r.returncode}): {r.stderr[-1500:]}"
    )
    verdict = json.loads(html.unescape(m.group(1)))
    # links and images of the probed copy name it: put the page's own name back
    for key in ("links",):
        verdict[key] = [u.replace(copy.name, page.name) for u in verdict[key]]
    for img in verdict["images"]:
        img["src"] = img["src"].replace(copy.name, page.name)
    return verdict


def _ids(path: Path) -> set[str]:
    return set(re.findall(r'\bid="([^"]+)"', path.read_text(encoding="utf-8", errors="replace")))


def missing_targets(links, root: Path) -> list[str]:
    """The file: links under ``root`` whose file, or whose #anchor in that file, does not exist."""
    bad = []
    for url in links:
        parts = urlsplit(url)
        if parts.scheme != "file":
            continue
        path = Path(unquote(parts.path))
        if not path.is_relative_to(root):
            bad.append(f"{url} (outside the site)")
            continue
        if path.is_dir():
            path = path / "index.html"
        if not path.exists():
            bad.append(url)
        elif parts.fragment and path.suffix == ".html" and unquote(parts.fragment) not in _ids(path):
            bad.append(f"{url} (no such anchor)")
    return sorted(set(bad))


def api_page() -> Path:
    pages = sorted((SITE / "reference" / "api").glob("grainshear.*.html"))
    preferred = SITE / "reference" / "api" / "grainshear.fit_critical.html"
    assert pages, "the API reference has no page per exported name"
    return preferred if preferred.exists() else pages[0]


@needs_chromium
def test_probe_catches_a_missing_image_a_broken_link_and_a_broken_anchor(tmp_path):
    (tmp_path / "there.html").write_text('<html><head></head><body><p id="a">a</p></body></html>')
    page = tmp_path / "index.html"
    page.write_text(
        '<!DOCTYPE html><html><head><title>t</title></head><body><img src="missing.png">'
        '<a href="there.html#a">fine</a> <a href="gone.html">gone</a> <a href="there.html#b">no anchor</a>'
        '<a href="https://example.org/">outside</a></body></html>',
        encoding="utf-8",
    )
    v = open_in_chromium(page)
    assert [Path(urlsplit(i["src"]).path).name for i in v["images"] if not i["loaded"]] == ["missing.png"]
    bad = missing_targets(v["links"], tmp_path)
    assert len(bad) == 2 and any(b.endswith("gone.html") for b in bad) and any("anchor" in b for b in bad)
    assert any("missing.png" in e for e in v["errors"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html", "there.html"]  # the copy is removed


@needs_site
@needs_chromium
@pytest.mark.parametrize("which", ["landing", "tutorial", "api"])
def test_page_in_chromium(which):
    page = {
        "landing": SITE / "index.html",
        "tutorial": SITE / "tutorials" / "single-run.html",
        "api": api_page() if (SITE / "reference" / "api").is_dir() else SITE / "reference" / "api.html",
    }[which]
    assert page.exists(), f"{page} was not built"
    v = open_in_chromium(page)
    not_loaded = [i["src"] for i in v["images"] if not i["loaded"]]
    assert not_loaded == [], not_loaded
    if which in ("landing", "tutorial"):  # the report's first screen; the packing the tutorial drew
        assert v["images"], f"{page.name} shows no image"
    local = [u for u in v["links"] if u.startswith("file:")]
    assert len(local) > 10, "the page links to few pages of the site: is the navigation there?"
    assert missing_targets(v["links"], SITE) == []
    assert v["errors"] == []


_HREF = re.compile(r'\b(?:href|src)="([^"#?]*)(?:[?][^"#]*)?(?:#([^"]*))?"')


@needs_site
def test_every_local_link_of_the_site_resolves():
    """Every href and src of every built page that points into the site names a file (and anchor) there."""
    bad = []
    # the copied reports have their own check (tests/report/test_browser.py); _static holds the theme's templates
    skip = {"reports", "_static", "_sources"}
    pages = [p for p in SITE.rglob("*.html") if not skip & set(p.relative_to(SITE).parts)]
    assert len(pages) > 20
    ids: dict[Path, set[str]] = {}
    for page in pages:
        for target, fragment in _HREF.findall(page.read_text(encoding="utf-8", errors="replace")):
            if re.match(r"[a-z]+:|//", target) or (not target and not fragment):
                continue
            path = (page.parent / unquote(target)).resolve() if target else page
            if path.is_dir():
                path = path / "index.html"
            if not path.exists():
                bad.append(f"{page.relative_to(SITE)}: {target}")
            elif fragment and path.suffix == ".html":
                if path not in ids:
                    ids[path] = _ids(path)
                if unquote(fragment) not in ids[path]:
                    bad.append(f"{page.relative_to(SITE)}: {target}#{fragment} (no such anchor)")
    assert bad == [], "\n".join(sorted(set(bad))[:40])


_MACHINE_PATH = re.compile(r"(?<![\w.~-])/(?:work|home|tmp|root|Users|scratch)/")


@needs_site
def test_no_page_of_the_site_names_a_machine_path():
    """The pages (the tutorials' outputs included) and the copied reports name no directory of the machine
    that built them."""
    found = []
    for page in SITE.rglob("*.html"):
        text = page.read_text(encoding="utf-8", errors="replace")
        found += [f"{page.relative_to(SITE)}: {text[max(0, m.start() - 40) : m.end() + 40]!r}"
                  for m in _MACHINE_PATH.finditer(text)]  # fmt: skip
    assert found == [], "\n".join(found[:20])
