"""The ``grainshear`` command line: one sub-command per module of :mod:`grainshear.commands`.

Each module there defines ``add_parser(subparsers)`` (which registers its sub-command and sets
``func=run`` on it) and ``run(args) -> int``. ParameterError and SweepSpecError map to exit status 2, with
the message on stderr; sub-commands check their input before writing anything. Output into a pipe that
closes early (``grainshear status DIR | head -1``) ends quietly, as Unix tools do: no traceback, exit status
141 (128 + SIGPIPE).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import traceback

from ._version import __version__
from .errors import ParameterError, SweepSpecError

#: sub-command modules under grainshear.commands, in the order ``--help`` lists them
COMMANDS = ("run", "sweep", "status", "export", "fit", "plan", "measure", "reproduce", "show", "movie")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors exit 2 too; keep its format
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="grainshear", description=__doc__.splitlines()[0])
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
        mod.add_parser(sub)
    return parser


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
        print(f"grainshear {args.command}: {message}", file=sys.stderr)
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
        return 1, (
            f"no space left on the device{where} ({_reason(exc)}): stopped. Everything written before is "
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
