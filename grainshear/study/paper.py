"""The published numbers of Clark et al. (2018), shipped as package data (``data/paper-values.toml``), and
which section of that file belongs to which geometry."""

from __future__ import annotations

import os
import tomllib

from .scales import data_dir

#: the section of paper-values.toml that holds each geometry's published numbers
PAPER_SECTIONS = {"shear3d": "simple_shear_3d", "shear2d": "simple_shear_2d", "riverbed": "riverbed_2d"}
#: the geometry of each section of paper-values.toml (the inverse of :data:`PAPER_SECTIONS`)
SECTION_GEOMETRY = {v: k for k, v in PAPER_SECTIONS.items()}


def paper_values_path() -> str:
    """Path of the published numbers of Clark et al. (2018) shipped with the package (TOML)."""
    return os.fspath(data_dir() / "paper-values.toml")


def paper_values() -> dict:
    """The published numbers of Clark et al. (2018), as printed (a dict of sections, from TOML)."""
    with open(paper_values_path(), "rb") as fh:
        return tomllib.load(fh)


__all__ = ["PAPER_SECTIONS", "SECTION_GEOMETRY", "paper_values", "paper_values_path"]
