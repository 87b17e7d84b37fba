"""The README is a front door: at most about 200 lines, the two set-up commands first, and every file it
links to present (everything else lives in the docs site, docs/site/)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_the_readme_is_short_and_opens_with_the_two_commands():
    lines = README.splitlines()
    assert len(lines) <= 210, f"README.md has {len(lines)} lines: move the detail to a page of docs/site/"
    first_block = README.split("```")[1].strip().splitlines()
    assert [line.split()[:2] for line in first_block] == [["make", "demo"], ["make", "test"]]


def test_every_file_the_readme_links_to_exists():
    targets = re.findall(r"\]\(([^)#\s]+)", README)
    local = [t for t in targets if not re.match(r"[a-z]+:", t)]
    assert local, "the README links to no page of the docs"
    assert [t for t in local if not (ROOT / t).exists()] == []
