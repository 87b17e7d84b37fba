"""Bidisperse grain populations and their random, non-overlapping initial placement.

Lengths in D (small-grain diameter), masses in m (small-grain mass): m_i = D_i^dim.
"""

from __future__ import annotations

import numpy as np

from .._version import __version__
from ..errors import ParameterError


def bidisperse_diameters(N: int, n_large: int, ratio: float, rng: np.random.Generator) -> np.ndarray:
    """(N,) float64 diameters: ``n_large`` grains of diameter ``ratio``, the rest 1, in random order."""
    diam = np.ones(N)
    diam[rng.permutation(N)[:n_large]] = ratio
    return diam


def grain_volume(diam: np.ndarray, dim: int) -> np.ndarray:
    """Area (2D, pi D^2/4) or volume (3D, pi D^3/6) of each grain, in D^dim."""
    diam = np.asarray(diam, dtype=float)
    return np.pi * diam**2 / 4.0 if dim == 2 else np.pi * diam**3 / 6.0


def random_sequential_addition(
    diam: np.ndarray,
    L: float,
    dim: int,
    y_lo: float,
    y_hi: float,
    rng: np.random.Generator,
    max_tries: int = 2000,
    restarts: int = 10,
) -> np.ndarray:
    """Place grains uniformly at random without overlap (random sequential addition).

    Centres lie in x (and z) in [0, L), periodic, and y in [y_lo + D_i/2, y_hi - D_i/2]. Larger grains are
    placed first (the order does not bias the uniform measure of the accepted configurations enough to
    matter at the dilute fractions used, and it avoids failures at the end). Returns (N, dim) float64.

    A grain that finds no free place in ``max_tries`` attempts (the earlier grains happen to block it: about
    1 seed in 40 of 3D L = 3 at phi0 0.3) starts the whole addition again, drawing on from the same ``rng``,
    up to ``restarts`` times; a placement that succeeds the first time is unchanged by this.

    Raises ParameterError when every restart fails (the region is too dense).
    """
    for _ in range(restarts):
        pos = _sequential_addition(diam, L, dim, y_lo, y_hi, rng, max_tries)
        if pos is not None:
            return pos
    raise ParameterError(
        f"could not place the {len(diam)} grains without overlap in {restarts} attempts of random sequential "
        "addition; lower phi0 (the initial packing fraction)"
    )


def _sequential_addition(diam, L, dim, y_lo, y_hi, rng, max_tries) -> np.ndarray | None:
    """One pass of random sequential addition; None when a grain found no place."""
    N = len(diam)
    pos = np.zeros((N, dim))
    order = np.argsort(-diam, kind="stable")
    placed = np.zeros((0, dim))
    placed_d = np.zeros(0)
    periodic = [k for k in range(dim) if k != 1]
    for idx in order:
        r = 0.5 * diam[idx]
        for _ in range(max_tries):
            c = rng.random(dim)
            c[periodic] *= L
            c[1] = y_lo + r + c[1] * (y_hi - y_lo - 2 * r)
            if placed.shape[0]:
                d = placed - c
                for k in periodic:
                    d[:, k] -= L * np.round(d[:, k] / L)
                if np.any((d * d).sum(axis=1) < (0.5 * (placed_d + diam[idx])) ** 2):
                    continue
            break
        else:
            return None
        pos[idx] = c
        placed = np.vstack([placed, c[None, :]])
        placed_d = np.append(placed_d, diam[idx])
    return pos


def lattice_layer(L: int, dim: int, y: float) -> np.ndarray:
    """(L^(dim-1), dim) small-particle sites on a square lattice of spacing 1 at height y (plate or floor)."""
    s = np.arange(L) + 0.5
    if dim == 2:
        return np.column_stack([s, np.full(L, float(y))])
    gx, gz = np.meshgrid(s, s, indexing="ij")
    return np.column_stack([gx.ravel(), np.full(L * L, float(y)), gz.ravel()])


def seed_sequence(seed: int, *key: int) -> np.random.SeedSequence:
    """The SeedSequence of one (geometry, dim, L, seed) combination: no global RNG anywhere."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer (got {seed!r})")
    return np.random.SeedSequence(entropy=int(seed), spawn_key=tuple(int(k) for k in key))


def packing_height_for(total_volume: float, L: int, dim: int, phi: float) -> float:
    """Height h with total_volume / (L^(dim-1) h) = phi."""
    return total_volume / (L ** (dim - 1) * phi)


def bidisperse_layer(
    N: int, n_large: int, ratio: float, dim: int, L: int, phi0: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, float]:
    """The grains of a new packing and the layer they are placed in.

    Returns ``(diam, mass, h)``: the (N,) diameters of :func:`bidisperse_diameters` (``n_large`` of diameter
    ``ratio``, the rest 1, drawn from ``rng``), the masses m_i = D_i^dim in m, and the height h in D of a layer
    of period L (L^(dim-1) across) that holds them at packing fraction ``phi0`` (:func:`packing_height_for`).
    """
    diam = bidisperse_diameters(N, n_large, ratio, rng)
    h = packing_height_for(float(grain_volume(diam, dim).sum()), L, dim, phi0)
    return diam, diam**dim, h


def initial_meta(geometry: str, dim: int, L: int, seed: int, params) -> dict:
    """The ``meta`` of a packing just placed at Sigma = 0: its geometry, dim, L in D, Sigma, seed, every model
    parameter (``params.to_dict()``) and the version of grainshear that placed it."""
    return {
        "geometry": geometry,
        "dim": dim,
        "L": L,
        "sigma": 0.0,
        "seed": int(seed),
        "params": params.to_dict(),
        "version": __version__,
    }


__all__ = [
    "bidisperse_diameters",
    "bidisperse_layer",
    "initial_meta",
    "grain_volume",
    "random_sequential_addition",
    "lattice_layer",
    "seed_sequence",
    "packing_height_for",
]
