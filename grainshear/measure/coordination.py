"""Coordination of a packing from its contacts (:mod:`.contacts`): the contacts of each grain, the rattlers
(found by iterative removal) and the coordination numbers z and z_nr. Dimensionless counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contacts import Contacts

__all__ = ["Coordination", "contacts_per_grain", "coordination", "find_rattlers"]


@dataclass(frozen=True)
class Coordination:
    """Coordination numbers of a packing.

    Attributes
    ----------
    z : float, mean number of grain-grain contacts per grain, 2 N_c / N (every grain counted).
    z_nr : float, the same over the non-rattlers only: 2 N_c' / N', N_c' the contacts between
        non-rattlers (nan when every grain is a rattler).
    n_rattlers : int.
    rattler : (N,) bool, True for rattlers.
    contacts_per_grain : (N,) int64, grain-grain plus grain-boundary contacts of each grain.
    """

    z: float
    z_nr: float
    n_rattlers: int
    rattler: np.ndarray
    contacts_per_grain: np.ndarray


def contacts_per_grain(contacts: Contacts, alive: np.ndarray | None = None) -> np.ndarray:
    """(N,) int64 number of contacts of each grain: grain-grain (with ``alive`` grains only, if given)
    plus grain-plate and grain-floor (a boundary is never a rattler)."""
    N = contacts.N
    g = contacts.grain
    w = None if alive is None else (alive[g.i] & alive[g.j]).astype(float)
    n = np.bincount(g.i, weights=w, minlength=N) + np.bincount(g.j, weights=w, minlength=N)
    for b in contacts.boundary_groups:
        n = n + np.bincount(b.i, minlength=N)
    return np.rint(n).astype(np.int64)


def find_rattlers(contacts: Contacts) -> np.ndarray:
    """(N,) bool: rattlers, found by iterative removal.

    Rule: a grain with fewer than d + 1 contacts (grain-grain contacts with grains not yet removed, plus its
    contacts with the plate and the floor) is a rattler; remove all such grains at once, recount, and repeat
    until no grain is removed. The d + 1 threshold is the minimum for a frictionless sphere in d dimensions
    to be in stable force balance with non-zero forces. With friction the minimum is 2 (two contacts whose
    forces lie along the line through both contact points balance force and torque), so frictional packings
    use 2.
    """
    alive = np.ones(contacts.N, dtype=bool)
    need = 2 if contacts.friction > 0.0 else contacts.dim + 1
    while True:
        n = contacts_per_grain(contacts, alive)
        drop = alive & (n < need)
        if not drop.any():
            return ~alive
        alive &= ~drop


def coordination(contacts: Contacts) -> Coordination:
    """Coordination numbers with and without rattlers (see :func:`find_rattlers` for the rule).

    Parameters
    ----------
    contacts : Contacts.

    Returns
    -------
    Coordination; z counts grain-grain contacts only (trace of the fabric tensor of Eq. 9).
    """
    N = contacts.N
    g = contacts.grain
    rattler = find_rattlers(contacts)
    z = 2.0 * g.n / N if N else float("nan")
    alive = ~rattler
    n_alive = int(alive.sum())
    n_c_alive = int((alive[g.i] & alive[g.j]).sum())
    z_nr = 2.0 * n_c_alive / n_alive if n_alive else float("nan")
    return Coordination(
        z=float(z),
        z_nr=float(z_nr),
        n_rattlers=int(rattler.sum()),
        rattler=rattler,
        contacts_per_grain=contacts_per_grain(contacts),
    )
