"""The scales of the shipped studies and the study files themselves (package data).

The study files are ``grainshear/data/studies/<geometry>-<scale>.toml``; :func:`study_path` gives their
paths, to read or to copy as templates for ``grainshear sweep``, and :func:`load_study` reads one as a
checked :class:`~grainshear.sweep.SweepSpec` (with the fast settings added on request).
"""

from __future__ import annotations

import os
import tomllib
from importlib import resources

import tomli_w

from ..errors import ParameterError

#: the scales of the shipped studies
SCALES = ("smoke", "small", "medium", "paper")
#: the geometries, in the paper's order (Fig. 2: 3D shear, Fig. 3: 2D shear, Fig. 4: riverbed)
GEOMETRIES = ("shear3d", "shear2d", "riverbed")
#: bootstrap resamplings of the critical fit at each scale: the fit's default for a run table at every scale,
#: so that ``grainshear fit DIR`` gives the report's numbers (the smoke scale had 40, which saved 12 s of the
#: demo and gave other intervals than the CLI: nu's [0.5, 4] against [0.5, 1.73] on the same 3D runs)
BOOTSTRAP = {"smoke": 200, "small": 200, "medium": 200, "paper": 200}


def data_dir():
    """The package-data folder ``grainshear/data`` (a Traversable)."""
    return resources.files("grainshear") / "data"


def check_scale(scale) -> str:
    """``scale`` if it is one of :data:`SCALES`, else ParameterError."""
    if scale not in SCALES:
        raise ParameterError(f"scale must be one of {', '.join(SCALES)} (got {scale!r})")
    return scale


def check_geometries(geometries) -> tuple:
    """The geometries as a tuple in the paper's order, each checked against :data:`GEOMETRIES`."""
    geometries = tuple(geometries)
    if not geometries:
        raise ParameterError("at least one geometry is needed (got none)")
    for g in geometries:
        if g not in GEOMETRIES:
            raise ParameterError(f"geometry must be one of {', '.join(GEOMETRIES)} (got {g!r})")
    return tuple(g for g in GEOMETRIES if g in geometries)


def study_path(scale: str, geometry: str) -> str:
    """Path of the shipped study file of ``geometry`` at ``scale`` (package data; read or copy it).

    Parameters
    ----------
    scale : "smoke", "small" or "paper".
    geometry : "shear3d", "shear2d" or "riverbed".

    Raises
    ------
    ParameterError
        For an unknown scale or geometry.

    Examples
    --------
    >>> os.path.basename(study_path("smoke", "shear2d"))
    'shear2d-smoke.toml'
    """
    check_scale(scale)
    check_geometries([geometry])
    return os.fspath(data_dir() / "studies" / f"{geometry}-{scale}.toml")


def load_study(scale: str, geometry: str, fast: bool = False, friction: float = 0.0):
    """The shipped study of ``geometry`` at ``scale`` as a checked :class:`~grainshear.sweep.SweepSpec`.

    With ``fast``, :func:`~grainshear.params.fast_settings` are added to its ``[params]`` (a key the study
    sets itself is kept); with ``friction`` > 0, ``friction = mu`` is (frictional grains; with ``fast`` too:
    the FIRE finish moves the grains' rotations). The spec's ``text`` is then the study file as run.
    """
    from ..sweep import SweepSpec

    path = study_path(scale, geometry)
    if not fast and not friction:
        return SweepSpec.from_toml(path)
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    added = []
    if fast:
        text, added = fast_study_text(text), ["fast_settings"]
    if friction:
        text = study_text_with(text, {"friction": float(friction)}, f"friction = {float(friction)!r}")
        added.append(f"friction = {float(friction)!r}")
    return SweepSpec.from_dict(tomllib.loads(text), source=f"{path} (with {', '.join(added)})", text=text)


def study_text_with(text: str, params: dict, what: str) -> str:
    """A study file's text with ``params`` set in its ``[params]`` table (overriding the study's own) and a
    first line saying ``what`` was added (the text written back with tomli-w, as :func:`fast_study_text`)."""
    data = tomllib.loads(text)
    data["params"] = {**data.get("params", {}), **params}
    lead = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lead.append(line)
    return (
        f"# {what} added by grainshear reproduce\n"
        + "".join(f"{line}\n" for line in lead)
        + tomli_w.dumps(data)
    )


def fast_study_text(text: str) -> str:
    """A study file's text with :func:`~grainshear.params.fast_settings` added to its ``[params]`` table
    (a key the study sets itself is kept).

    The result is the parsed study written back with tomli-w, under the study's opening comment lines and
    a line saying what was added; comments inside the tables do not survive the round trip.

    Examples
    --------
    >>> t = fast_study_text('name = "x"\\ngeometry = "shear"\\ndim = 2\\n[params]\\nstrain_cap = 2.0\\n')
    >>> tomllib.loads(t)["params"]
    {'strain_cap': 2.0, 'finish': 'fire', 'prepare_finish': 'damped', 'prepare_dt_factor': 0.1, 'dt_factor': 0.4}
    """
    from ..params import fast_settings

    data = tomllib.loads(text)
    geometry = data.get("geometry", "shear")
    fast = fast_settings(geometry, 2 if geometry == "riverbed" else int(data.get("dim", 2)))
    params = dict(data.get("params", {}))
    for k, v in fast.items():
        params.setdefault(k, v)
    data["params"] = params
    lead = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lead.append(line)
    head = "# fast_settings added by grainshear reproduce --fast\n"
    return head + "".join(f"{line}\n" for line in lead) + tomli_w.dumps(data)


__all__ = [
    "BOOTSTRAP",
    "GEOMETRIES",
    "SCALES",
    "check_geometries",
    "check_scale",
    "data_dir",
    "fast_study_text",
    "load_study",
    "study_path",
]
