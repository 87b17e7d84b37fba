"""The report's layering: grainshear.report and grainshear.study never import the orchestrator (or the CLI),
and the templates are found as package data."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["grainshear.report", "grainshear.study"])
def test_no_upward_import(module):
    code = (
        f"import sys, {module}; "
        "bad = [m for m in ('grainshear.reproduce', 'grainshear.cli', 'grainshear.commands') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def test_templates_are_package_data():
    from grainshear.report.render import environment

    names = environment().list_templates()
    assert {"index.html.j2", "report.md.j2"} <= set(names)
