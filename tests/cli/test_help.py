"""Help that reads as help: plain text (no reStructuredText markup printed raw) with an example for the whole
command line and for every sub-command; and the first run of a checkout says that it compiles the engine."""

import os
import re
import sys

import pytest

from grainshear import compiled
from grainshear.cli import COMMANDS, main, plain_text

#: markup that must not reach a terminal
MARKUP = re.compile(
    r"``|:(mod|func|class|meth|data|attr|exc|ref|doc):`|::\s*$|(?<![\w`])`[^`\s][^`]*`", re.MULTILINE
)


def _help(capsys, argv) -> str:
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_help_is_plain_text_with_an_example(capsys, command):
    text = _help(capsys, [command] if command else [])
    assert not MARKUP.search(text), MARKUP.search(text).group(0)
    prefix = f"grainshear {command} " if command else "grainshear "
    examples = [ln for ln in text.splitlines() if ln.strip().startswith(prefix) and "--help" not in ln]
    assert examples, f"no example line starting {prefix!r}"


def test_plain_text_converts_the_markup():
    assert plain_text("see :func:`~grainshear.sweep.run_sweep` and ``--out``::") == "see run_sweep and --out:"
    assert plain_text(":mod:`grainshear.commands`") == "grainshear.commands"
    assert plain_text("`--show-studies`, don't") == "--show-studies, don't"


def test_the_key_modules_are_the_engine_s_cached_kernels():
    for relative in compiled.KEY_MODULES:
        source = os.path.join(compiled._ENGINE, *relative.split("/"))
        assert os.path.isfile(source), f"{relative}: the engine moved; update compiled.KEY_MODULES"
        with open(source) as fh:
            assert "cache=True" in fh.read(), f"{relative} holds no numba-cached kernel"


def test_the_engine_cache_is_found_cold_and_warm(tmp_path, monkeypatch):
    """A checkout without numba's index files is cold; index files newer than the sources make it warm."""
    engine = tmp_path / "engine"
    for relative in compiled.KEY_MODULES:
        source = engine.joinpath(*relative.split("/"))
        (source.parent / "__pycache__").mkdir(parents=True, exist_ok=True)
        source.write_text("# a kernel\n")
    monkeypatch.setattr(compiled, "_ENGINE", str(engine))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert not compiled.engine_is_compiled() and compiled.compile_notice() == compiled.COMPILE_NOTICE
    tag = f"py{sys.version_info.major}{sys.version_info.minor}"
    sources = [engine.joinpath(*r.split("/")) for r in compiled.KEY_MODULES]
    for source in sources[:-1]:
        (source.parent / "__pycache__" / f"{source.stem}.some_kernel-10.{tag}.nbi").write_bytes(b"index")
    assert not compiled.engine_is_compiled()  # one key module not compiled yet
    last = sources[-1]
    (last.parent / "__pycache__" / f"{last.stem}.some_kernel-10.{tag}.nbi").write_bytes(b"index")
    assert compiled.engine_is_compiled() and compiled.compile_notice() is None
    later = os.stat(last).st_mtime + 10  # the source changed after the cache was written: cold again
    os.utime(last, (later, later))
    assert not compiled.engine_is_compiled()


def test_this_checkout_s_engine_is_found_compiled_once_it_ran(capsys):
    assert main(["run", "--L", "4", "--sigma", "0.1", "--seed", "1", "--fast", "--quiet"]) == 0
    assert compiled.engine_is_compiled()


def test_a_run_that_compiles_says_so_first(capsys, monkeypatch):
    monkeypatch.setattr(compiled, "engine_is_compiled", lambda: False)
    assert main(["run", "--L", "4", "--sigma", "0.1", "--seed", "1", "--fast"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("grainshear run: compiling the engine once")
    assert main(["run", "--L", "4", "--sigma", "0.1", "--seed", "1", "--fast", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    # bad input is refused before: one line, no notice
    assert main(["run", "--L", "4", "--sigma", "-1"]) == 2
    assert "compiling" not in capsys.readouterr().err
