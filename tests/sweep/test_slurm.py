"""``grainshear sweep --slurm``: bad input exits 2 with nothing written (no Slurm needed); and, on a real
one-node Slurm started by tests/slurm/start-slurm.sh, a sweep whose worker job is cancelled with scancel
mid-run completes with every run stored once, the cancelled job replaced by a new submission; SIGTERM to the
sweep cancels its jobs; a worker leaves at its lifetime, before the walltime, and its job is replaced;
``grainshear reproduce --slurm`` asks the same Slurm."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest

from grainshear.cli import main
from grainshear.sweep import SweepSpec, load_results
from grainshear.sweep.slurm import JOB_NAME, OPTIONS, parse_walltime, slurm_cluster, worker_lifetime

from .conftest import ROOT, count_rows, kill_group, sweep_command, wait_for

START_SLURM = os.path.join(ROOT, "tests", "slurm", "start-slurm.sh")
STUDY = "L = [5]\nsigma = [0.1]\nruns = 2\n"


# --- bad input, no Slurm needed ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (["--slurm-option", "queu=short"], ["unknown key 'queu'", "allowed keys: " + ", ".join(OPTIONS)]),
        (["--slurm-option", "short"], ["--slurm-option must be KEY=VALUE"]),
        (["--slurm-option", "cores=two"], ["cores must be an integer >= 1", "'two'"]),
        (["--slurm-option", "cores=0"], ["cores must be an integer >= 1", "0"]),
        (["--slurm-option", "memory=1G", "--slurm-option", "memory=2G"], ["memory given twice"]),
        (["--slurm-jobs", "0"], ["--slurm-jobs must be an integer >= 1 (got 0)"]),
        (["--slurm-option", "walltime=1:2:3:4"], ["walltime must be a Slurm time", "hours:minutes:seconds"]),
        (["--slurm-option", "walltime=00:00:00"], ["walltime must be longer than zero"]),
        (
            ["--slurm-option", "walltime=10:00", "--slurm-option", "lifetime_margin=20"],
            ["lifetime_margin must be", "shorter than the walltime (600 s)"],
        ),
    ],
)
def test_bad_slurm_input_exits_2_and_writes_nothing(tmp_path, capsys, args, said):
    out = tmp_path / "out"
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    assert main(["sweep", str(study), "--out", str(out), "--slurm", *args]) == 2
    err = capsys.readouterr().err
    for text in said:
        assert text in err
    assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == ["study.toml"]


@pytest.mark.parametrize("flag", [["--slurm-jobs", "2"], ["--slurm-option", "cores=2"]])
def test_slurm_flags_need_slurm(tmp_path, capsys, flag):
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    assert main(["sweep", str(study), "--out", str(tmp_path / "out"), *flag]) == 2
    assert "--slurm-jobs and --slurm-option go with --slurm" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_slurm_excludes_workers_and_scheduler(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(study), "--out", str(tmp_path / "out"), "--slurm", "--workers", "2"])
    assert exc.value.code == 2 and "not allowed with argument" in capsys.readouterr().err


def test_without_dask_jobqueue_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask_jobqueue", None)  # what Python does when it is not installed
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    assert main(["sweep", str(study), "--out", str(tmp_path / "out"), "--slurm"]) == 2
    err = capsys.readouterr().err
    assert "--slurm needs the dask-jobqueue package" in err and "pip install 'grainshear[slurm]'" in err
    assert not (tmp_path / "out").exists()


def test_without_sbatch_exits_2_as_a_process(tmp_path):
    pytest.importorskip("dask_jobqueue", reason="dask-jobqueue is not installed (pip install -e '.[test]')")
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    empty = tmp_path / "bin"
    empty.mkdir()
    r = subprocess.run(
        sweep_command(study, "--out", tmp_path / "out", "--slurm"),
        cwd=ROOT,
        env={**os.environ, "PATH": str(empty)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert "--slurm needs Slurm's sbatch" in r.stderr
    assert not (tmp_path / "out").exists()


def test_walltime_and_lifetime():
    assert [parse_walltime(t) for t in ("5", "5:30", "2:00:00", "1-2", "1-2:03", "1-2:03:04")] == [
        300,
        330,
        7200,
        93600,
        93780,
        93784,
    ]
    lifetime, stagger = worker_lifetime(parse_walltime("01:00:00"))
    assert (lifetime, stagger) == (3300, 150)  # leaves 2.5 to 7.5 minutes before the walltime
    assert lifetime + stagger < 3600


# --- a real Slurm -------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def slurm_env():
    """The environment of a command that talks to the one-node Slurm of tests/slurm/start-slurm.sh (started
    here if it is not running; stopped at the end if it was started here); skips, saying why, without it."""
    for cmd in ("sbatch", "squeue", "scancel", "slurmctld", "slurmd", "munged"):
        if shutil.which(cmd) is None:
            pytest.skip(f"{cmd} not found: Slurm is not installed (Debian: apt-get install slurm-wlm munge)")
    pytest.importorskip("dask_jobqueue", reason="dask-jobqueue is not installed (pip install -e '.[test]')")
    r = subprocess.run(["bash", START_SLURM], capture_output=True, text=True, timeout=120)
    if r.returncode != 0:
        pytest.skip(
            f"tests/slurm/start-slurm.sh could not start Slurm (exit {r.returncode}): {r.stderr.strip()}"
        )
    conf = r.stdout.strip().splitlines()[-1].partition("=")[2]
    yield {**os.environ, "SLURM_CONF": conf, "PYTHONPATH": ROOT}
    if r.stdout.startswith("started"):
        subprocess.run(["bash", START_SLURM, "stop"], capture_output=True, timeout=60)


def squeue(env) -> dict:
    """{job id: state} of the grainshear worker jobs in the queue."""
    r = subprocess.run(
        ["squeue", "-h", "-n", JOB_NAME, "-o", "%i %T"], env=env, capture_output=True, text=True, timeout=30
    )
    assert r.returncode == 0, r.stderr
    return dict(line.split() for line in r.stdout.splitlines())


@pytest.mark.slow
@pytest.mark.parametrize("command", ["sweep", "reproduce"])
def test_slurm_refusing_the_job_exits_2(tmp_path, slurm_env, command):
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    argv = {
        "sweep": sweep_command(study, "--out", out),
        "reproduce": [
            sys.executable,
            "-m",
            "grainshear.cli",
            "reproduce",
            "--scale",
            "smoke",
            "--out",
            str(out),
        ],
    }[command]
    r = subprocess.run(
        [*argv, "--slurm", "--slurm-option", "partition=nosuchpartition"],
        cwd=ROOT,
        env=slurm_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert "Slurm refuses the worker job" in r.stderr and "invalid partition" in r.stderr.lower()
    assert not out.exists()
    assert squeue(slurm_env) == {}


@pytest.mark.slow
def test_scancel_of_a_worker_job_mid_sweep(tmp_path, slurm_env):
    # 40 runs of 2D L = 10 at Sigma below the yield stress (a second or two each, none flowing to the strain
    # cap), from 10 preparations: about 30 s on two single-threaded worker jobs
    study = tmp_path / "study.toml"
    study.write_text("L = [10]\nsigma = [0.05, 0.08, 0.11, 0.14]\nruns = 10\nbase_seed = 3\n")
    total = len(SweepSpec.from_toml(study).statepoints())
    out, logs = tmp_path / "out", tmp_path / "logs"
    # a lost worker's job is dropped (and replaced) after distributed.deploy.lost-worker-timeout (15 s by
    # default); 2 s here, so that the replacement comes well before the sweep ends; the workers log at INFO
    # (their address, their registration) into the jobs' stderr
    env = {
        **slurm_env,
        "DASK_DISTRIBUTED__DEPLOY__LOST_WORKER_TIMEOUT": "2s",
        "DASK_LOGGING__DISTRIBUTED": "info",
    }
    assert squeue(env) == {}, "grainshear worker jobs left in the queue by someone else"
    t0 = time.monotonic()
    # with checkpoints, written by the jobs' workers into the results directory (one file system here)
    args = ["--out", out, "--quiet", "--slurm", "--slurm-jobs", "2", "--checkpoint-every", "0.5"]
    for option in ("walltime=00:10:00", f"log_directory={logs}", "interface=lo"):
        args += ["--slurm-option", option]
    # the sweep's output into files (at INFO, Dask's log could fill a pipe)
    with open(tmp_path / "stdout", "w") as stdout_file, open(tmp_path / "stderr", "w") as stderr_file:
        proc = subprocess.Popen(
            sweep_command(study, *args),
            cwd=ROOT,
            env=env,
            stdout=stdout_file,
            stderr=stderr_file,
            start_new_session=True,  # its own process group, for kill_group
        )

    def under_way():
        """The two worker jobs running and some runs stored (or the sweep ended)."""
        if proc.poll() is not None:
            return True
        jobs = squeue(env)
        return list(jobs.values()) == ["RUNNING"] * 2 and count_rows(out) >= 4 and jobs

    try:
        jobs = wait_for(under_way, timeout=120, interval=0.2, what="2 running jobs, 4 stored runs")
        assert proc.poll() is None, (tmp_path / "stderr").read_text()
        first = set(jobs)
        stored_before = count_rows(out)
        victim = min(first, key=int)
        subprocess.run(["scancel", victim], env=env, check=True, timeout=30)
        t_cancel = time.monotonic()
        # a new job is submitted in its place while the sweep runs
        replacement = wait_for(
            lambda: (set(squeue(env)) - first) or proc.poll() is not None,
            timeout=120,
            interval=0.2,
            what="a replacement worker job",
        )
        t_replaced = time.monotonic()
        running_after = sorted(squeue(env))
        proc.wait(timeout=240)
        t_end = time.monotonic()
    finally:
        kill_group(proc)
    stdout, stderr = (tmp_path / "stdout").read_text(), (tmp_path / "stderr").read_text()
    assert proc.returncode == 0, stderr
    assert replacement is not True and len(replacement) == 1, (
        f"no replacement job before the sweep ended: {stdout}"
    )
    (new_job,) = replacement
    assert int(new_job) > max(map(int, first))
    assert stored_before < total, "the sweep had finished before the scancel"
    # every run stored exactly once, none failed; none missing
    df = load_results(out)
    spec_ids = {p.task_id for p in SweepSpec.from_toml(study).statepoints()}
    assert len(df) == total == count_rows(out, "tasks")
    assert df.task_id.is_unique and set(df.task_id) == spec_ids
    assert "failed" not in set(df.status), df[df.status == "failed"].error.tolist()
    assert f"{total} done" in stdout and "0 failed" in stdout
    assert os.listdir(out / "checkpoints") == []  # every run stored: no checkpoint left
    # the replacement job's worker joined the scheduler; its runs are in the table
    logs_of = {job: (logs / f"{JOB_NAME}-{job}.err").read_text() for job in (*first, new_job)}
    address = {
        job: re.search(r"Start worker at:\s+(tcp://\S+)", log).group(1) for job, log in logs_of.items()
    }
    runs_by = {job: int((df.worker == address[job]).sum()) for job in sorted(address, key=int)}
    assert "Registered to" in logs_of[new_job]
    assert runs_by[new_job] >= 1, f"the replacement worker stored no run: {runs_by}"
    assert sum(runs_by.values()) == total
    # the cancelled job was cancelled by Slurm (SIGTERM to its worker); the sweep cancelled the others at its end
    assert f"JOB {victim} ON" in logs_of[victim] and "CANCELLED" in logs_of[victim]
    wait_for(lambda: squeue(env) == {}, timeout=60, interval=0.5, what="the worker jobs to leave the queue")
    submissions = {int(k): int(v) for k, v in df.attempts.value_counts().items()}
    print(
        f"\nSlurm jobs {sorted(first, key=int)}; scancel {victim} after {stored_before} of {total} runs; "
        f"replacement job {new_job} (queue then: {running_after}); runs stored by each job's worker: "
        f"{runs_by}; {len(df)} runs stored once each, submissions per run {submissions}; "
        f"scancel at {t_cancel - t0:.0f} s, replacement in the queue at {t_replaced - t0:.0f} s, "
        f"the sweep's end at {t_end - t0:.0f} s"
    )


@pytest.mark.slow
def test_sigterm_stops_the_sweep_and_cancels_its_jobs(tmp_path, slurm_env):
    study = tmp_path / "study.toml"
    study.write_text("L = [10]\nsigma = [0.05, 0.08, 0.11, 0.14]\nruns = 10\nbase_seed = 4\n")
    out = tmp_path / "out"
    assert squeue(slurm_env) == {}, "grainshear worker jobs left in the queue by someone else"
    args = ["--out", out, "--quiet", "--slurm", "--slurm-jobs", "2"]
    for option in (f"log_directory={tmp_path / 'logs'}", "interface=lo"):
        args += ["--slurm-option", option]
    with open(tmp_path / "stderr", "w") as stderr_file:
        proc = subprocess.Popen(
            sweep_command(study, *args),
            cwd=ROOT,
            env=slurm_env,
            stdout=subprocess.DEVNULL,
            stderr=stderr_file,
            start_new_session=True,
        )

    def under_way():
        """The two worker jobs in the queue and a run stored (or the sweep ended)."""
        if proc.poll() is not None:
            return True
        jobs = squeue(slurm_env)
        return len(jobs) == 2 and count_rows(out) >= 1 and jobs

    try:
        jobs = wait_for(under_way, timeout=120, interval=0.2, what="2 worker jobs and a stored run")
        assert proc.poll() is None, (tmp_path / "stderr").read_text()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 130, (tmp_path / "stderr").read_text()
    finally:
        kill_group(proc)
    assert "interrupted; the finished runs are in" in (tmp_path / "stderr").read_text()
    assert 1 <= count_rows(out) < 40
    assert not set(jobs) & set(squeue(slurm_env)), "the sweep left its worker jobs in the queue"


@pytest.mark.slow
def test_a_worker_leaves_at_its_lifetime_and_its_job_is_replaced(tmp_path, slurm_env, monkeypatch):
    import dask

    for key in ("SLURM_CONF", "PYTHONPATH"):
        monkeypatch.setenv(key, slurm_env[key])
    monkeypatch.setenv("DASK_LOGGING__DISTRIBUTED", "info")  # the job's worker logs why it closes
    logs = tmp_path / "logs"
    assert squeue(slurm_env) == {}, "grainshear worker jobs left in the queue by someone else"
    # walltime 1 minute, margin 45 s: the worker leaves 15 +- 7 s after it starts, its job 35 s or more
    # before Slurm's time limit
    with dask.config.set({"distributed.deploy.lost-worker-timeout": "2s"}):
        cluster = slurm_cluster(
            jobs=1, walltime="1", lifetime_margin="0:45", log_directory=str(logs), interface="lo"
        )
        try:
            t0 = time.monotonic()
            (job,) = wait_for(lambda: squeue(slurm_env), timeout=60, interval=0.2, what="the worker job")
            (new_job,) = wait_for(
                lambda: set(squeue(slurm_env)) - {job}, timeout=60, interval=0.2, what="a replacement job"
            )
            wait_for(
                lambda: job not in squeue(slurm_env), timeout=30, interval=0.2, what="the first job's end"
            )
            t_gone = time.monotonic() - t0
        finally:
            cluster.close()
    log = (logs / f"{JOB_NAME}-{job}.err").read_text()
    assert "Reason: worker-lifetime-reached" in log
    # its job ended long before the walltime (cancelled by dask-jobqueue once the worker had left), not by
    # Slurm's time limit
    assert "DUE TO TIME LIMIT" not in log
    assert t_gone < 50 and int(new_job) > int(job)
    wait_for(lambda: squeue(slurm_env) == {}, timeout=60, interval=0.5, what="the jobs to leave the queue")
    print(
        f"\njob {job} left at its lifetime; gone from the queue {t_gone:.0f} s after submission; replaced by {new_job}"
    )
