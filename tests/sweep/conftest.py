"""Factories for the sweep tests: study files, a shared LocalCluster, and the sweep command as a process."""

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def study_text(L=(5,), sigma=(0.1,), runs=2, base_seed=0, keep_packings=False, params=None, **extra) -> str:
    """The TOML text of a small 2D shear study."""
    lines = [
        f"L = {list(L)}",
        f"sigma = {list(sigma)}",
        f"runs = {runs}",
        f"base_seed = {base_seed}",
        f"keep_packings = {'true' if keep_packings else 'false'}",
    ]
    lines += [f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in extra.items()]
    if params:
        lines.append("[params]")
        lines += [f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in params.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture
def write_study(tmp_path):
    """Factory: write a study file (keywords of :func:`study_text`, or ``text=``) and return its path."""
    counter = iter(range(1000))

    def build(text=None, name=None, **kw):
        path = tmp_path / (name or f"study{next(counter)}.toml")
        path.write_text(study_text(**kw) if text is None else text)
        return str(path)

    return build


@pytest.fixture(scope="session")
def cluster():
    """A LocalCluster of 2 single-threaded worker processes on loopback, shared by the in-process tests."""
    from grainshear.sweep import local_cluster

    c = local_cluster(2)
    yield c
    c.close()


def sweep_command(*args) -> list:
    """argv of ``grainshear sweep ...`` run as a separate Python process."""
    return [sys.executable, "-m", "grainshear.cli", "sweep", *map(str, args)]


def wait_for(predicate, timeout=120.0, interval=0.02, what="condition"):
    """Poll ``predicate()`` until it returns a true value; fail the test after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    pytest.fail(f"timed out after {timeout} s waiting for {what}")


def popen_sweep(*args, **kw):
    """Start ``grainshear sweep`` in its own process group (so that the test can clean up after a SIGKILL)."""
    return subprocess.Popen(
        sweep_command(*args),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **kw,
    )


def count_rows(out, table: str = "results") -> int:
    """Committed rows of ``table`` in ``out``'s store, read as another process would (0 before the store or its
    schema exists)."""
    from grainshear.sweep.layout import db_path

    if not os.path.exists(db_path(out)):
        return 0
    try:
        conn = sqlite3.connect(f"file:{db_path(out)}?mode=ro", uri=True, timeout=5)
        try:
            return conn.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]
        finally:
            conn.close()
    except sqlite3.OperationalError:  # the schema is being created
        return 0


def kill_group(proc):
    """SIGKILL what is left of the process group a test started (orphaned worker processes)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
