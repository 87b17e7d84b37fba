"""The package's layers, read from the source (the AST, nothing imported): the analysis is pure, the sweep
imports nothing above it, and the sweep and the study planner import every grainshear module at the top of
their own modules (no import hidden inside a function). docs/layout.md describes the layers."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "grainshear"


def _imports(path: pathlib.Path):
    """(target module, line, at the module's top level) of every grainshear import of ``path``."""
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    package = parts[:-1]
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    guarded = {  # ``if TYPE_CHECKING:`` blocks at the top level (annotations only, never run)
        id(n)
        for s in tree.body
        if isinstance(s, ast.If) and "TYPE_CHECKING" in ast.unparse(s.test)
        for n in s.body
    }
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
        elif isinstance(node, ast.Import):
            target = node.names[0].name
        else:
            continue
        if target.startswith("grainshear"):
            yield target, node.lineno, id(node) in top or id(node) in guarded


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _files(package: str):
    return sorted((ROOT / package).rglob("*.py"))


def test_the_analysis_is_pure():
    # tables and arrays in, numbers out: nothing of the simulation, the sweep or the study above it
    allowed = {"analysis", "errors", "status", "units", "atomic", "_version"}
    bad = [
        f"{p.relative_to(ROOT.parent)}:{line} imports {target}"
        for p in _files("analysis")
        for target, line, _top in _imports(p)
        if _layer(target) not in allowed
    ]
    assert not bad, bad


def test_the_sweep_imports_nothing_above_it():
    above = {"study", "analysis", "plots", "report", "viz", "reproduce", "commands", "cli"}
    bad = [
        f"{p.relative_to(ROOT.parent)}:{line} imports {target}"
        for p in _files("sweep")
        for target, line, _top in _imports(p)
        if _layer(target) in above
    ]
    assert not bad, bad


@pytest.mark.parametrize("package", ["sweep", "study/planner"])
def test_imports_at_the_top(package):
    hidden = [
        f"{p.relative_to(ROOT.parent)}:{line} imports {target} inside a function"
        for p in _files(package)
        for target, line, top in _imports(p)
        if not top
    ]
    assert not hidden, hidden


#: the layers from the bottom (docs/layout.md's table): a module imports only its own layer and those below
LAYERS = (
    ("errors", "status", "units", "atomic", "compiled", "_version"),
    ("model", "params"),
    ("engine",),
    ("measure",),
    ("protocols",),
    ("io",),
    ("rundir", "sweep", "export"),
    ("analysis",),
    ("study",),
    ("viz", "plots"),
    ("report", "reproduce"),
    ("commands", "cli", "__main__"),
)


def test_every_arrow_points_down():
    rank = {name: r for r, names in enumerate(LAYERS) for name in names}
    files = [p for p in sorted(ROOT.rglob("*.py")) if p.parent != ROOT or p.stem != "__init__"]
    assert {(p.relative_to(ROOT).parts[0].removesuffix(".py")) for p in files} <= set(rank)
    up = [
        f"{p.relative_to(ROOT.parent)}:{line} imports {target}"
        for p in files
        for target, line, _top in _imports(p)
        if _layer(target) in rank
        and rank[_layer(target)] > rank[p.relative_to(ROOT).parts[0].removesuffix(".py")]
    ]
    assert not up, up


def test_no_private_name_crosses_a_module():
    # a helper two modules share gets a public name where it belongs (issue 32)
    crossing = [
        f"{p.relative_to(ROOT.parent)}:{node.lineno} imports {a.name}"
        for p in sorted(ROOT.rglob("*.py"))
        for node in ast.walk(ast.parse(p.read_text()))
        if isinstance(node, ast.ImportFrom)
        for a in node.names
        if a.name.startswith("_") and not a.name.startswith("__")
    ]
    assert not crossing, crossing
