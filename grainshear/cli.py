"""The ``grainshear`` command line: one sub-command per module of :mod:`grainshear.commands`.

Each module there defines ``SUMMARY`` (its line in ``grainshear --help``), ``add_arguments(parser)`` (its
options) and ``run(args) -> int``, its ``--help`` text being its docstring (or ``DESCRIPTION`` where that
differs); :func:`build_parser` registers them all. A sub-command parses, calls one library function and
prints.
Every failure ends as one line on stderr (:func:`classify`): bad input exit status 2, with nothing written
(sub-commands check their input, output paths included, before writing anything); a failed command exit
status 1 (an internal error's traceback under ``--verbose`` only). Output into a pipe that closes early
(``grainshear status DIR | head -1``) ends quietly, as Unix tools do: no traceback, exit status 141
(128 + SIGPIPE). The help is printed as plain text (:func:`plain_text`: no markup), with an example each.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import re
import signal
import sys
import textwrap
import traceback

from ._version import __version__
from .errors import ParameterError, SweepSpecError

#: what ``grainshear --help`` says above the list of sub-commands
DESCRIPTION = """grainshear: discrete-element simulation of frictionless grains driven at a fixed shear stress, ensembles of
such runs, and the finite-size-scaling fit of the yielding transition (Clark et al., PRE 97, 062901, 2018).
Units: grain diameter D = mass m = pressure p = 1."""

#: what ``grainshear --help`` says below it
EPILOG = """examples:
  grainshear run --L 10 --sigma 0.12 --seed 3 --out runs/x       # one run: gamma_ms of one packing
  grainshear sweep examples/tiny-2d.toml --out runs/tiny-2d      # a study of many runs, resumable
  grainshear fit runs/tiny-2d                                    # Sigma_c, nu and beta/nu
  grainshear reproduce --scale smoke --out demo-out              # the paper's study, ending in a report

