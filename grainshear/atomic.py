"""Atomic writes: a file (or folder) is either absent, its old self, or complete; never half-written.

Every writer of the package goes through :func:`atomic_path`: it yields a temporary name in the destination's
folder (same file system, so the final :func:`os.replace` is atomic) that keeps the destination's extension
(libraries that pick a format from the name, ``np.savez`` and ``savefig`` among them, see the right one), and
moves it into place only when the block ends without an exception. The temporary name is hidden (leading dot)
and carries the process id, so two processes never share one.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator


def _tmp_name(path: str) -> str:
    folder, base = os.path.split(os.path.abspath(path))
    root, ext = os.path.splitext(base)
    if root.endswith(".tar"):  # keep double extensions whole
        root, ext = root[:-4], ".tar" + ext
    return os.path.join(folder, f".{root}.tmp{os.getpid()}{ext}")


@contextlib.contextmanager
def atomic_path(path) -> Iterator[str]:
    """Yield a temporary path to write; on success it replaces ``path`` atomically, on error it is removed.

    Works for files and for folders (a folder written at the temporary path replaces an existing folder at
    ``path`` whole: the old one is moved aside and removed after the new one is in place).

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> with atomic_path(os.path.join(d, "a.txt")) as tmp:
    ...     _ = open(tmp, "w").write("done")
    >>> open(os.path.join(d, "a.txt")).read(), os.listdir(d)
    ('done', ['a.txt'])
    """
    path = os.fspath(path)
    tmp = _tmp_name(path)
    try:
        yield tmp
        if os.path.isdir(tmp) and os.path.isdir(path):
            old = _tmp_name(path) + ".old"
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    finally:
        if os.path.isdir(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
        elif os.path.lexists(tmp):
            os.remove(tmp)


def remove_temporaries(path) -> list[str]:
    """Delete the temporary files that other processes left beside ``path`` (a writer killed mid-write:
    :func:`atomic_path` could not remove its temporary); this process's own is kept. Returns those removed.

    For a path that one writer at a time owns (a run's checkpoint, its output folder), once that writer is
    done or has taken over.
    """
    folder, base = os.path.split(_tmp_name(path))
    stem, _, ext = base.partition(f".tmp{os.getpid()}")
    removed = []
    for name in os.listdir(folder) if os.path.isdir(folder) else []:
        middle = (
            name[len(stem) : len(name) - len(ext)] if name.startswith(stem) and name.endswith(ext) else ""
        )
        if middle.startswith(".tmp") and middle[4:].isdigit() and middle[4:] != str(os.getpid()):
            full = os.path.join(folder, name)
            if os.path.isdir(full):
                shutil.rmtree(full, ignore_errors=True)
            else:
                with contextlib.suppress(FileNotFoundError):
                    os.remove(full)
            removed.append(full)
    return removed


def write_text(path, text: str, encoding: str = "utf-8") -> str:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    path = os.fspath(path)
    with atomic_path(path) as tmp, open(tmp, "w", encoding=encoding, newline="") as fh:
        fh.write(text)
    return path


def write_bytes(path, data: bytes) -> str:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    path = os.fspath(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return path
