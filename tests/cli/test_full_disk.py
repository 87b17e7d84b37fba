"""A full disk, for real: a run, a sweep, a merge and a report written into a small tmpfs file system that fills up.

Each stops with one clear line (exit status 1, no traceback), leaves no half-written file (no temporary of
the atomic writes, every packing readable, every JSON parsed), and the same command run again once there is
room completes the work; a sweep keeps every run it had stored before the fault and runs only the rest.
Mounting a tmpfs needs root (the test machine and CI run as root); elsewhere these tests skip, saying why.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys

import pytest

from grainshear.model.state import Packing

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ENV = {**os.environ, "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
STUDY = (
    'name = "full"\ngeometry = "shear"\ndim = 2\nL = [4]\nsigma = [0.1, 0.15, 0.2]\nruns = 6\n'
    "[params]\nstrain_cap = 10.0\n"
)


@contextlib.contextmanager
def small_disk(path, size: str):
    """A tmpfs of ``size`` mounted at ``path`` (skips the test where mounting is not allowed)."""
    path.mkdir()
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True, check=False
    )
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({res.stderr.decode().strip() or 'not root'})")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


FILLER = "filler.bin"


def leave(disk, free: int) -> None:
    """Fill the file system at ``disk`` with a file of its own until about ``free`` bytes are left."""
    st = os.statvfs(disk)
    with open(os.path.join(disk, FILLER), "wb") as fh:
        fh.write(b"\0" * max(0, st.f_bavail * st.f_frsize - free))


def free_space(disk) -> None:
    """The user makes room: the filler goes."""
    os.remove(os.path.join(disk, FILLER))


def grainshear(*argv, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "grainshear.cli", *map(str, argv)],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=ROOT,
        timeout=timeout,
        check=False,
    )


def stopped_clearly(res) -> None:
    """Exit status 1 and one line of ours saying the disk is full (Dask's own log lines and the notice of a
    first run's compilation aside)."""
    ours = [
        ln
        for ln in res.stderr.splitlines()
        if ln.startswith("grainshear ") and "compiling the engine" not in ln  # a first run says so first
    ]
    assert res.returncode == 1, res.stderr
    assert "Traceback" not in res.stderr, res.stderr
    assert len(ours) == 1 and "no space left on the device" in ours[0], res.stderr
    assert "run the same command again" in ours[0]


def no_half_written_file(root) -> list:
    """Every file under ``root`` complete: no temporary left by an atomic write, every packing read back,
    every JSON parsed, every PNG and PDF whole. Returns the files."""
    found = []
    for here, _, files in os.walk(root):
        for name in files:
            path = os.path.join(here, name)
            if name == FILLER:
                continue
            found.append(os.path.relpath(path, root))
            assert ".tmp" not in name and ".merging" not in path, f"a temporary was left: {path}"
            if name.endswith(".npz"):
                Packing.from_npz(path)
                continue
            with open(path, "rb") as fh:
                data = fh.read()
            if name.endswith(".json"):
                json.loads(data)
            elif name.endswith(".png"):
                assert data[-8:] == b"IEND\xaeB`\x82", path
            elif name.endswith(".pdf"):
                assert b"%%EOF" in data[-64:], path
    return found


def test_a_run_on_a_full_disk(tmp_path):
    with small_disk(tmp_path / "disk", "4m") as disk:
        leave(disk, 8 * 1024)  # room for the initial packing, not for the final one
        out = disk / "run"
        args = ("run", "--L", "6", "--sigma", "0.1", "--seed", "2", "--out", out)
        stopped_clearly(grainshear(*args))
        assert "result.json" not in no_half_written_file(disk)
        free_space(disk)
        res = grainshear(*args, "--json")
        assert res.returncode == 0, res.stderr
        assert sorted(no_half_written_file(out)) == ["final.npz", "initial.npz", "result.json"]
        assert json.loads((out / "result.json").read_text())["gamma_ms"] == json.loads(res.stdout)["gamma_ms"]


def test_a_sweep_and_a_merge_on_a_full_disk(tmp_path):
    """The sweep keeps the runs it had stored and resumes; the merge of its results leaves no DEST."""
    from grainshear.sweep import load_results

    study = tmp_path / "full.toml"
    study.write_text(STUDY)
    with small_disk(tmp_path / "disk", "8m") as disk:
        leave(disk, 300 * 1024)  # fills during the sweep of 18 runs
        out = disk / "sweep"
        stopped_clearly(grainshear("sweep", study, "--out", out, "--workers", 1, "--quiet"))
        no_half_written_file(disk)
        kept = load_results(out)  # the store reads back: every run it had committed
        assert 0 < len(kept) < 18
        free_space(disk)
        res = grainshear("sweep", study, "--out", out, "--workers", 1, "--quiet")
        assert res.returncode == 0, res.stderr
        assert f"{len(kept)} already done, {18 - len(kept)} run now; 18 done" in res.stdout
        after = load_results(out).set_index("task_id")
        assert len(after) == 18
        before = kept.set_index("task_id")
        assert (after.loc[before.index, "gamma_ms"] == before["gamma_ms"]).all()  # kept, not run again
        no_half_written_file(disk)

        # a merge of the finished sweep into a new results directory, on a full disk
        dest = disk / "merged"
        leave(disk, 64 * 1024)
        stopped_clearly(grainshear("merge", dest, out, "--json"))
        assert not dest.exists()  # built beside and moved into place: absent, never half-merged
        no_half_written_file(disk)
        free_space(disk)
        res = grainshear("merge", dest, out, "--json")
        assert res.returncode == 0, res.stderr
        assert json.loads(res.stdout)["added"] == 18
        merged = load_results(dest).set_index("task_id")
        assert (merged.loc[after.index, "gamma_ms"] == after["gamma_ms"]).all()


def test_a_report_on_a_full_disk(tmp_path):
    from grainshear.reproduce import sweep_dir
    from grainshear.study import load_study
    from grainshear.sweep.store import Store

    with small_disk(tmp_path / "disk", "8m") as disk:
        out = disk / "rep"
        os.makedirs(sweep_dir(out, "shear2d"))
        with Store.open(os.path.join(sweep_dir(out, "shear2d"), "sweep.sqlite")) as store:
            store.add_study(load_study("smoke", "shear2d"), store.begin_session(pid=1))
        leave(disk, 40 * 1024)  # the report (partial: no run finished) takes about 70 kB
        args = ("reproduce", "--scale", "smoke", "--geometry", "shear2d", "--report-only", "--out", out)
        stopped_clearly(grainshear(*args, "--quiet"))
        if (out / "report").exists():
            assert "index.html" not in no_half_written_file(out / "report")
        free_space(disk)
        res = grainshear(*args, "--quiet")
        assert res.returncode == 0, res.stderr
        written = no_half_written_file(out / "report")
        assert "index.html" in written and "report.md" in written
