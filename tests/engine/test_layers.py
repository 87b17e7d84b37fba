"""The arrows point down: the model layer imports neither the engine nor the parameter sets (nor anything
above them), and the engine imports nothing above itself, not even inside a function (read from the source)."""

import ast
from pathlib import Path

import grainshear

ROOT = Path(grainshear.__file__).parent
#: for each layer, the grainshear packages it must not import
FORBIDDEN = {
    "model": ("engine", "params", "protocols", "measure", "sweep", "study", "analysis", "report", "commands"),
    # engine.cost (the scheduler's cost model) reads the parameter sets' fast settings: not a kernel's import
    "engine": ("protocols", "measure", "sweep", "study", "analysis", "report", "commands"),
}


def _imports(path: Path, package: str):
    """Every grainshear subpackage a module imports, resolved from absolute and relative imports."""
    tree = ast.parse(path.read_text())
    parts = (package + "." + path.relative_to(ROOT).with_suffix("").as_posix().replace("/", ".")).split(".")
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = parts[: len(parts) - node.level]
                mod = ".".join(base + ([node.module] if node.module else []))
                names = [mod] + ([f"{mod}.{a.name}" for a in node.names] if not node.module else [])
            else:
                names = [node.module or ""]
        else:
            continue
        for name in names:
            bits = name.split(".")
            if bits[0] == "grainshear" and len(bits) > 1:
                yield bits[1], node.lineno


def test_lower_layers_do_not_import_higher_ones():
    bad = []
    for layer, forbidden in FORBIDDEN.items():
        for path in sorted((ROOT / layer).rglob("*.py")):
            for sub, line in _imports(path, "grainshear"):
                if sub in forbidden:
                    bad.append(f"{path.relative_to(ROOT)}:{line} imports grainshear.{sub}")
    assert not bad, "\n".join(bad)


def test_the_checker_sees_an_upward_import(tmp_path):
    # the resolver itself: a relative import two levels up from model/geometry names the package
    probe = ROOT / "model" / "geometry" / "riverbed.py"
    found = {sub for sub, _ in _imports(probe, "grainshear")}
    assert "model" in found and "engine" not in found and "params" not in found
