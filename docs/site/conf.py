"""Sphinx configuration of the grainshear docs site (``make docs``; see docs/site/contributing.md).

Sources are MyST Markdown (pages and the tutorials, which are MyST notebooks executed at build time by
myst-nb) and reStructuredText (the generated API pages); docstrings are numpydoc. The pages generated from the
package (the API, study-file and CLI references, the results pages) are written by ``_ext/gsdocs/`` when the
build starts.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(ROOT))  # the checkout's grainshear, also where it is not installed
os.environ.setdefault("PYTHONPATH", str(ROOT))  # ... and for the notebooks' kernels

import grainshear  # noqa: E402

project = "grainshear"
author = "the grainshear developers"
copyright = "the grainshear developers, MIT licence"  # noqa: A001 - Sphinx's name
release = grainshear.__version__
version = release

extensions = [
    "gsdocs",  # first: it writes the pages that autosummary reads
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "sphinx_copybutton",
    "sphinx_design",
]

exclude_patterns = ["_build", "**.ipynb_checkpoints", "jupyter_execute"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# MyST: $...$ maths, ::: fences, heading anchors for in-page links (docs/model.md links its own sections)
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist", "html_image"]
myst_heading_anchors = 4

# the tutorials run when the docs build; a cell that raises fails the build (CI builds with -W)
nb_execution_mode = os.environ.get("GRAINSHEAR_DOCS_EXECUTE", "cache")
nb_execution_timeout = 300
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

# the API reference: numpydoc docstrings, one page per exported name
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc Parameters sections state types and units
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()

intersphinx_mapping: dict = {}  # the build needs no network

smartquotes = False  # quotes as typed: the pages quote code and TOML

html_theme = "pydata_sphinx_theme"
html_title = f"grainshear {release}"
html_static_path = ["_static"]
templates_path = ["_templates"]
html_theme_options = {
    "navigation_depth": 3,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_sidebars = {"index": []}
html_show_sourcelink = False
html_copy_source = False
