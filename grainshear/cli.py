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

from ._version import __version__
from .errors import ParameterError, SweepSpecError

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
    except (ParameterError, SweepSpecError) as exc:
        print(f"grainshear {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
