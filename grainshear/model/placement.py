"""Dense random initial placement in O(N): random centres pushed apart until no two grains overlap.

Random sequential addition (:func:`grainshear.model.packing.random_sequential_addition`) compares every
attempt with every grain placed so far (O(N^2)) and cannot place the 3D mixture above phi ~ 0.3 (it jams
near 0.38 for equal spheres). Here every grain starts at a uniformly random centre in its slab, at the
packing fraction asked for, and the overlaps are removed by repeated pushes: each overlapping pair is moved
apart along its axis by its overlap (a Jacobi step, shared equally), grains stay between the walls, until no
pair overlaps (to ``tol`` of its contact distance). Pairs are found with a cell list of cells at least one
largest diameter wide, so each sweep costs O(N) (:class:`PlacementStats` counts the pair checks).

Lengths in D. Periodic along x (and z) with period L; hard walls at y_lo and y_hi (centres kept D_i/2 away).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

#: how far apart an overlapping pair is pushed, in units of its overlap (a little over 1: fewer sweeps)
PUSH_FACTOR = 1.3
#: Verlet skin of the push loop's pair list, in units of the largest diameter
SKIN = 0.25
#: margin left between grains by the "pushed" placement, in units of the contact distance
PUSH_GAP = 0.05


@dataclass
class PlacementStats:
    """Work done by one placement: sweeps of the push loop, pair checks (candidate pairs whose distance was
    computed, summed over sweeps) and the largest overlap left, relative to the contact distance."""

    sweeps: int = 0
    pair_checks: int = 0
    max_overlap: float = 0.0
    rebuilds: int = 0


def _axis_cells(length: float, cell: float) -> tuple[int, float]:
    n = max(1, int(length // cell))
    return n, length / n


def overlapping_pairs(pos, diam, L, dim, y_lo, y_hi, stats: PlacementStats | None = None, skin: float = 0.0):
    """The pairs (i, j, i < j) of grains closer than their contact distance (D_i + D_j)/2 plus ``skin``.

    A cell list of cells at least ``max(diam)`` wide: each grain is compared with the grains of its own and
    the adjacent cells only (27 in 3D, 9 in 2D), so the work is O(N) at a bounded density.

    Returns
    -------
    i, j : (n,) int64; sep : (n, dim) float64, x_j - x_i (minimum image along the periodic axes);
    dist : (n,) float64; contact : (n,) float64, (D_i + D_j)/2.
    """
    N = len(diam)
    cell = float(diam.max()) + skin
    periodic = [k for k in range(dim) if k != 1]
    n_ax, w_ax, idx = [], [], []
    for k in range(dim):
        if k == 1:
            n, w = _axis_cells(max(y_hi - y_lo, cell), cell)
            c = np.clip(np.floor((pos[:, 1] - y_lo) / w).astype(np.int64), 0, n - 1)
        else:
            n, w = _axis_cells(L, cell)
            c = np.floor(np.mod(pos[:, k], L) / w).astype(np.int64) % n
        n_ax.append(n)
        w_ax.append(w)
        idx.append(c)
    strides = np.cumprod([1, *n_ax[:-1]])
    flat = sum(idx[k] * strides[k] for k in range(dim))
    n_cells = int(np.prod(n_ax))
    counts = np.bincount(flat, minlength=n_cells)
    occ = int(counts.max())
    order = np.argsort(flat, kind="stable")
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.arange(N) - start[flat[order]]
    table = np.full((n_cells, occ), -1, dtype=np.int64)
    table[flat[order], rank] = order
    cells = np.arange(n_cells)
    coords = [(cells // strides[k]) % n_ax[k] for k in range(dim)]
    seen = set()
    out_i, out_j = [], []
    for off in np.ndindex(*([3] * dim)):
        off = np.array(off) - 1
        nb = [coords[k] + off[k] for k in range(dim)]
        ok = (nb[1] >= 0) & (nb[1] < n_ax[1])
        for k in periodic:
            nb[k] = nb[k] % n_ax[k]
        # the same neighbour cell reached by two offsets (fewer than 3 cells along an axis): once
        key = tuple(int(nb[k][0]) - int(coords[k][0]) for k in range(dim)) if n_cells else ()
        nb_flat = sum(nb[k] * strides[k] for k in range(dim))
        pair_cells = np.nonzero(ok)[0]
        if key in seen and all(n_ax[k] >= 3 for k in periodic):
            continue
        seen.add(key)
        a = table[pair_cells][:, :, None]
        b = table[nb_flat[pair_cells]][:, None, :]
        a, b = np.broadcast_arrays(a, b)
        m = (a >= 0) & (b >= 0) & (a < b)
        out_i.append(a[m])
        out_j.append(b[m])
    i = np.concatenate(out_i) if out_i else np.zeros(0, np.int64)
    j = np.concatenate(out_j) if out_j else np.zeros(0, np.int64)
    if len(i):  # offsets aliased onto one cell (fewer than 3 cells along a periodic axis): each pair once
        key = np.unique(i * N + j)
        i, j = key // N, key % N
    if stats is not None:
        stats.pair_checks += len(i)
    sep = pos[j] - pos[i]
    for k in periodic:
        sep[:, k] -= L * np.round(sep[:, k] / L)
    dist = np.sqrt((sep * sep).sum(axis=1))
    contact = 0.5 * (diam[i] + diam[j])
    close = dist < contact + skin
    return i[close], j[close], sep[close], dist[close], contact[close]


def pushed_placement(
    diam: np.ndarray,
    L: float,
    dim: int,
    y_lo: float,
    y_hi: float,
    rng: np.random.Generator,
    tol: float = 1e-6,
    max_sweeps: int = 5_000,
    stats: PlacementStats | None = None,
    gap: float = 0.0,
) -> np.ndarray:
    """Random centres, pushed apart until no pair overlaps by more than ``tol`` of its contact distance.

    Parameters
    ----------
    diam : (N,) diameters in D; L : period along x (and z), in D; dim : 2 or 3; y_lo, y_hi : the walls, in D
        (centres end in [y_lo + D_i/2, y_hi - D_i/2]); rng : numpy Generator (the only randomness).
    tol : float, largest overlap left, relative to the contact distance (default 1e-6: the engine sees
        forces of order kappa tol at most, far below what its first steps tolerate).
    max_sweeps : int, push sweeps before giving up (the region is then too dense: ParameterError).
    stats : PlacementStats or None, filled with the work done.
    gap : float >= 0, push pairs apart to (1 + gap) times their contact distance (a margin between grains,
        as random sequential addition leaves; the walls too keep (1 + gap) D_i / 2 from the centres).

    Returns
    -------
    (N, dim) float64 centres, x (and z) wrapped into [0, L).
    """
    dim = int(dim)
    N = len(diam)
    diam = (1.0 + gap) * np.asarray(diam, dtype=float)
    r = 0.5 * diam
    if np.any(y_hi - y_lo < 2 * r):
        raise ParameterError("the slab is thinner than a grain; lower phi0 (the initial packing fraction)")
    pos = rng.random((N, dim))
    periodic = [k for k in range(dim) if k != 1]
    pos[:, periodic] *= L
    pos[:, 1] = y_lo + r + pos[:, 1] * (y_hi - y_lo - 2 * r)
    stats = stats if stats is not None else PlacementStats()
    skin = SKIN * float(np.max(diam))
    i = j = None
    ref = pos.copy()
    for sweep in range(max_sweeps):
        moved = np.sqrt(((pos - ref) ** 2).sum(axis=1)).max() if i is not None else np.inf
        if moved > 0.5 * skin:  # Verlet list: rebuilt once some grain has moved half the skin
            i, j, _, _, _ = overlapping_pairs(pos, diam, L, dim, y_lo, y_hi, stats, skin=skin)
            ref = pos.copy()
            stats.rebuilds += 1
        sep = pos[j] - pos[i]
        for k in periodic:
            sep[:, k] -= L * np.round(sep[:, k] / L)
        dist = np.sqrt((sep * sep).sum(axis=1))
        stats.pair_checks += len(i)
        contact = 0.5 * (diam[i] + diam[j])
        over = contact - dist
        stats.sweeps = sweep + 1
        worst = float((over / contact).max()) if len(over) else 0.0
        stats.max_overlap = worst
        if worst <= tol:
            break
        hit = over > 0
        ii, jj, sep, dist, over = i[hit], j[hit], sep[hit], dist[hit], over[hit]
        with np.errstate(invalid="ignore", divide="ignore"):
            u = sep / dist[:, None]
        coincident = ~np.isfinite(u).all(axis=1)  # two identical centres: push along a random axis
        if coincident.any():
            v = rng.normal(size=(int(coincident.sum()), dim))
            u[coincident] = v / np.linalg.norm(v, axis=1)[:, None]
        step = (0.5 * PUSH_FACTOR * over)[:, None] * u
        move = np.zeros((N, dim))
        for k in range(dim):
            move[:, k] = np.bincount(jj, step[:, k], minlength=N) - np.bincount(ii, step[:, k], minlength=N)
        pos += move
        pos[:, 1] = np.clip(pos[:, 1], y_lo + r, y_hi - r)
    else:
        raise ParameterError(
            f"could not remove the overlaps of the initial placement in {max_sweeps} sweeps (largest "
            f"overlap {stats.max_overlap:.3g} of a contact distance); lower phi0 (the initial packing fraction)"
        )
    for k in periodic:
        pos[:, k] = np.mod(pos[:, k], L)
    return pos


def place_grains(params, diam: np.ndarray, L: float, dim: int, y_lo: float, y_hi: float, rng) -> np.ndarray:
    """Centres of ``diam`` in the slab [y_lo, y_hi] by ``params.placement`` ("rsa" or "pushed"), in D.

    "pushed" leaves overlaps of at most 1/kappa of a contact distance: those of the MS packing the
    compression makes (its contacts carry forces of order p, overlaps of order p D / K = D / kappa). It
    pushes pairs to (1 + PUSH_GAP) contact distances, leaving margins between grains as random sequential
    addition does (without them the Sigma = 0 packings had more contacts: z without rattlers 5.53 +- 0.02
    against 5.45 +- 0.02 at 3D L = 5, phi0 0.55, 16 seeds); where a very small box cannot take the margin,
    without it.
    """
    from .packing import random_sequential_addition

    if getattr(params, "placement", "rsa") != "pushed":
        return random_sequential_addition(diam, L, dim, y_lo, y_hi, rng)
    try:
        return pushed_placement(diam, L, dim, y_lo, y_hi, rng, tol=1.0 / params.kappa, gap=PUSH_GAP)
    except ParameterError:  # a very small box (L = 2) may not take the margin: place without it
        return pushed_placement(diam, L, dim, y_lo, y_hi, rng, tol=1.0 / params.kappa, gap=0.0)
