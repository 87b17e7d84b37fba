"""The progress bar: what it shows, and that the CLI draws it on a terminal (a real pty) and only there."""

import io
import os
import pty
import subprocess

from grainshear.sweep import ProgressBar, SweepProgress
from grainshear.sweep.progress import format_seconds

from .conftest import ROOT, sweep_command


def test_render():
    p = SweepProgress(
        total=20,
        skipped=2,
        done=9,
        censored=3,
        failed=1,
        running=2,
        pending=8,
        elapsed=10.0,
        rate=0.7,
        eta=11.4,
    )
    text = ProgressBar(io.StringIO(), width=10).render(p)
    assert text.startswith("[#####.....] 10/20")
    for part in ("done 9", "failed 1", "censored 3", "running 2", "0.7 runs/s", "ETA 0:00:11"):
        assert part in text
    assert format_seconds(None) == "--:--" and format_seconds(3725) == "1:02:05"
    stream = io.StringIO()
    ProgressBar(stream)(SweepProgress(20, 0, 20, 0, 0, 0, 0, 5.0, 4.0, 0.0, finished=True))
    assert stream.getvalue().startswith("\r[") and stream.getvalue().endswith("\n")


def test_cli_draws_the_bar_on_a_terminal(write_study, tmp_path):
    study = write_study(L=(5,), sigma=(0.1,), runs=2)
    master, slave = pty.openpty()
    try:
        r = subprocess.run(
            sweep_command(study, "--out", tmp_path / "out", "--workers", "1"),
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=slave,
            text=True,
            timeout=300,
        )
        os.close(slave)
        slave = None
        chunks = []
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:  # the pty is drained and closed
                break
            if not data:
                break
            chunks.append(data)
    finally:
        if slave is not None:
            os.close(slave)
        os.close(master)
    assert r.returncode == 0
    err = b"".join(chunks).decode(errors="replace")
    assert "\r[" in err and "2/2" in err and "done 2" in err and "ETA" in err
