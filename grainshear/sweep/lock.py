"""One sweep per results directory: an exclusive OS file lock (``fcntl.flock``) on ``DIR/lock``.

The operating system releases the lock when its holder exits, however it exits (SIGKILL included), so a
stale lock file never blocks a later sweep. The file holds the holder's pid and host, for the message.
"""

from __future__ import annotations

import fcntl
import os
import socket


class SweepLockedError(RuntimeError):
    """Another sweep process holds the lock of this results directory."""


class DirLock:
    """Context manager holding ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``path`` (created if missing).

    Parameters
    ----------
    path : str or path-like, the lock file (``DIR/lock``).

    Raises
    ------
    SweepLockedError : on entry, when another process (or another open of the file) holds the lock.
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        self._fd = None

    def acquire(self) -> None:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)  # not inherited by child processes (PEP 446)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "unknown"
            finally:
                os.close(fd)
            directory = os.path.dirname(os.path.abspath(self.path))
            raise SweepLockedError(
                f"another sweep ({holder}) is running on {directory}; wait for it to finish or stop it, "
                "then run this sweep again (it resumes where the other left off)"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            try:
                os.ftruncate(self._fd, 0)
                fcntl.flock(self._fd, fcntl.LOCK_UN)
            finally:
                os.close(self._fd)
                self._fd = None

    def __enter__(self) -> DirLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
