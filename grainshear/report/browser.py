"""The report in a real browser: headless Chromium loads ``index.html``, says whether every image loaded and
whether the page logged an error, and takes a screenshot of its first screen.

Chromium is found on the PATH (``chromium``, ``chromium-browser``, ``google-chrome``) or at
``/usr/bin/chromium``; nothing here needs a Python package beyond the standard library. The check loads a
copy of the page with a small probe script added first in its ``<head>`` (it records every error event and,
once the page has loaded, every image that did not load), and reads the probe's verdict from the DOM that
Chromium dumps; the console's own error lines (``--enable-logging=stderr``) are collected too.

    python -m grainshear.report.browser DIR/report/index.html --screenshot first-screen.png
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
import tempfile

#: the window of the screenshot and the check (CSS pixels): a laptop's first screen
WINDOW = (1400, 900)

_PROBE = """<script>
window.__gs_errors = [];
(function () {
  var original = console.error;
  console.error = function () {
    window.__gs_errors.push("console.error: " + Array.prototype.join.call(arguments, " "));
    return original.apply(console, arguments);
  };
})();
window.addEventListener("error", function (e) {
  var t = e.target;
  window.__gs_errors.push(t && t.tagName ? ("could not load " + (t.getAttribute("src") || t.tagName))
                                          : String(e.message));
}, true);
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
                .map(function (i) { return i.getAttribute("src"); });
  var out = document.createElement("pre");
  out.id = "gs-browser-check";
  out.textContent = JSON.stringify({images: imgs.length, not_loaded: bad, errors: window.__gs_errors});
  document.body.appendChild(out);
});
</script>"""

_FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run")


def find_chromium() -> str | None:
    """The path of a Chromium (or Chrome) executable, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


def _run(args: list[str], timeout: float) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="gs-chromium-") as profile:
        return subprocess.run(
            [*args[:1], *_FLAGS, f"--user-data-dir={profile}", *args[1:]],
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )


def check_page(index_html, chromium: str | None = None, timeout: float = 120.0) -> dict:
    """Load ``index_html`` in headless Chromium and report what a reader's browser would show.

    Returns
    -------
    dict with images (how many ``<img>`` the page has), not_loaded (the src of those that did not load),
    errors (error events of the page, scripts and resources, and ``console.error`` calls), console (the
    uncaught errors Chromium logged) and returncode.

    Raises
    ------
    FileNotFoundError
        No Chromium (see :func:`find_chromium`).
    RuntimeError
        The probe's verdict is not in the dumped DOM (the page did not finish loading).
    """
    chromium = chromium or find_chromium()
    if chromium is None:
        raise FileNotFoundError("no chromium executable found (install Debian's chromium package)")
    index_html = os.path.abspath(os.fspath(index_html))
    with open(index_html, encoding="utf-8") as fh:
        page = fh.read()
    probed = re.sub(r"<head>", "<head>\n" + _PROBE, page, count=1)
    folder = os.path.dirname(index_html)
    fd, probe_path = tempfile.mkstemp(prefix=".browser-check-", suffix=".html", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(probed)
        r = _run(
            [
                chromium,
                f"--window-size={WINDOW[0]},{WINDOW[1]}",
                "--enable-logging=stderr",
                "--v=0",
                "--virtual-time-budget=15000",
                "--dump-dom",
                "file://" + probe_path,
            ],
            timeout,
        )
    finally:
        os.remove(probe_path)
    m = re.search(r'<pre id="gs-browser-check">(.*?)</pre>', r.stdout, re.DOTALL)
    if m is None:
        raise RuntimeError(
            f"the page did not finish loading in Chromium (exit {r.returncode}): {r.stderr[-2000:]}"
        )
    verdict = json.loads(html.unescape(m.group(1)))
    console = [line for line in r.stderr.splitlines() if "CONSOLE" in line and "Uncaught" in line]
    verdict.update(console=console, returncode=r.returncode)
    return verdict


def screenshot(index_html, png, chromium: str | None = None, window=WINDOW, timeout: float = 120.0) -> str:
    """Write a PNG of the first screen (``window`` CSS pixels) of ``index_html`` as Chromium shows it."""
    chromium = chromium or find_chromium()
    if chromium is None:
        raise FileNotFoundError("no chromium executable found (install Debian's chromium package)")
    png = os.path.abspath(os.fspath(png))
    r = _run(
        [
            chromium,
            f"--window-size={window[0]},{window[1]}",
            "--virtual-time-budget=15000",
            f"--screenshot={png}",
            "file://" + os.path.abspath(os.fspath(index_html)),
        ],
        timeout,
    )
    if r.returncode != 0 or not os.path.exists(png):
        raise RuntimeError(f"chromium wrote no screenshot (exit {r.returncode}): {r.stderr[-2000:]}")
    return png


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(
        prog="python -m grainshear.report.browser", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("index_html")
    p.add_argument("--screenshot", metavar="PNG", help="also write a PNG of the first screen")
    p.add_argument("--width", type=int, default=WINDOW[0])
    p.add_argument("--height", type=int, default=WINDOW[1])
    args = p.parse_args(argv)
    v = check_page(args.index_html)
    print(json.dumps(v, indent=2))
    if args.screenshot:
        print(screenshot(args.index_html, args.screenshot, window=(args.width, args.height)))
    return 0 if not (v["not_loaded"] or v["errors"] or v["console"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["WINDOW", "check_page", "find_chromium", "screenshot"]
