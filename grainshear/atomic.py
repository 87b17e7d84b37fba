"""Atomic writes: a file (or folder) is either absent, its old self, or complete; never half-written.

Every writer of the package goes through :func:`atomic_path`: it yields a temporary name in the destination's
folder (same file system, so the final :func:`os.replace` is atomic) that keeps the destination's extension
(libraries that pick a format from the name, ``np.savez`` and ``savefig`` among them, see the right one), and
moves it into place only when the block ends without an exception. The temporary name is hidden (leading dot)
and carries the process id, so two processes never share one.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator

from .errors import ParameterError


def _tmp_name(path: str) -> str:
    folder, base = os.path.split(os.path.abspath(path))
    root, ext = os.path.splitext(base)
    if root.endswith(".tar"):  # keep double extensions whole
        root, ext = root[:-4], ".tar" + ext
    return os.path.join(folder, f".{root}.tmp{os.getpid()}{ext}")


def destination_of(name: str) -> str | None:
    """The file name a temporary of :func:`atomic_path` (``.NAME.tmpPID.EXT``) stands for (``NAME.EXT``), or
    None when ``name`` is not one. Names only, no folders.

    Examples
    --------
    >>> destination_of(".run-ab12.tmp4711.npz"), destination_of("run-ab12.npz")
    ('run-ab12.npz', None)
    """
    if not name.startswith("."):
        return None
    root, sep, rest = name[1:].rpartition(".tmp")
    pid, dot, ext = rest.partition(".")
    if not (sep and root and pid.isdigit()):
        return None
    return root + dot + ext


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


def _nearest_existing(path: str) -> str:
    """``path`` itself if it exists, else its nearest existing ancestor."""
    here = os.path.abspath(path)
    while not os.path.lexists(here):
        parent = os.path.dirname(here)
        if parent == here:
            break
        here = parent
    return here


def _probe(folder: str, name: str, path: str) -> None:
    """Create and remove an empty folder in ``folder``: ParameterError if the file system refuses."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".grainshear-probe-", dir=folder))
    except OSError as exc:
        raise ParameterError(
            f"{name} {path!r} cannot be written ({exc.strerror or exc}: {folder}); "
            "give a directory you can write to"
        ) from None


def check_writable_dir(path, name: str = "--out") -> str:
    """``path`` as a str, if it is a directory that can be written, or a path whose nearest existing
    ancestor is a writable directory (the folders are created later); else ParameterError naming ``name``.

    Leaves the file system as it was (the probe is an empty folder, removed at once). As root, permission
    bits do not stop a write, so the probe writes: an immutable (``chattr +i``) or read-only mounted
    directory is found too.

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> check_writable_dir(os.path.join(d, "new", "run")) == os.path.join(d, "new", "run")
    True
    >>> open(os.path.join(d, "f"), "w").close()
    >>> check_writable_dir(os.path.join(d, "f", "sub"))
    Traceback (most recent call last):
    ...
    grainshear.errors.ParameterError: --out '.../f/sub': '.../f' is a file, not a directory
    """
    if path is None or not str(os.fspath(path)).strip():
        raise ParameterError(f"{name} must name a directory (got an empty path)")
    path = os.fspath(path)
    here = _nearest_existing(path)
    if here == os.path.abspath(path) and not os.path.isdir(here):
        raise ParameterError(f"{name} {path!r} exists and is not a directory")
    if not os.path.isdir(here):
        raise ParameterError(f"{name} {path!r}: {here!r} is a file, not a directory")
    _probe(here, name, path)
    return path


def check_writable_file(path, name: str = "--out") -> str:
    """``path`` as a str, if it names a file (new, or an existing file to replace) in an existing writable
    directory; else ParameterError naming ``name``. Leaves the file system as it was."""
    if path is None or not str(os.fspath(path)).strip():
        raise ParameterError(f"{name} must name a file (got an empty path)")
    path = os.fspath(path)
    if os.path.isdir(path):
        raise ParameterError(f"{name} {path!r} is a directory; give a file name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        here = _nearest_existing(folder)
        what = "is a file, not a directory" if os.path.exists(here) and here == folder else "does not exist"
        raise ParameterError(f"{name} {path!r}: the directory {folder!r} {what}")
    _probe(folder, name, path)
    return path


#: errno values of a full disk or a file-size limit (RLIMIT_FSIZE): no space, quota, file too large
NO_SPACE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
#: errno values of a path the user gave that cannot be used: permissions, read-only, wrong kind, missing
PATH_ERRNOS = frozenset(
    {
        errno.EACCES,
        errno.EPERM,
        errno.EROFS,
        errno.ENOTDIR,
        errno.EISDIR,
        errno.ENOENT,
        errno.EEXIST,
        errno.ENAMETOOLONG,
        errno.ELOOP,
    }
)
