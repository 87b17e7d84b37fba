"""Packing: the plain-array state of a system of grains, a rigid top plate and a floor.

Arrays in units of D (lengths), m (masses) and the geometry's time unit (velocities). A Packing saves to and
loads from ``.npz`` bit for bit, with no pickles: other tools read these names.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from .._version import __version__
from ..atomic import atomic_path

ARRAY_FIELDS = ("pos", "vel", "diam", "mass", "box", "plate_pos", "plate_vel", "plate_offsets", "floor_pos")


@dataclass
class Packing:
    """State of one system.

    Attributes
    ----------
    pos : (N, dim) float64, grain centres; x (and z) wrapped into [0, L), y above the floor (y = 0), in D.
    vel : (N, dim) float64, lab-frame velocities.
    diam : (N,) float64, diameters in D.
    mass : (N,) float64, masses in m (m_i = D_i^dim).
    box : (dim,) float64, periodic edges; the y entry is unused (0).
    plate_pos : (dim,) float64, the plate's reference point (x unwrapped: it carries the total plate motion).
    plate_vel : (dim,) float64.
    plate_offsets : (n_plate, dim) float64, plate particles sit at plate_pos + plate_offsets (empty: no plate).
    floor_pos : (n_floor, dim) float64, frozen floor particles (empty for a flat floor).
    meta : dict, JSON-serialisable: geometry, dim, L, sigma, seed, every model parameter, version.
    image : (N, dim) int64, periodic image counts, so that pos + image * box is the unwrapped position.
        Not part of the file layout of the other tools, but saved too (key ``image``) so that displacements
        (riverbed delta_ms) survive a round trip.
    """

    pos: np.ndarray
    vel: np.ndarray
    diam: np.ndarray
    mass: np.ndarray
    box: np.ndarray
    plate_pos: np.ndarray
    plate_vel: np.ndarray
    plate_offsets: np.ndarray
    floor_pos: np.ndarray
    meta: dict = field(default_factory=dict)
    #: periodic images of each grain; None (the default) means zeros, filled in by __post_init__
    image: np.ndarray = None  # type: ignore[assignment]
    omega: np.ndarray | None = None
    theta: np.ndarray | None = None
    contacts: tuple | None = None

    def __post_init__(self):
        for name in ARRAY_FIELDS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=np.float64))
        if self.image is None:
            self.image = np.zeros(self.pos.shape, dtype=np.int64)
        self.image = np.ascontiguousarray(self.image, dtype=np.int64)
        n, dim = self.pos.shape
        if self.omega is not None:
            self.omega = np.ascontiguousarray(self.omega, dtype=np.float64).reshape(n, 1 if dim == 2 else 3)
        if self.theta is not None:
            self.theta = np.ascontiguousarray(self.theta, dtype=np.float64).reshape(n)
        if self.contacts is not None:
            pairs, keys, xi = self.contacts
            self.contacts = (
                np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2),
                np.ascontiguousarray(keys, dtype=np.int64).reshape(-1, 2),
                np.ascontiguousarray(xi, dtype=np.float64).reshape(-1, dim),
            )
        if self.vel.shape != (n, dim) or self.diam.shape != (n,) or self.mass.shape != (n,):
            raise ValueError("pos, vel, diam and mass must have shapes (N, dim), (N, dim), (N,), (N,)")

    @property
    def N(self) -> int:
        return self.pos.shape[0]

    @property
    def dim(self) -> int:
        return self.pos.shape[1]

    @property
    def L(self) -> float:
        return float(self.box[0])

    @property
    def plate_particles(self) -> np.ndarray:
        """(n_plate, dim) absolute positions of the plate particles (x unwrapped)."""
        return self.plate_pos[None, :] + self.plate_offsets

    def unwrapped_pos(self) -> np.ndarray:
        return self.pos + self.image * self.box[None, :]

    def _friction_arrays(self) -> dict:
        """The frictional state as the .npz keys it is saved under (empty for frictionless grains)."""
        out = {}
        if self.omega is not None:
            out["omega"] = self.omega
        if self.theta is not None:
            out["theta"] = self.theta
        if self.contacts is not None:
            out.update(
                contact_pairs=self.contacts[0], contact_keys=self.contacts[1], contact_xi=self.contacts[2]
            )
        return out

    def copy(self) -> Packing:
        fr = {k: v.copy() for k, v in self._friction_arrays().items()}
        return Packing(
            **{k: getattr(self, k).copy() for k in ARRAY_FIELDS},
            meta=json.loads(json.dumps(self.meta)),
            image=self.image.copy(),
            **_friction_kwargs(fr),
        )

    def to_npz(self, path) -> None:
        """Write to ``path`` atomically (:func:`grainshear.atomic.atomic_path`), under exactly that name; the
        meta dict is stored as JSON."""
        path = os.fspath(path)
        meta = dict(self.meta)
        meta.setdefault("version", __version__)
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:  # a file object: savez adds no extension
            np.savez(
                fh,
                **{k: getattr(self, k) for k in ARRAY_FIELDS},
                image=self.image,
                **self._friction_arrays(),
                meta=json.dumps(meta),
            )

    @classmethod
    def from_npz(cls, path) -> Packing:
        """Read a packing written by :meth:`to_npz` (or by the LAMMPS cross-check); no pickles are loaded."""
        with np.load(os.fspath(path), allow_pickle=False) as f:
            arrays = {k: f[k] for k in ARRAY_FIELDS}
            meta = json.loads(str(f["meta"])) if "meta" in f.files else {}
            image = f["image"] if "image" in f.files else np.zeros(arrays["pos"].shape, dtype=np.int64)
            fr = {k: f[k] for k in _FRICTION_KEYS if k in f.files}
        return cls(**arrays, meta=meta, image=image, **_friction_kwargs(fr))

    def equals(self, other: Packing) -> bool:
        """Bitwise equality of every array and of meta."""
        mine, theirs = self._friction_arrays(), other._friction_arrays()
        same_friction = mine.keys() == theirs.keys() and all(np.array_equal(mine[k], theirs[k]) for k in mine)
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in ARRAY_FIELDS) and (
            np.array_equal(self.image, other.image) and self.meta == other.meta and same_friction
        )


_FRICTION_KEYS = ("omega", "theta", "contact_pairs", "contact_keys", "contact_xi")


def _friction_kwargs(arrays: dict) -> dict:
    """Packing keyword arguments from the saved frictional arrays."""
    out = {k: arrays[k] for k in ("omega", "theta") if k in arrays}
    if "contact_pairs" in arrays:
        out["contacts"] = (arrays["contact_pairs"], arrays["contact_keys"], arrays["contact_xi"])
    return out
