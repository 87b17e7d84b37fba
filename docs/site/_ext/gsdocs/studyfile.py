"""The study-file reference, asked of the code that checks a study file."""

from __future__ import annotations

import dataclasses
import re
import sys

from sphinx.errors import ExtensionError

from .common import GENERATED, _cell

#: what each top-level key of a study file means; the build fails if this and the code's keys differ
STUDY_KEY_MEANING = {
    "name": "a name for the study (reports and status show it)",
    "description": "one line on what the study is",
    "geometry": '"shear" (2D or 3D boundary-driven simple shear) or "riverbed" (2D)',
    "dim": "the dimension (the riverbed is 2D only)",
    "L": "the system sizes, in D: one value or a list",
    "sigma": "the driving, Sigma = tau/p (riverbed: Sigma'), dimensionless: one value or a list",
    "runs": "runs per (L, Sigma) point: seeds base_seed, ..., base_seed + runs - 1; or a table of runs per "
    "L, e.g. ``[runs]`` with ``7 = 900`` and ``14 = 450``",
    "base_seed": "the first seed",
    "keep_packings": "keep every final packing as ``packings/final/<task_id>.npz``",
    "params": "any other model parameter of the geometry, as the table below lists them",
}


def _probe(data: dict) -> str | None:
    """The message of :meth:`SweepSpec.from_dict` for ``data``, or None when it is accepted."""
    from grainshear import SweepSpec
    from grainshear.errors import SweepSpecError

    try:
        SweepSpec.from_dict(data)
    except SweepSpecError as exc:
        return str(exc)
    return None


def _reason(message: str) -> str:
    """``KEY: must be ... (got VALUE)`` -> ``must be ...``."""
    text = message.split(": ", 1)[1] if ": " in message else message
    return re.sub(r"\s*\(got .*\)$", "", text)


def study_keys() -> tuple[tuple, tuple]:
    """(STUDY_KEYS, POINT_KEYS) of the module that defines SweepSpec."""
    from grainshear import SweepSpec

    mod = sys.modules[SweepSpec.__module__]
    return tuple(mod.STUDY_KEYS), tuple(getattr(mod, "POINT_KEYS", ()))


def _toml(value) -> str:
    if value is None:
        return "(leave out)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, dict):
        return "empty table" if not value else str(value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def _type(annotation) -> str:
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", str(annotation))
    words = {"int": "integer", "float": "real", "str": "string", "bool": "boolean"}
    parts = [p.strip() for p in text.split("|")]
    out = [words.get(p, p) for p in parts if p != "None"]
    return " or ".join(out) + (" (or left out: None)" if "None" in parts else "")


def study_file_page() -> str:
    from grainshear import SweepSpec
    from grainshear.params import params_class

    keys, point_keys = study_keys()
    if set(keys) != set(STUDY_KEY_MEANING):
        raise ExtensionError(
            "docs/site/_ext/gsdocs/studyfile.py: STUDY_KEY_MEANING does not match the study file's keys "
            f"(code: {sorted(keys)}; docs: {sorted(STUDY_KEY_MEANING)}); say what each key means there"
        )
    base = {"L": [4], "sigma": [0.1], "runs": 1}
    spec = SweepSpec.from_dict(base)
    wrong = [[]]  # a value no key accepts: its message states what the key does accept
    rows = []
    for key in keys:
        missing = _probe({k: v for k, v in base.items() if k != key})
        default = "required" if missing is not None else _toml(getattr(spec, key))
        message = _probe({**base, key: wrong})
        if message is None:
            raise ExtensionError(f"gsdocs: the study key {key!r} accepted {wrong!r}: cannot state its range")
        allowed = _reason(message)
        rows.append(f"| `{key}` | {_cell(default)} | {_cell(allowed)} | {_cell(STUDY_KEY_MEANING[key])} |")

    out = [
        GENERATED,
        "# The study file",
        "",
        "A study is a TOML file: which runs to make. `grainshear sweep STUDY.toml --out DIR` runs it, and",
        "`grainshear reproduce --show-studies` prints the shipped ones to copy. Every table on this page is",
        "generated when the docs build, from the code that checks a study file: the top-level keys from",
        f"`{SweepSpec.__module__}` (its `STUDY_KEYS`, and the message `SweepSpec.from_dict` gives for a key",
        "left out and for a value of the wrong kind), the `[params]` keys from the parameter definitions of",
        "`grainshear.params` (the same text `grainshear run --help` prints). Bad input is refused before",
        "anything runs: the message names the file, the key and the reason, and the command exits with",
        "status 2.",
        "",
        "```toml",
        _example_study().rstrip(),
        "```",
        "",
        "## Top-level keys",
        "",
        "| key | default | allowed (the check's own words) | meaning |",
        "|---|---|---|---|",
        *rows,
        "",
        f"`{'`, `'.join(point_keys)}` set the statepoint: they are top-level keys only, never in `[params]`.",
        "Each `L` and `sigma` is also checked as the geometry's parameter of that name (below).",
        "",
    ]
    for geometry in ("shear", "riverbed"):
        cls = params_class(geometry)
        out += _params_table(cls, geometry, point_keys)
    return "\n".join(out) + "\n"


def _example_study() -> str:
    from grainshear import SweepSpec

    doc = sys.modules[SweepSpec.__module__].__doc__ or ""
    m = re.search(r"A study file::\n\n(.*?)\n\n(?=\S)", doc, re.DOTALL)
    if m is None:
        return "L = [5, 7]\nsigma = [0.05, 0.1, 0.15]\nruns = 4\n"
    return "\n".join(line[4:] for line in m.group(1).splitlines())


def _params_table(cls, geometry: str, point_keys: tuple) -> list[str]:
    fields = [f for f in dataclasses.fields(cls) if f.init]
    by_name = {f.name: f for f in fields}
    order = [n for n in getattr(cls, "FIELD_ORDER", ()) if n in by_name] + [
        f.name for f in fields if f.name not in getattr(cls, "FIELD_ORDER", ())
    ]
    title = {
        "shear": 'simple shear (`geometry = "shear"`)',
        "riverbed": 'the riverbed (`geometry = "riverbed"`)',
    }
    lines = [
        f"## `[params]` of {title[geometry]}",
        "",
        f"The fields of `grainshear.{cls.__name__}` (`{cls.__module__}`), in the order `to_dict` writes",
        "them.",
        "",
        "| key | type | default | allowed | unit | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for name in order:
        f = by_name[name]
        meta = f.metadata
        check = meta.get("check")
        allowed = check.describe() if check is not None else "any"
        top = name in point_keys
        key = f"`{name}`" + (" (top level only)" if top else "")
        default = "see the top-level keys" if top else _toml(f.default)
        lines.append(
            f"| {key} | {_cell(_type(f.type))} | {_cell(default)} | {_cell(allowed)} | "
            f"{_cell(meta.get('unit', ''))} | {_cell(meta.get('help', ''))} |"
        )
    lines.append("")
    return lines
