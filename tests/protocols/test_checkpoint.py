"""Checkpoints inside a stage: a run killed with a real SIGKILL and resumed ends bit for bit as an uninterrupted
one, in 2D, 3D and the riverbed; a checkpoint that is truncated, corrupted or of another run is not used."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from grainshear.params import fast_settings, params_from_dict
from grainshear.protocols import iter_prepare, iter_shear, prepare_packing, run_once, shear_to_ms
from grainshear.protocols.checkpoint import Checkpoint, CheckpointWarning, read_meta
from grainshear.protocols.stages import drain

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

#: runs that flow to their cap after ~1-2 s of steps (long enough to be killed mid-way), by geometry
FLOWING = {
    "2d": {"geometry": "shear", "dim": 2, "L": 8, "sigma": 0.3, "strain_cap": 10.0},
    "3d": {
        "geometry": "shear",
        "dim": 3,
        "L": 4,
        "sigma": 0.5,
        "strain_cap": 30.0,
        **fast_settings("shear", 3),
    },
    "riverbed": {"geometry": "riverbed", "L": 20, "sigma": 0.8, "delta_cap": 200.0},
    # frictional grains with the fast settings (FIRE finish): rotations, stretches and the finish's state
    "friction-fast": {
        "geometry": "shear",
        "dim": 2,
        "L": 8,
        "sigma": 0.8,
        "strain_cap": 10.0,
        "friction": 0.3,
        **fast_settings("shear", 2),
    },
}


def _flags(d: dict) -> list:
    out = []
    for k, v in d.items():
        out += [f"--{k.replace('_', '-')}", str(v)]
    return out


def _same_packing(a, b) -> None:
    for name in ("pos", "vel", "image", "plate_pos", "plate_vel", "diam", "omega", "theta"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(FLOWING))
def test_a_run_killed_with_sigkill_resumes_bit_for_bit(case, tmp_path):
    from grainshear.model.state import Packing

    d = FLOWING[case]
    ref = run_once(params_from_dict(d), 2)
    assert ref.censored  # it flows to its cap: a long run
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "grainshear.cli", "run", *_flags(d), "--seed", "2", "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--checkpoint-every", "0.05", "--quiet"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    ckpt = out / "checkpoint-shear.npz"
    deadline = time.monotonic() + 120
    while not ckpt.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    assert not (out / "result.json").exists()
    saved = read_meta(ckpt)
    assert saved is not None and saved["stage"] == "shear" and saved["step"] > 0

    done = subprocess.run(
        [sys.executable, "-m", "grainshear.cli", "run", "--resume", str(out), "--json", "--quiet"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    res = json.loads(done.stdout)
    # resumed from the checkpoint: only the steps after it were computed again
    assert 0 < res["resumed_from"] < res["steps"]
    assert res["value"] == ref.value and res["steps"] == ref.steps and res["status"] == str(ref.status)
    assert res["prepare_steps"] == ref.prepare_steps
    _same_packing(Packing.from_npz(out / "final.npz"), ref.final)
    # finished: the checkpoints and the resume settings are gone, the results are there
    assert sorted(os.listdir(out)) == ["final.npz", "initial.npz", "result.json"]


def _interrupted(gen, blocks: int):
    """Advance a stage generator by ``blocks`` blocks and drop it (as a killed process would)."""
    for _ in range(blocks):
        next(gen)
    gen.close()


def test_an_interrupted_preparation_continues_bit_for_bit(tmp_path):
    p = params_from_dict({"geometry": "shear", "dim": 2, "L": 8, "sigma": 0.1})
    ref = drain(iter_prepare(p, 4, block_steps=5000))
    path = tmp_path / "prep.npz"
    _interrupted(iter_prepare(p, 4, block_steps=5000, checkpoint=Checkpoint(path, every_steps=1)), 10)
    assert read_meta(path)["step"] == 45_000  # saved after each block but the last one yielded
    res = drain(iter_prepare(p, 4, block_steps=5000, checkpoint=Checkpoint(path, every_steps=10**9)))
    assert res.resumed_from == 45_000 and res.steps == ref.steps and res.converged
    _same_packing(res.packing, ref.packing)


@pytest.fixture(scope="module")
def prepared():
    p = params_from_dict({"geometry": "shear", "dim": 2, "L": 7, "sigma": 0.12, **fast_settings("shear", 2)})
    prep = prepare_packing(p, 1)
    ref = shear_to_ms(prep.packing, p, seed=1)
    return p, prep.packing, ref


def _checkpoint_mid_run(p, packing, path, seed=1):
    _interrupted(
        iter_shear(packing, p, seed=seed, block_steps=2000, checkpoint=Checkpoint(path, every_steps=1)), 3
    )
    assert read_meta(path)["step"] == 4000


def _spoil_truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _spoil_flip(path):
    data = bytearray(path.read_bytes())
    k = len(data) // 2
    data[k : k + 8] = bytes(255 - b for b in data[k : k + 8])
    path.write_bytes(bytes(data))


def _spoil_empty(path):
    path.write_bytes(b"")


@pytest.mark.parametrize(
    "spoil", [_spoil_truncate, _spoil_flip, _spoil_empty], ids=["truncated", "flipped", "empty"]
)
def test_a_damaged_checkpoint_is_detected_and_the_run_starts_over(prepared, tmp_path, spoil):
    p, packing, ref = prepared
    path = tmp_path / "c.npz"
    _checkpoint_mid_run(p, packing, path)
    spoil(path)
    with pytest.warns(CheckpointWarning, match="unreadable"):
        res = drain(
            iter_shear(packing, p, seed=1, block_steps=2000, checkpoint=Checkpoint(path, every_seconds=1e9))
        )
    assert res.resumed_from is None  # from the Sigma = 0 packing
    assert res.value == ref.value and res.steps == ref.steps
    _same_packing(res.final, ref.final)


def test_a_checkpoint_of_another_run_is_not_used(prepared, tmp_path):
    p, packing, ref = prepared
    path = tmp_path / "c.npz"
    _checkpoint_mid_run(p, packing, path, seed=99)  # the same packing, recorded as another seed's run
    with pytest.warns(CheckpointWarning, match="another run"):
        res = drain(
            iter_shear(packing, p, seed=1, block_steps=2000, checkpoint=Checkpoint(path, every_seconds=1e9))
        )
    assert res.resumed_from is None and res.value == ref.value and res.steps == ref.steps


def test_a_checkpoint_is_written_atomically_and_only_between_blocks(prepared, tmp_path):
    p, packing, ref = prepared
    ck = Checkpoint(tmp_path / "c.npz", every_steps=4000)
    res = drain(iter_shear(packing, p, seed=1, block_steps=2000, checkpoint=ck))
    assert res.value == ref.value and res.steps == ref.steps  # saving changes nothing
    assert ck.written >= ref.steps // 8000  # about every second block, none after the last
    assert os.listdir(tmp_path) == ["c.npz"]  # no temporary file left


def test_the_temporary_of_a_save_killed_mid_write_goes_with_the_checkpoint(tmp_path):
    # a process dies inside its atomic write (os._exit skips every finally, as SIGKILL does): its temporary
    # file stays beside the checkpoint until the run that owns the checkpoint clears it
    path = tmp_path / "checkpoint-shear.npz"
    code = (
        "import os, sys\nfrom grainshear.atomic import atomic_path\n"
        "with atomic_path(sys.argv[1]) as tmp:\n    open(tmp, 'wb').write(b'half')\n    os._exit(9)\n"
    )
    r = subprocess.run([sys.executable, "-c", code, str(path)], cwd=ROOT, timeout=60)
    assert r.returncode == 9
    (left,) = os.listdir(tmp_path)
    assert left.startswith(".checkpoint-shear.tmp") and left.endswith(".npz")
    (tmp_path / ".checkpoint-prepare.tmp1.npz").write_bytes(b"another file's")  # not this checkpoint's
    ck = Checkpoint(path, every_seconds=1.0)
    ck.clear()
    assert os.listdir(tmp_path) == [".checkpoint-prepare.tmp1.npz"]


def test_checkpoint_settings_are_checked():
    with pytest.raises(ValueError, match="every_seconds"):
        Checkpoint("c.npz", every_seconds=0)
    with pytest.raises(ValueError, match="every_steps"):
        Checkpoint("c.npz", every_steps=-1)
    with pytest.raises(ValueError, match="margin"):
        Checkpoint("c.npz", margin=-1.0)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--L", "5", "--sigma", "0.1", "--checkpoint-every", "0", "--out", "{d}/x"],
            "--checkpoint-every must",
        ),
        (["--L", "5", "--sigma", "0.1", "--checkpoint-every", "5"], "needs --out"),
        (["--resume", "{d}/nothing"], "holds no run to resume"),
        (["--resume", "{d}/x", "--sigma", "0.2"], "drop --sigma"),
    ],
)
def test_bad_checkpoint_flags_exit_2_and_write_nothing(tmp_path, args, message):
    argv = [a.replace("{d}", str(tmp_path)) for a in args]
    r = subprocess.run(
        [sys.executable, "-m", "grainshear.cli", "run", *argv], cwd=ROOT, capture_output=True, text=True
    )
    assert r.returncode == 2, r.stderr
    assert message in r.stderr
    assert os.listdir(tmp_path) == []
