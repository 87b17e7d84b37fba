"""The pages of the docs site that are generated from the package, so that they cannot drift from it.

A small Sphinx extension (``extensions = ["gsdocs"]`` in ``conf.py``). When the build starts it writes:

- ``reference/api.rst``: an autosummary of every name ``grainshear.__all__`` lists (one page per name, by
  autosummary and numpydoc), then one page per public subpackage (every ``grainshear.<sub>`` whose
  ``__init__`` has an ``__all__``), each an ``automodule`` of that ``__all__``. A name added to or moved
  between the package's exports appears here without an edit.
- ``reference/study-file.md``: every key of a study file with its default and allowed values, written by
  asking the checks themselves (:meth:`grainshear.SweepSpec.from_dict` is given each key missing and each key
  with a value of the wrong kind, and its own error message is the "allowed" column), and every ``[params]``
  key from the parameter definitions of :mod:`grainshear.params` (the field's type, default, rule, unit and
  meaning, as ``grainshear run --help`` writes them).
- ``reference/cli.md``: ``grainshear --help`` and each sub-command's ``--help``, from the argparse parsers of
  :func:`grainshear.cli.build_parser`.
- ``results/<study>.md``: each committed study's README under ``docs/results/``, with links to its report,
  whose files (``index.html``, ``report.md``, figures, tables) are copied into the built site under
  ``reports/<study>/``.

These files are listed in ``.gitignore``: edit this package, not them.
"""

from __future__ import annotations

import io
from contextlib import redirect_stdout
from pathlib import Path

from .api import api_page, module_page, owners, public_subpackages
from .cli import _subparsers, cli_page
from .common import NOTE, _write
from .docstrings import _process_docstring, aligned_blocks_literal, plain_text_safe
from .results import copy_reports, results_page, studies, studies_include
from .studyfile import STUDY_KEY_MEANING, study_file_page, study_keys

__all__ = [
    "NOTE",
    "STUDY_KEY_MEANING",
    "_subparsers",
    "aligned_blocks_literal",
    "api_page",
    "cli_page",
    "module_page",
    "plain_text_safe",
    "study_file_page",
    "study_keys",
]


def generate(app, config=None) -> None:
    """Write the generated pages (at ``config-inited``: before Sphinx lists the sources, so that a fresh
    checkout's first build reads them, and autosummary writes its stubs for them)."""
    src = Path(app.srcdir)
    results = src.parent / "results"
    _write(src / "reference" / "api.rst", api_page())
    modules = public_subpackages()
    own = owners(modules)
    for module in modules:
        _write(src / "reference" / "modules" / f"{module}.rst", module_page(module, own))
    _write(src / "reference" / "study-file.md", study_file_page())
    with redirect_stdout(io.StringIO()):
        _write(src / "reference" / "cli.md", cli_page())
    for study in studies(results):
        _write(src / "results" / f"{study}.md", results_page(results, study))
    _write(src / "results" / "_studies.inc", studies_include(results))


def finish(app, exception) -> None:
    if exception is None and app.builder.format == "html":
        copy_reports(Path(app.srcdir).parent / "results", Path(app.outdir))


def setup(app):
    app.setup_extension("sphinx.ext.autodoc")
    app.connect("config-inited", generate)
    app.connect("autodoc-process-docstring", _process_docstring, priority=100)  # before numpydoc (500)
    app.connect("build-finished", finish)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
