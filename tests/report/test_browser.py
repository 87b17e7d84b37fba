"""The report in a real browser (headless Chromium, when installed): every image of index.html loads, the
page logs no error, and a screenshot of its first screen is written. The probe is checked to catch a missing
image and a script error, so a passing check means something.

CI installs Chromium with ``apt-get install -y chromium`` (Debian's package); without it these tests skip.
Set GRAINSHEAR_SCREENSHOT_DIR to keep the screenshot.
"""

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from grainshear.report.browser import WINDOW, check_page, find_chromium, screenshot

CHROMIUM = find_chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no chromium on this machine (apt-get install -y chromium to run the browser check)",
)


def test_probe_catches_a_missing_image_and_a_script_error(tmp_path):
    page = tmp_path / "index.html"
    page.write_text(
        '<!DOCTYPE html><html><head><title>t</title></head><body><img src="missing.png">'
        '<script>console.error("boom"); undefined_function();</script></body></html>',
        encoding="utf-8",
    )
    v = check_page(page)
    assert v["images"] == 1 and v["not_loaded"] == ["missing.png"]
    assert any("boom" in e for e in v["errors"]) and any("undefined_function" in e for e in v["errors"])
    assert os.listdir(tmp_path) == ["index.html"]  # the probed copy is removed


@pytest.mark.slow  # the shared report of three synthetic studies (every figure drawn)
def test_report_in_chromium(report, tmp_path):
    rep = report
    v = check_page(rep.index_html)
    html = Path(rep.index_html).read_text(encoding="utf-8")
    assert v["images"] == html.count("<img ") and v["images"] >= 6 + len([e for e in rep.figures if e.files])
    assert v["not_loaded"] == [] and v["errors"] == [] and v["console"] == [], v
    png = screenshot(rep.index_html, tmp_path / "first-screen.png")
    with Image.open(png) as im:
        assert im.size == WINDOW
        # the first screen is not blank: the cards and their figures cover a good part of it
        grey = np.asarray(im.convert("L"))
        dark = float((grey < 200).mean())
        assert dark > 0.02
    keep = os.environ.get("GRAINSHEAR_SCREENSHOT_DIR")
    if keep:
        os.makedirs(keep, exist_ok=True)
        shutil.copy(png, os.path.join(keep, "report-first-screen.png"))
