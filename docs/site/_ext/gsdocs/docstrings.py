"""What the package's plain-text docstrings write and reStructuredText would misread, made safe."""

from __future__ import annotations

import re

_LITERAL = re.compile(r"(``.*?``|:[a-z:]+:`[^`]*`|`[^`]*`_*|https?://\S+)")
#: a bar in prose: |x|, |Sigma - Sigma_c|, a | b (reStructuredText would read |...| as a substitution)
_BAR = re.compile(r"(?<!\\)\|")
#: a word ending in an underscore (reStructuredText would read f_ as a link to a target "f")
_TRAILING_UNDERSCORE = re.compile(r"(?<=\w)_(?=[\s,.;:()\[\]-]|$)")


def plain_text_safe(lines: list[str]) -> None:
    """Escape, in place, what the package's plain-text docstrings write and reStructuredText would misread.

    The docstrings are numpydoc, written to be read as text too: ``|Sigma - Sigma_c|`` for an absolute value,
    ``f_`` for a name. Outside literal blocks (after ``::``), doctests and inline literals, a ``|`` and a
    word's trailing ``_`` are escaped, so that the docs show them as written.
    """
    literal_indent = None
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if literal_indent is not None:
            if not stripped or indent > literal_indent:
                continue
            literal_indent = None
        if stripped.startswith((">>>", "...", ".. ")):
            if stripped.rstrip().endswith("::"):
                literal_indent = indent
            continue
        parts = _LITERAL.split(line)
        for k in range(0, len(parts), 2):  # the even parts are outside literals
            parts[k] = _TRAILING_UNDERSCORE.sub(r"\\_", _BAR.sub(r"\\|", parts[k]))
        lines[i] = "".join(parts)
        if stripped.rstrip().endswith("::"):
            literal_indent = indent


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def aligned_blocks_literal(lines: list[str]) -> None:
    """Make, in place, each indented block of aligned columns a literal block.

    The package's docstrings lay out tables of files or names as an indented block after a blank line
    (``    scales.py          SCALES, ...``), meant to be read as preformatted text; reStructuredText would
    read them as a block quote and reject their continuation lines. A block deeper than the paragraph before
    it, after a blank line, not introduced by ``::``, not a doctest, with two or more spaces between words
    on some line, gets a ``::`` line before it.
    """
    i = 0
    prev = None  # index of the last non-blank line
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
            continue
        if (
            prev is not None
            and i > prev + 1
            and _indent(line) > _indent(lines[prev])
            and not lines[prev].rstrip().endswith("::")
            and not line.lstrip().startswith(">>>")
        ):
            end = i
            while end < len(lines) and (not lines[end].strip() or _indent(lines[end]) >= _indent(line)):
                end += 1
            block = lines[i:end]
            if any(re.search(r"\S {2,}\S", b.strip()) for b in block):
                lines[i:i] = [" " * _indent(lines[prev]) + "::", ""]
                i = end + 2
                prev = i - 1
                continue
        prev = i
        i += 1


def _process_docstring(app, what, name, obj, options, lines) -> None:
    aligned_blocks_literal(lines)
    plain_text_safe(lines)
