"""numba's cache of the kernels, kept consistent with their sources.

numba keys a cached function by its own file alone: a cached driver that calls a kernel of another file keeps
the callee's old machine code after only that file changes (measured with numba 0.6x: ``f`` in ``a.py``
returning ``2 g(x)`` with ``g`` in ``b.py`` still returned the old ``g``'s value after ``b.py`` changed, until
``a.py``'s cache was removed). The drivers of this folder call the contact law, the neighbour loop and the
motion of its other files, so an edit of one of those would run stale code, and a bit-identity check run on it
would compare the old code with itself. So the folder's sources are hashed together, and when the hash differs
from the one stored beside the cache, the folder's cache files are removed once and numba compiles afresh.

Plain Python, no numba: it runs when :mod:`grainshear.engine.kernels` is imported, before any kernel is
loaded. Losing a race with another process (a sweep's workers import at once) costs a compilation, never a
wrong result: numba recompiles a kernel whose cache file has gone.
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import os
import sys

from ...compiled import cache_dirs

__all__ = ["STAMP", "drop_stale_cache", "sources_digest"]

#: the file, beside the cache, that holds the digest of the sources the cache was made from
STAMP = "grainshear-kernels.sha1"
_HERE = os.path.dirname(os.path.abspath(__file__))


def sources_digest(folder: str = _HERE) -> str:
    """SHA-1 over the names and contents of the folder's ``*.py`` files (sorted), and the Python version."""
    h = hashlib.sha1(f"{sys.version_info.major}.{sys.version_info.minor}".encode())
    for path in sorted(glob.glob(os.path.join(glob.escape(folder), "*.py"))):
        h.update(os.path.basename(path).encode())
        with open(path, "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()


def drop_stale_cache(folder: str = _HERE) -> bool:
    """Remove the folder's numba cache files (``<module>.*.nbi``/``.nbc``) wherever the stored digest differs
    from :func:`sources_digest`, and store the new one. Returns True when a cache was removed. A cache folder
    that cannot be written is left alone (numba then keeps its cache elsewhere, which this also visits)."""
    digest = sources_digest(folder)
    modules = [
        os.path.splitext(os.path.basename(p))[0] for p in glob.glob(os.path.join(glob.escape(folder), "*.py"))
    ]
    dropped = False
    dirs = cache_dirs(folder)
    with contextlib.suppress(OSError):  # where numba writes first: the cache it makes there has its stamp
        os.makedirs(dirs[0], exist_ok=True)
    for d in dirs:
        if not os.path.isdir(d):
            continue
        stamp = os.path.join(d, STAMP)
        try:
            with open(stamp, encoding="ascii") as fh:
                if fh.read().strip() == digest:
                    continue
        except (OSError, UnicodeDecodeError):
            pass
        for module in modules:
            for ext in ("nbi", "nbc"):
                for path in glob.glob(os.path.join(glob.escape(d), f"{glob.escape(module)}.*.{ext}")):
                    try:
                        os.remove(path)
                        dropped = True
                    except OSError:
                        pass
        try:
            tmp = f"{stamp}.{os.getpid()}.tmp"
            with open(tmp, "w", encoding="ascii") as fh:
                fh.write(digest + "\n")
            os.replace(tmp, stamp)
        except OSError:
            pass
    return dropped
