"""The pages the docs site generates from the package (docs/site/_ext/gsdocs) state what the code checks:
every study-file key and every model parameter with the rule the code applies, every sub-command's help,
and every exported name. Skips without Sphinx (the ``docs`` extra)."""

from __future__ import annotations

import dataclasses
import importlib
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")

EXT = Path(__file__).resolve().parents[2] / "docs" / "site" / "_ext"


@pytest.fixture(scope="module")
def gsdocs():
    sys.path.insert(0, str(EXT))
    try:
        return importlib.import_module("gsdocs")
    finally:
        sys.path.remove(str(EXT))


def test_the_study_file_page_has_every_key_and_parameter_with_its_rule(gsdocs):
    from grainshear.params import RiverbedParams, ShearParams

    page = gsdocs.study_file_page()
    keys, _ = gsdocs.study_keys()
    for key in keys:
        assert f"| `{key}` |" in page
    assert "| `runs` | required | must be an integer >= 1, or a table of runs per L |" in page
    assert "| `base_seed` | 0 | must be an integer >= 0 |" in page
    for cls in (ShearParams, RiverbedParams):
        for f in dataclasses.fields(cls):
            if f.init and f.metadata.get("check") is not None:
                assert f"`{f.name}`" in page
                assert f.metadata["check"].describe().replace("|", "\\|") in page
    assert "| `kappa` | real | 1000 | > 0 |" in page


def test_a_study_key_without_a_meaning_fails_the_build(gsdocs, monkeypatch):
    from sphinx.errors import ExtensionError

    monkeypatch.delitem(gsdocs.STUDY_KEY_MEANING, "base_seed")
    with pytest.raises(ExtensionError, match="STUDY_KEY_MEANING"):
        gsdocs.study_file_page()


def test_the_cli_page_has_every_sub_command(gsdocs):
    from grainshear.cli import build_parser

    page = gsdocs.cli_page()
    for name in gsdocs._subparsers(build_parser()):
        assert f"## `grainshear {name}`" in page
        assert f"usage: grainshear {name}" in page


def test_the_api_page_lists_every_exported_name(gsdocs):
    import grainshear

    page = gsdocs.api_page()
    for name in grainshear.__all__:
        if name != "__version__":
            assert f"\n   {name}\n" in page


def test_docstring_text_is_made_safe_for_restructuredtext(gsdocs):
    lines = [
        "Y = A |Sigma - Sigma_c|^beta; A = lim f_-(x), ``|x|`` kept, :func:`f_` kept",
        "",
        "    scales.py          SCALES, GEOMETRIES",
        "    planner/           plan_study;",
        "                       more",
    ]
    gsdocs.aligned_blocks_literal(lines)
    gsdocs.plain_text_safe(lines)
    assert lines[0] == "Y = A \\|Sigma - Sigma_c\\|^beta; A = lim f\\_-(x), ``|x|`` kept, :func:`f_` kept"
    assert lines[2] == "::" and lines[4] == "    scales.py          SCALES, GEOMETRIES"
