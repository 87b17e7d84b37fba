"""The command-line reference: each argparse parser's ``--help``."""

from __future__ import annotations

import os

from .common import GENERATED


def _subparsers(parser):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def cli_page() -> str:
    from grainshear.cli import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal's width: fix it for a page
    try:
        parser = build_parser()
        top = parser.format_help()
        subs = {name: p.format_help() for name, p in _subparsers(parser).items()}
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old
    out = [
        GENERATED,
        "# Command-line reference",
        "",
        "What `grainshear --help` and each sub-command's `--help` print, generated from the argparse",
        "parsers (`grainshear.cli.build_parser`) when the docs build. Bad input exits with status 2, a",
        "message naming the parameter and its allowed range, and nothing written; a failed run exits 1.",
        "",
        "## `grainshear`",
        "",
        "```text",
        top.rstrip(),
        "```",
        "",
    ]
    for name, text in subs.items():
        out += [f"## `grainshear {name}`", "", "```text", text.rstrip(), "```", ""]
    return "\n".join(out)
