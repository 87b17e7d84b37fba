"""numba's cache follows every source of the kernels' folder, not only the function's own file
(:mod:`grainshear.engine.kernels.cache`): a cached driver calling a kernel of another file is compiled again
when that file changes. Real numba, real cache files, each step in a fresh process."""

import os
import subprocess
import sys
import textwrap

from grainshear.engine.kernels.cache import STAMP, drop_stale_cache, sources_digest

A = """
from numba import njit
from .b import g

@njit(cache=True)
def f(x):
    return 2 * g(x)
"""
B = """
from numba import njit

@njit(cache=True)
def g(x):
    return x + {k}
"""


def _package(tmp_path, k):
    pkg = tmp_path / "pk"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text(A)
    (pkg / "b.py").write_text(textwrap.dedent(B.format(k=k)))
    return pkg


def _f_of_1(tmp_path, drop: bool) -> int:
    code = (
        "from grainshear.engine.kernels.cache import drop_stale_cache\n"
        + (f"drop_stale_cache({str(tmp_path / 'pk')!r})\n" if drop else "")
        + "from pk.a import f\nprint(f(1))\n"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]))
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.strip().splitlines()[-1])


def test_a_changed_callee_in_another_file_is_compiled_again(tmp_path):
    pkg = _package(tmp_path, 1)
    assert _f_of_1(tmp_path, drop=True) == 4
    cache = pkg / "__pycache__"
    assert list(cache.glob("a.*.nbi")) and (cache / STAMP).read_text().strip() == sources_digest(str(pkg))
    (pkg / "b.py").write_text(textwrap.dedent(B.format(k=100)))
    assert _f_of_1(tmp_path, drop=True) == 202  # numba alone would load a.py's stale f (4)


def test_unchanged_sources_keep_their_cache(tmp_path):
    pkg = _package(tmp_path, 1)
    assert _f_of_1(tmp_path, drop=True) == 4
    before = sorted(p.name for p in (pkg / "__pycache__").glob("*.nb*"))
    assert not drop_stale_cache(str(pkg))
    assert sorted(p.name for p in (pkg / "__pycache__").glob("*.nb*")) == before
    # a changed source empties the folder's cache once, then the stamp matches again
    (pkg / "b.py").write_text(textwrap.dedent(B.format(k=7)))
    assert drop_stale_cache(str(pkg))
    assert not list((pkg / "__pycache__").glob("*.nb*"))
    assert not drop_stale_cache(str(pkg))
