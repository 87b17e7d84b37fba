"""What the sub-commands of :mod:`grainshear.commands` share: the flags several of them take (``--json``,
``--quiet``, ``--seed``, ``--retry-failed``), the drawing options of ``grainshear show`` and ``grainshear
movie``, and the one-line notes a command prints on stderr.

Each helper adds its arguments in the order it is called, so that a command's ``--help`` lists them where the
command puts them; the help texts that differ between commands are the callers' arguments.
"""

from __future__ import annotations

import sys
from typing import Any

__all__ = [
    "DRAWING_FLAGS",
    "add_drawing_flags",
    "add_json_flag",
    "add_quiet_flag",
    "add_retry_failed_flag",
    "add_seed",
    "add_view_arguments",
    "drawing_options",
    "note",
]


def add_json_flag(p, text: str = "print the result as one JSON object") -> None:
    """``--json``: print the result as JSON instead of text."""
    p.add_argument("--json", action="store_true", help=text)


def add_quiet_flag(p, text: str = "no progress output") -> None:
    """``--quiet``: no progress output."""
    p.add_argument("--quiet", action="store_true", help=text)


def add_retry_failed_flag(p) -> None:
    """``--retry-failed``: a sweep runs again the runs its store records as failed."""
    p.add_argument("--retry-failed", action="store_true", help="run again the runs recorded as failed")


def add_seed(p, text: str) -> None:
    """``--seed N`` (an integer, default 0)."""
    p.add_argument("--seed", type=int, default=0, help=text)


#: the ``--no-NAME`` flags of the packing pictures, in the order ``--help`` lists them: NAME -> help
DRAWING_FLAGS = {
    "forces": "do not draw the contact forces",
    "rattlers": "do not mark rattlers",
    "images": "do not draw periodic images at x = 0 and x = L",
    "load": "do not draw the load arrows on the plate",
    "legend": "no legend row",
}


def add_drawing_flags(p, names) -> None:
    """The ``--no-NAME`` flags of ``names`` (keys of :data:`DRAWING_FLAGS`), each turning one layer off, and
    ``--force-width``, the line width of a unit contact force."""
    for name in names:
        p.add_argument(f"--no-{name}", action="store_true", help=DRAWING_FLAGS[name])
    p.add_argument(
        "--force-width",
        type=float,
        default=None,
        help="line width in D of a unit contact force (default: 0.07 D per p D^(d-1) for simple shear; "
        "riverbed: the mean force drawn 0.085 D wide)",
    )


def add_view_arguments(p) -> None:
    """``--view``, ``--slab-z``, ``--slab-width``: what a 3D picture shows."""
    p.add_argument("--view", choices=("slab", "projection"), default="slab", help="3D: a slab or all grains")
    p.add_argument("--slab-z", type=float, default=None, help="3D: slab centre z in D (default L/2)")
    p.add_argument("--slab-width", type=float, default=1.0, help="3D: slab width in D (default 1)")


def drawing_options(args, names) -> dict[str, Any]:
    """The keyword arguments of :func:`~grainshear.viz.draw_packing` that the drawing options set: one
    boolean per ``--no-NAME`` flag of ``names`` (True: drawn), the force width and the 3D view."""
    options: dict[str, Any] = {name: not getattr(args, f"no_{name}") for name in names}
    options.update(
        force_width=args.force_width, view=args.view, slab_z=args.slab_z, slab_width=args.slab_width
    )
    return options


def note(command: str, message: str) -> None:
    """Print ``grainshear COMMAND: MESSAGE`` on stderr (a notice, a warning, why the command stopped)."""
    print(f"grainshear {command}: {message}", file=sys.stderr, flush=True)