grainshear COMMAND --help describes a command and its options, with an example.
Exit status: 0 done, 1 the command failed (a run failed, a full disk, another sweep holds the directory),
2 bad input (nothing written), 130 interrupted (finished runs are kept)."""

#: an example for a sub-command whose description has none (printed as its help's epilog)
EXAMPLES = {
    "fit": "example:\n  grainshear fit runs/tiny-2d --out runs/tiny-2d/fit --json",
}

_ROLE = re.compile(r":[a-z]+:`~?([^`<]*?)\s*(?:<[^`>]*>)?`")
_LITERAL = re.compile(r"``([^`]*)``")
_QUOTED = re.compile(r"(?<![`\w])`([^`]+)`(?![`\w])")


def plain_text(text: str | None) -> str | None:
    """``text`` with its reStructuredText markup as plain text: ``:func:`~a.b``` -> ``b``, ````x```` -> ``x``,
    a single-quoted ```x``` -> ``x``, a closing ``::`` -> ``:``.

    Examples
    --------
    >>> plain_text("``grainshear run``: see :func:`~grainshear.protocols.shear_to_ms` and `--from`::")
    'grainshear run: see shear_to_ms and --from:'
    """
    if text is None:
        return None

    def role(m: re.Match) -> str:
        target = m.group(1)
        return (
            target.rsplit(".", 1)[-1]
            if m.group(0).startswith(
                (":func:`~", ":class:`~", ":mod:`~", ":meth:`~", ":data:`~", ":attr:`~", ":exc:`~")
            )
            else target
        )

    text = _ROLE.sub(role, text)
    text = _LITERAL.sub(r"\1", text)
    text = _QUOTED.sub(r"\1", text)
    return re.sub(r"::$", ":", text, flags=re.MULTILINE)


#: sub-command modules under grainshear.commands, in the order ``--help`` lists them
COMMANDS = (
    "run",
    "sweep",
    "status",
    "export",
    "merge",
    "fit",
    "plan",
    "measure",
    "reproduce",
    "show",
    "movie",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, exit 2, as the commands' own
        if "invalid int value" in message:
            message += " (an integer)"
        elif "invalid float value" in message:
            message += " (a number)"
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="grainshear",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"grainshear {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f".commands.{name}", __package__)
        except ModuleNotFoundError as exc:  # a sub-command not built yet
            if exc.name and exc.name.endswith(f"commands.{name}"):
                continue
            raise
        p = sub.add_parser(
            name,
            help=mod.SUMMARY,
            description=getattr(mod, "DESCRIPTION", mod.__doc__),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(func=mod.run)
    for name, sp in sub.choices.items():  # the help as plain text, with an example
        sp.formatter_class = argparse.RawDescriptionHelpFormatter
        sp.description = plain_text(sp.description)
        if sp.description and "\n" not in sp.description.strip():  # one paragraph: wrapped here
            sp.description = textwrap.fill(sp.description.strip(), 100)
        if name in EXAMPLES and not _has_example(sp.description, name):
            sp.epilog = EXAMPLES[name]
        for action in sp._actions:
            action.help = plain_text(action.help)
    return parser


def _has_example(text: str | None, name: str) -> bool:
    return any(line.strip().startswith(f"grainshear {name} ") for line in (text or "").splitlines())


#: exit status of a command whose output pipe closed (a Unix tool killed by SIGPIPE reports 128 + 13)
BROKEN_PIPE_STATUS = 128 + int(getattr(signal, "SIGPIPE", 13))


def main(argv=None) -> int:
    """Run the command line; returns the exit status (0 success, 1 a failed run, 2 bad input)."""
    try:
        try:
            status = _main(argv)
        except SystemExit:  # argparse's --help, --version and usage errors
            sys.stdout.flush()
            raise
        sys.stdout.flush()  # a closed pipe shows here if the last write was buffered
        return status
    except BrokenPipeError:
        # the reader left: point stdout at /dev/null so that the interpreter's final flush is quiet too
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        except (OSError, ValueError):  # stdout without a file descriptor (captured): nothing to flush
            pass
        return BROKEN_PIPE_STATUS


def _main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.INFO if args.verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    # Dask's own config sets its loggers to INFO when distributed is first imported (later, by a sweep):
    # a plain run shows only warnings. The variable also reaches the worker processes.
    if not args.verbose:
        os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # the reader left: main() ends quietly
        raise
    except Exception as exc:  # noqa: BLE001 - every failure ends as one line (a traceback with --verbose)
        status, message = classify(exc)
        if status == 1 and args.verbose:
            traceback.print_exc(file=sys.stderr)
        one_line = " ".join(message.split())  # a library's message may span lines (pandas' parser errors)
        print(f"grainshear {args.command}: {one_line}", file=sys.stderr)
        return status


def classify(exc: BaseException) -> tuple[int, str]:
    """The exit status and the one-line message of an exception that ended a sub-command.

    2 (bad input): ParameterError, SweepSpecError, a store that cannot be read (StoreError), a path that
    cannot be used (permissions, a read-only or immutable file system, a file where a directory is needed
    or the reverse, a missing file). 1 (the command failed): a full disk or a file-size limit (what was
    committed before is kept, no file is left half-written), another sweep holding the directory, and any
    other error, an internal one (its traceback under ``--verbose``).
    """
    import sqlite3

    from .atomic import NO_SPACE_ERRNOS, PATH_ERRNOS

    name = type(exc).__name__
    if isinstance(exc, (ParameterError, SweepSpecError)) or name == "StoreError":
        return 2, f"error: {exc}"
    if name == "SweepLockedError":
        return 1, str(exc)
    if (isinstance(exc, OSError) and exc.errno in NO_SPACE_ERRNOS) or _sqlite_code(exc) == "SQLITE_FULL":
        where = f" writing {exc.filename}" if getattr(exc, "filename", None) else ""
        reason = _reason(exc)
        why = "" if reason.lower().startswith("no space left") else f" ({reason})"
        return 1, (
            f"no space left on the device{where}{why}: stopped. Everything written before is "
            "complete (a sweep keeps every run it had stored; no file is left half-written); free space "
            "and run the same command again to continue"
        )
    if isinstance(exc, OSError) and exc.errno in PATH_ERRNOS:
        where = exc.filename if exc.filename is not None else "a path"
        return 2, f"error: cannot use {where!s}: {_reason(exc)}"
    if _sqlite_code(exc) in ("SQLITE_READONLY", "SQLITE_CANTOPEN", "SQLITE_PERM"):
        return 2, f"error: the sweep store cannot be written ({exc}); give a directory you can write to"
    if isinstance(exc, sqlite3.DatabaseError):
        return 2, f"error: the sweep store cannot be read ({exc})"
    return 1, (
        f"internal error: {name}: {exc} (a bug, or a case the checks miss: run again with --verbose for "
        "the traceback)"
    )


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc)


def _sqlite_code(exc: BaseException) -> str | None:
    return getattr(exc, "sqlite_errorname", None)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
