"""The API reference: an autosummary of ``grainshear.__all__`` and a page per public package."""

from __future__ import annotations

import importlib
import pkgutil

from .common import NOTE

#: modules that the CLI's help and these docs send readers to, beside the packages (left out where absent)
EXTRA_MODULES = ("grainshear.study.merge", "grainshear.study.chunks", "grainshear.reproduce")


def public_subpackages() -> list[str]:
    """The packages inside grainshear (at any depth) whose ``__init__`` declares an ``__all__``, sorted."""
    import grainshear

    names = []
    for info in pkgutil.walk_packages(grainshear.__path__, prefix="grainshear."):
        if not info.ispkg:
            continue
        mod = importlib.import_module(info.name)
        if getattr(mod, "__all__", None):
            names.append(info.name)
    for name in EXTRA_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError:
            continue
        names.append(name)
    return sorted(set(names))


def api_page() -> str:
    import grainshear

    names = [n for n in grainshear.__all__ if not n.startswith("_")]
    lines = [
        f".. {NOTE}",
        "",
        "API reference",
        "=============",
        "",
        "Generated from the docstrings of the package. ``import grainshear`` gives these names (loaded on",
        "first use: the import itself loads neither numba nor dask); units are D = m = p = 1 (simple shear)",
        "or D = m = g' = 1 (the riverbed), see :mod:`grainshear.units`.",
        "",
        ".. currentmodule:: grainshear",
        "",
        "What ``import grainshear`` gives",
        "--------------------------------",
        "",
        ".. autosummary::",
        "   :toctree: api",
        "   :nosignatures:",
        "",
        *[f"   {n}" for n in names],
        "",
        "The subpackages",
        "---------------",
        "",
        "Each public subpackage with everything its ``__all__`` lists, and the modules the command line's",
        "help sends readers to.",
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
        *[f"   modules/{m}" for m in public_subpackages()],
        "",
    ]
    return "\n".join(lines)


def owners(modules: list[str]) -> dict[int, str]:
    """Which page documents each object that several pages list: the top-level page for what
    ``import grainshear`` gives ("grainshear"), else the page of the package it is defined in (the longest
    prefix of its ``__module__``), else the first page that lists it."""
    import grainshear

    own: dict[int, str] = {
        id(getattr(grainshear, n)): "grainshear" for n in grainshear.__all__ if n != "__version__"
    }
    listed: dict[int, list[str]] = {}
    for module in modules:
        mod = importlib.import_module(module)
        for n in mod.__all__:
            listed.setdefault(id(getattr(mod, n, None)), []).append(module)
    for module in modules:
        mod = importlib.import_module(module)
        for n in mod.__all__:
            obj = getattr(mod, n, None)
            if id(obj) in own or not callable(obj):  # constants stay on each page that lists them
                continue
            pages = listed[id(obj)]
            home = getattr(obj, "__module__", "") or ""
            prefixes = [m for m in pages if home == m or home.startswith(m + ".")]
            own[id(obj)] = max(prefixes, key=len) if prefixes else pages[0]
    return own


def module_page(module: str, own: dict[int, str]) -> str:
    """An automodule of ``module``'s ``__all__``, less what another page documents (listed as links)."""
    mod = importlib.import_module(module)
    elsewhere = {
        n: own.get(id(getattr(mod, n, None)), module) for n in mod.__all__ if callable(getattr(mod, n, None))
    }
    elsewhere = {n: page for n, page in elsewhere.items() if page != module}
    title = f":mod:`{module}`"
    lines = [f".. {NOTE}", "", title, "=" * len(title), "", f".. automodule:: {module}", "   :members:"]
    if elsewhere:
        lines.append(f"   :exclude-members: {', '.join(sorted(elsewhere))}")
        links = []
        for n, page in sorted(elsewhere.items()):
            links.append(f":obj:`grainshear.{n}`" if page == "grainshear" else f":obj:`{page}.{n}`")
        lines += ["", "Also here, documented with their own package: " + ", ".join(links) + "."]
    return "\n".join([*lines, ""])
