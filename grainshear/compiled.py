"""Whether the engine's compiled code is cached: the first run of a checkout compiles it (numba, tens of
seconds), later runs load it at once. Checked cheaply, without importing numba, from numba's cache index
files beside the engine's sources (or in ``NUMBA_CACHE_DIR``, or the user-wide cache numba falls back to),
so that a command can say what it is doing instead of sitting silent.
"""

from __future__ import annotations

import glob
import hashlib
import os
import sys

#: the engine's modules whose kernels every run compiles (paths under grainshear/engine; numba-cached, which
#: tests/cli/test_help.py checks, so that a change of the engine's layout updates this list)
KEY_MODULES = ("kernels/frictionless.py", "kernels/neighbours.py")

#: what a command says when it is about to compile the engine
COMPILE_NOTICE = (
    "compiling the engine once (about 20-40 s of one core); the compiled code is cached, later runs "
    "start at once"
)

_ENGINE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "engine")


def cache_dirs(folder: str) -> list[str]:
    """Where numba keeps the cache of the sources in ``folder``: beside them, in NUMBA_CACHE_DIR, in the
    user-wide cache (the order numba's cache locators try)."""
    folder = os.path.abspath(folder)
    sub = "_".join([os.path.basename(folder), hashlib.sha1(folder.encode()).hexdigest()])
    dirs = [os.path.join(folder, "__pycache__")]
    if os.environ.get("NUMBA_CACHE_DIR"):
        dirs.insert(0, os.path.join(os.environ["NUMBA_CACHE_DIR"], sub))
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    dirs.append(os.path.join(base, "numba", sub))
    return dirs


def engine_is_compiled() -> bool:
    """True when numba's cache holds kernels of each of the engine's key modules, newer than their sources
    (a run starts at once); False when the next run compiles them first. A heuristic (numba checks more: each
    function, its signature, the CPU), cheap: a few ``stat`` calls.

    Examples
    --------
    >>> isinstance(engine_is_compiled(), bool)
    True
    """
    tag = f"py{sys.version_info.major}{sys.version_info.minor}"
    for relative in KEY_MODULES:
        source = os.path.join(_ENGINE, *relative.split("/"))
        module = os.path.splitext(os.path.basename(source))[0]
        try:
            stamp = os.stat(source).st_mtime
        except OSError:
            return False
        found = False
        for folder in cache_dirs(os.path.dirname(source)):
            for index in glob.glob(os.path.join(glob.escape(folder), f"{module}.*-*.{tag}.nbi")):
                try:
                    found = found or os.stat(index).st_mtime >= stamp
                except OSError:
                    continue
        if not found:
            return False
    return True


def compile_notice() -> str | None:
    """:data:`COMPILE_NOTICE` when the engine is not compiled yet (see :func:`engine_is_compiled`), else
    None."""
    return None if engine_is_compiled() else COMPILE_NOTICE


__all__ = ["COMPILE_NOTICE", "KEY_MODULES", "cache_dirs", "compile_notice", "engine_is_compiled"]
