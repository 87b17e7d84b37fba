"""Every sub-command under bad input: exit status 2, one line on stderr naming the argument, no traceback, and
the file system left as it was.

The inputs are generated, not hand-picked one by one: out-of-range values from each model parameter's own
rule (its lower and upper bounds, NaN, infinities, a wrong type), the same families for every numeric option
of every command, every kind of broken file (missing, empty, truncated, garbage, foreign, a directory) for
every file argument, every kind of broken directory for every directory argument, outputs that cannot be
written (under a regular file; an immutable directory where ``chattr +i`` works), and conflicting options.
The commands are called in-process (``main(argv)``); a few cases run as real processes to check the real
exit status.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys

import pytest

from grainshear.cli import COMMANDS, main
from grainshear.params import GEOMETRIES, params_class
from grainshear.params.checks import Choice, Int, Real
from grainshear.sweep import SweepSpec
from grainshear.sweep.store import Store
from tests.conftest import DATA

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKING = os.path.join(DATA, "lammps-crosscheck", "2d_L7_seed1.npz")
STUDY = 'name = "b"\ngeometry = "shear"\ndim = 2\nL = [5, 6]\nsigma = [0.1, 0.2]\nruns = 2\n'


# ---------------------------------------------------------------- the sandbox: inputs, and where outputs go
@pytest.fixture(scope="module")
def box(tmp_path_factory):
    """A directory of good and broken inputs; every case's outputs are aimed inside it."""
    d = tmp_path_factory.mktemp("bad")
    shutil.copy(PACKING, d / "good.npz")
    (d / "study.toml").write_text(STUDY)
    sweep = d / "sweep"
    sweep.mkdir()
    with Store.open(sweep / "sweep.sqlite") as store:  # a registered study, every run pending
        store.add_study(SweepSpec.from_toml(d / "study.toml"), store.begin_session(pid=1))
    good = (d / "good.npz").read_bytes()
    files = {
        "empty": b"",
        "truncated": good[: len(good) // 2],
        "garbage": bytes(range(256)) * 8,
        "text": b"not, a, packing\n1, 2, 3\n",
    }
    for name, data in files.items():
        for ext in (".npz", ".toml", ".csv"):
            (d / f"{name}{ext}").write_bytes(data)
    (d / "truncated.toml").write_text(STUDY[: len(STUDY) // 2])
    (d / "foreign.toml").write_text("[tool.black]\nline-length = 88\n")  # valid TOML, not a study
    (d / "foreign.csv").write_text("a,b,c\n1,2,3\n4,5,6\n")  # a CSV of the wrong columns
    (d / "foreign.npz").write_bytes(_npz_of_other_arrays(d))
    (d / "a_dir.npz").mkdir()
    (d / "a_dir.toml").mkdir()
    (d / "a_dir.csv").mkdir()
    (d / "empty_dir").mkdir()
    for name in ("empty", "garbage", "truncated"):
        bad = d / f"store_{name}"
        bad.mkdir()
        data = {"empty": b"", "garbage": files["garbage"]}.get(name)
        if data is None:
            data = (sweep / "sweep.sqlite").read_bytes()[:1000]
        (bad / "sweep.sqlite").write_bytes(data)
    (d / "a_file").write_text("a regular file\n")
    frozen = d / "frozen"
    frozen.mkdir()
    immutable = subprocess.run(["chattr", "+i", str(frozen)], capture_output=True, check=False)
    d_info = {"root": d, "frozen": immutable.returncode == 0}
    yield d_info
    if d_info["frozen"]:
        subprocess.run(["chattr", "-i", str(frozen)], check=False)


def _npz_of_other_arrays(d) -> bytes:
    import numpy as np

    path = d / ".tmp_other.npz"
    np.savez(path, x=np.arange(3), y=np.ones((2, 2)))
    data = path.read_bytes()
    path.unlink()
    return data


def _snapshot(root) -> dict:
    """Every path under ``root`` with a digest of each file's bytes."""
    out = {}
    for here, dirs, files in os.walk(root):
        for name in dirs:
            out[os.path.relpath(os.path.join(here, name), root)] = "dir"
        for name in files:
            path = os.path.join(here, name)
            with open(path, "rb") as fh:
                out[os.path.relpath(path, root)] = hashlib.sha1(fh.read()).hexdigest()
    return out


def _call(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        return int(exc.code)


def check_refused(box, capsys, argv, word) -> None:
    """``grainshear ARGV`` exits 2, says one line naming ``word``, prints no traceback, writes nothing."""
    root = box["root"]
    argv = [a.format(d=root) for a in argv]
    capsys.readouterr()
    before = _snapshot(root)
    rc = _call(argv)
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, f"{argv}: exit {rc}\n{err}"
    assert "Traceback" not in err and len(lines) == 1, f"{argv}: not one line:\n{err}"
    words = (word,) if isinstance(word, str) else word
    named = any(w.lower() in lines[0].lower() for w in words)
    assert "error" in lines[0] and named, f"{argv}: none of {words} named: {err}"
    assert out == "", f"{argv}: printed {out!r}"
    assert _snapshot(root) == before, f"{argv}: the file system changed"


# ------------------------------------------------------------------------------ generated number cases
#: a value of each wrong type, for any numeric option
WRONG_TYPE = ("abc", "", "1,5", "0x")


def bad_values(rule) -> list[str]:
    """Values outside a parameter rule: past each bound, NaN and the infinities (rules take finite reals
    only), huge values where bounded, and values of the wrong type."""
    if isinstance(rule, Choice):
        return ["no-such-choice", "", rule.choices[0].upper() + "x"]
    out: list[str] = []
    if isinstance(rule, Int):
        if rule.lo is not None:
            out += [str(rule.lo - 1), str(rule.lo - 10**6)]
        if rule.hi is not None:
            out += [str(rule.hi + 1), str(10**30)]
        return [*out, "1.5", "nan", *WRONG_TYPE]
    assert isinstance(rule, Real)
    if rule.lo is not None:
        out += [repr(float(rule.lo) if rule.lo_open else rule.lo - max(1.0, abs(rule.lo))), "-1e308"]
    if rule.hi is not None:
        out += [repr(float(rule.hi) if rule.hi_open else rule.hi + max(1.0, abs(rule.hi))), "1e308"]
    return [*out, "nan", "inf", "-inf", *WRONG_TYPE]


def _param_cases():
    """(geometry, flag, value, name) for every checked model parameter of every geometry."""
    seen = set()
    for geometry in GEOMETRIES:
        for f in params_class(geometry).checked_fields():
            rule = f.metadata["check"]
            if not isinstance(rule, (Real, Int, Choice)):
                continue
            for v in bad_values(rule):
                key = (f.name, v)
                if key in seen:
                    continue
                seen.add(key)
                yield geometry, f"--{f.name.replace('_', '-')}", v, f.name


PARAM_CASES = list(_param_cases())


@pytest.mark.parametrize(
    ("geometry", "flag", "value", "name"), PARAM_CASES, ids=[f"{c[1]}={c[2]}" for c in PARAM_CASES]
)
def test_run_refuses_every_out_of_range_model_parameter(box, capsys, geometry, flag, value, name):
    argv = ["run", "--geometry", geometry, "--out", "{d}/never", f"{flag}={value}"]
    if flag != "--sigma":
        argv += ["--sigma", "0.1"]
    if flag != "--L":
        argv += ["--L", "5" if geometry == "shear" else "20"]
    check_refused(box, capsys, argv, (flag, name))  # argparse names the flag, the parameter's rule its name


#: (command argv with a good context, option, bad values, word the message must name)
NEGATIVE = ("-1", "-1e308", "nan", "-inf")
NON_POSITIVE = ("0", *NEGATIVE)
NOT_FINITE = ("nan", "inf", "-inf")
NUMBER_CASES = [
    (["run", "--L", "5", "--sigma", "0.1", "--out", "{d}/never"], "--seed", ("-1", "1.5", *WRONG_TYPE)),
    (["run", "--L", "5", "--sigma", "0.1", "--out", "{d}/never"], "--checkpoint-every", NON_POSITIVE),
    (["run", "--L", "5", "--sigma", "0.1", "--out", "{d}/never"], "--frames-every-steps", ("0", "-1", "x")),
    (["run", "--L", "5", "--sigma", "0.1", "--out", "{d}/never"], "--frames-every-strain", NON_POSITIVE),
    (["run", "--L", "5", "--sigma", "0.1", "--out", "{d}/never"], "--dim", ("1", "4", "0", "-2", "2.5")),
    (["sweep", "{d}/study.toml", "--out", "{d}/never"], "--workers", ("0", "-1", "1.5", *WRONG_TYPE)),
    (["sweep", "{d}/study.toml", "--out", "{d}/never"], "--retries", ("-1", "x")),
    (["sweep", "{d}/study.toml", "--out", "{d}/never"], "--checkpoint-every", NON_POSITIVE),
    (["sweep", "{d}/study.toml", "--out", "{d}/never"], "--bundle-seconds", NON_POSITIVE),
    (["sweep", "{d}/study.toml", "--out", "{d}/never"], "--handback-margin", NEGATIVE),
    (["reproduce", "--scale", "smoke", "--out", "{d}/never"], "--workers", ("0", "-1", "x")),
    (["reproduce", "--scale", "smoke", "--out", "{d}/never"], "--friction", (*NEGATIVE, "inf")),
    (["reproduce", "--scale", "smoke", "--out", "{d}/never"], "--checkpoint-every", NON_POSITIVE),
    (["reproduce", "--out", "{d}/never"], "--scale", ("tiny", "", "SMOKE")),
    (["fit", "{d}/foreign.csv", "--out", "{d}/never"], "--bootstrap", ("-1", "x")),
    (["measure", "{d}/good.npz"], "--min-force", (*NEGATIVE, "inf", "x")),
    (["plan", "{d}/study.toml"], "--draws", ("1", "0", "-5", "x")),
    (["plan", "{d}/study.toml"], "--level", ("0", "1", "-0.5", "2", *NOT_FINITE, "x")),
    (["plan", "{d}/study.toml"], "--seed", ("-1", "x")),
    (["plan", "{d}/study.toml"], "--workers", ("0", "-1")),
    (["plan", "{d}/study.toml"], "--budget", (*NON_POSITIVE, "inf", "x")),
    (["show", "{d}/good.npz", "--out", "{d}/never.png"], "--dpi", (*NON_POSITIVE, "x")),
    (["show", "{d}/good.npz", "--out", "{d}/never.png"], "--width", (*NON_POSITIVE, "x")),
    (["show", "{d}/good.npz", "--out", "{d}/never.png"], "--png-colors", ("1", "0", "257", "-3", "x")),
    (["movie", "{d}/empty_dir", "--out", "{d}/never.gif"], "--fps", ("x",)),
    (["export", "{d}/sweep"], "--format", ("xlsx", "", "CSV")),
]
NUMBER_PARAMS = [(argv, flag, v) for argv, flag, values in NUMBER_CASES for v in values]


@pytest.mark.parametrize(
    ("argv", "flag", "value"), NUMBER_PARAMS, ids=[f"{a[0]}{f}={v}" for a, f, v in NUMBER_PARAMS]
)
def test_every_numeric_option_refuses_bad_numbers(box, capsys, argv, flag, value):
    check_refused(box, capsys, [*argv, f"{flag}={value}"], flag.lstrip("-").split("-")[0])


# ------------------------------------------------------------------------------ generated file cases
BROKEN_FILES = ("missing", "empty", "truncated", "garbage", "text", "foreign", "a_dir")


def _file(kind, ext) -> str:
    return "{d}/" + ("no_such" if kind == "missing" else kind) + ext


#: (argv with FILE for the file argument, its extension, word the message must name)
FILE_ARGS = [
    (["run", "--from", "FILE", "--sigma", "0.1", "--out", "{d}/never"], ".npz", "from"),
    (["measure", "FILE"], ".npz", "PACKING"),
    (["export", "FILE", "-o", "{d}/never.xyz"], ".npz", "packing"),
    (["show", "FILE", "--out", "{d}/never.png"], ".npz", "FILE"),
    (["show", "FILE", "--out", "{d}/never.png"], ".csv", "FILE"),
    (["sweep", "FILE", "--out", "{d}/never"], ".toml", "toml"),
    (["plan", "FILE"], ".toml", "toml"),
    (["fit", "FILE", "--out", "{d}/never"], ".csv", "csv"),
    (["merge", "{d}/never", "FILE"], ".csv", "FILE"),
    (["merge", "{d}/never", "FILE"], ".npz", "FILE"),
    (["merge", "{d}/never", "{d}/foreign.csv", "--study", "FILE"], ".toml", "FILE"),
]
FILE_CASES = [
    (argv, ext, kind, word)
    for argv, ext, word in FILE_ARGS
    for kind in BROKEN_FILES
    if not (kind == "text" and ext == ".csv")  # text is a (wrong) CSV: "foreign" covers it
]


@pytest.mark.parametrize(
    ("argv", "ext", "kind", "word"),
    FILE_CASES,
    ids=[f"{a[0]}{'-from' if '--from' in a else ''}{e}-{k}" for a, e, k, _ in FILE_CASES],
)
def test_every_file_argument_refuses_broken_files(box, capsys, argv, ext, kind, word):
    path = _file(kind, ext)
    argv = [path if a == "FILE" else a for a in argv]
    check_refused(box, capsys, argv, _words(argv[0], word, path))


def _words(command, word, path) -> tuple:
    """The message names the argument or the path given (either tells the user which input is wrong); the
    fit's says which table columns it needs (grainshear/commands/fit.py, another room's)."""
    words = (os.path.basename(path),) if word == "FILE" else (word, os.path.basename(path))
    return (*words, "table") if command == "fit" else words


BROKEN_DIRS = ("missing", "a_file", "empty_dir", "store_empty", "store_garbage", "store_truncated")
DIR_ARGS = [
    (["status", "DIR"], "DIR"),
    (["export", "DIR", "-o", "{d}/never.csv"], "DIR"),
    (["fit", "DIR", "--out", "{d}/never"], "DIR"),
    (["plan", "{d}/study.toml", "--from", "DIR"], "DIR"),
    (["reproduce", "--scale", "smoke", "--report-only", "--out", "DIR"], "DIR"),
    (["run", "--resume", "DIR"], "DIR"),
    (["movie", "DIR", "--out", "{d}/never.gif"], "DIR"),
    (["merge", "{d}/never", "DIR"], "DIR"),
]
DIR_CASES = [
    (argv, kind, word)
    for argv, word in DIR_ARGS
    for kind in BROKEN_DIRS
    if not (argv[0] == "reproduce" and kind == "a_file")  # a file as --out: the output cases have it
]


@pytest.mark.parametrize(
    ("argv", "kind", "word"), DIR_CASES, ids=[f"{a[0]}-{'-'.join(a[1:2])}-{k}" for a, k, _ in DIR_CASES]
)
def test_every_directory_argument_refuses_broken_directories(box, capsys, argv, kind, word):
    path = "{d}/" + ("no_such_dir" if kind == "missing" else kind)
    words = (os.path.basename(path), "table") if argv[0] == "fit" else os.path.basename(path)
    check_refused(box, capsys, [path if a == "DIR" else a for a in argv], words)


# ------------------------------------------------------------------------------ outputs
#: (argv with OUT for the output, "dir" or "file", the output's extension)
OUTPUTS = [
    (["run", "--L", "5", "--sigma", "0.1", "--out", "OUT"], "dir", ""),
    (["sweep", "{d}/study.toml", "--out", "OUT"], "dir", ""),
    (["reproduce", "--scale", "smoke", "--geometry", "shear2d", "--out", "OUT"], "dir", ""),
    (["merge", "OUT", "{d}/sweep"], "dir", ""),
    (["merge", "{d}/never", "{d}/sweep", "--other-study", "OUT"], "dir", ""),
    (["export", "{d}/sweep", "-o", "OUT"], "file", ".csv"),
    (["export", "{d}/good.npz", "-o", "OUT"], "file", ".xyz"),
    (["show", "{d}/good.npz", "--out", "OUT"], "file", ".png"),
    (["plan", "{d}/study.toml", "--target", "nu=0.3", "--write-study", "OUT"], "file", ".toml"),
]
OUT_KINDS = ("under_a_file", "frozen", "a_file_for_a_dir", "a_dir_for_a_file", "missing_parent")
OUT_CASES = [
    (argv, what, ext, kind)
    for argv, what, ext in OUTPUTS
    for kind in OUT_KINDS
    if not (what == "dir" and kind in ("a_dir_for_a_file", "missing_parent"))  # a missing DIR is created
    and not (what == "file" and kind == "a_file_for_a_dir")
]


@pytest.mark.parametrize(
    ("argv", "what", "ext", "kind"),
    OUT_CASES,
    ids=[f"{a[0]}{e}-{k}" for a, _, e, k in OUT_CASES],
)
def test_every_output_that_cannot_be_written_is_refused(box, capsys, argv, what, ext, kind):
    if kind == "frozen" and not box["frozen"]:
        pytest.skip("chattr +i does not work here (not root, or a file system without attributes)")
    out = {
        "under_a_file": "{d}/a_file/sub" + ext,  # ENOTDIR: a regular file where a directory must be
        "frozen": "{d}/frozen/sub" + ext,  # an immutable directory: even root cannot write in it
        "a_file_for_a_dir": "{d}/a_file",
        "a_dir_for_a_file": "{d}/empty_dir",
        "missing_parent": "{d}/no_such_dir/sub" + ext,
    }[kind]
    check_refused(box, capsys, [out if a == "OUT" else a for a in argv], out.split("/")[1])


# ------------------------------------------------------------------------------ conflicting options
CONFLICTS = [
    (["run", "--from", "{d}/good.npz", "--prepare-only", "--out", "{d}/never"], "prepare-only"),
    (["run", "--L", "5", "--sigma", "0.1", "--frames-every-steps", "100"], "--out"),
    (["run", "--L", "5", "--prepare-only", "--frames-every-steps", "100", "--out", "{d}/never"], "prepare"),
    (["run", "--L", "5", "--sigma", "0.1", "--checkpoint-every", "5"], "--out"),
    (["run", "--resume", "{d}/sweep", "--sigma", "0.2"], "--sigma"),
    (["run", "--from", "{d}/good.npz", "--sigma", "0.1", "--L", "9", "--out", "{d}/never"], "--L"),
    (
        [
            "run",
            "--L",
            "5",
            "--sigma",
            "0.1",
            "--protocol",
            "incremental",
            "--sigma-step",
            "0.01",
            "--log",
            "{d}/x.csv",
        ],
        "--log",
    ),
    (["run", "--L", "5", "--out", "{d}/never"], "--sigma"),
    (
        ["sweep", "{d}/study.toml", "--out", "{d}/never", "--workers", "1", "--scheduler", "tcp://x:1"],
        "workers",
    ),
    (["sweep", "{d}/study.toml", "--out", "{d}/never", "--batch-size", "4"], "batch"),
    (["sweep", "{d}/study.toml", "--out", "{d}/never", "--slurm-jobs", "4"], "slurm"),
    (["sweep", "{d}/study.toml"], "--out"),
    (["reproduce", "--out", "{d}/never"], "--scale"),
    (["reproduce", "--scale", "smoke"], "--out"),
    (["plan", "{d}/study.toml", "--target", "nu=0.3", "--budget", "10"], "--budget"),
    (["plan", "{d}/study.toml", "--write-study", "{d}/never.toml"], "--write-study"),
    (["plan", "{d}/study.toml", "--target", "nonsense"], "target"),
    (["export", "{d}/sweep", "--format", "extxyz"], "format"),
    (["export", "{d}/good.npz", "--format", "csv"], "format"),
    (["export", "{d}/sweep", "--format", "parquet", "-o", "-"], "stdout"),
    (["show", "{d}/good.npz", "--out", "{d}/never.pdf", "--png-colors", "16"], "png-colors"),
    (["show", "{d}/good.npz", "--out", "{d}/good.npz"], "--out"),
    (["show", "{d}/good.npz", "--out", "{d}/never.docx"], "--out"),
    (["merge", "{d}/sweep", "{d}/sweep"], "DEST itself"),
    (["merge", "{d}/never"], "SOURCE"),
    (["fit", "{d}/foreign.csv", "--compare", "nu=1"], "compare"),
    (["fit", "{d}/foreign.csv", "--omega", "-1"], "omega"),
    (["fit", "{d}/foreign.csv", "--u-max", "-1"], "u_max"),
]


@pytest.mark.parametrize(("argv", "word"), CONFLICTS, ids=[" ".join(a[:1] + a[-2:]) for a, _ in CONFLICTS])
def test_conflicting_or_missing_options_are_refused(box, capsys, argv, word):
    check_refused(box, capsys, argv, word)


def test_the_matrix_covers_every_sub_command():
    named = {c[0][0] for c in NUMBER_CASES} | {a[0] for a, *_ in FILE_ARGS} | {a[0] for a, _ in DIR_ARGS}
    named |= {a[0] for a, *_ in OUTPUTS} | {a[0] for a, _ in CONFLICTS}
    assert named == set(COMMANDS)


# ------------------------------------------------------------------------------ internal errors
def test_an_internal_error_is_one_line_and_its_traceback_only_with_verbose(box, capsys, monkeypatch):
    import grainshear.commands.status as status

    def broken(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(status, "point_summary", lambda d: broken(d), raising=False)
    monkeypatch.setattr("grainshear.sweep.point_summary", lambda d: broken(d))
    d = str(box["root"] / "sweep")
    assert main(["status", d]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "internal error: ZeroDivisionError: a bug" in err and "--verbose" in err
    assert main(["--verbose", "status", d]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "ZeroDivisionError" in err


# ------------------------------------------------------------------------------ the real exit status
@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--L", "5", "--sigma", "nan", "--out", "{d}/never"],
        ["measure", "{d}/foreign.csv"],
        ["fit", "{d}/empty_dir"],
        ["run", "--L", "x"],
    ],
)
def test_the_process_exits_2_with_one_line(box, argv):
    env = {**os.environ, "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    before = _snapshot(box["root"])
    res = subprocess.run(
        [sys.executable, "-m", "grainshear.cli", *[a.format(d=box["root"]) for a in argv]],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert res.returncode == 2 and res.stdout == "", res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr, res.stderr
    assert _snapshot(box["root"]) == before
