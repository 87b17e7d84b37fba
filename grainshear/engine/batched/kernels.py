"""The Warp kernels of the batched backend: R replicas of one (Sigma, L) point advanced together.

One source for the CPU and for an NVIDIA GPU (Warp compiles it for either). Each kernel is launched over
every particle of every replica (or over the replicas); a thread whose replica is not active returns at once.
Positions are ``vec3d`` in 2D too (z = 0 exactly: every z term then adds +0.0, so 2D arithmetic is that of a
2D code). Units are the caller's (D = m = p = 1 for shear).

Indexing: replica r owns particles ``r * n_all .. (r + 1) * n_all - 1``: grains ``0 .. N-1``, then the n_plate
particles of its rigid top plate, then its n_floor frozen floor particles (as :mod:`grainshear.engine.kernels`).
Per-grain arrays (inverse masses, drag constants, image counts) are indexed ``r * N + i``.

The neighbour list is full (each pair stored in both rows), so forces are gathered, never scattered: no
atomics on forces, and each row is sorted, so results do not depend on the order threads ran in (bit for bit
the same on every run of a device; CPU and GPU may differ at round-off through fused multiply-adds). An entry
is one int32 (:func:`nb_key`) and D_ij is computed from the diameters where it is used: the force loop is
bound by the memory it reads, on a GPU and, with many replicas out of cache, on the CPU.

What the kernels share comes in a few structs, each built once by the stepper, grouped by what they hold:
:class:`Batch` (the sizes and constants of every replica), :class:`Particles` (the particle and grain
arrays), :class:`Plate` (the rigid plates), :class:`Flags` (one entry a replica: masks, counters, error flags,
the MS test's maxima), :class:`Lists` (cells and neighbour rows) and :class:`CellGrid` (the grid of a
rebuild). A kernel's own arguments are what its launches vary: a replica mask, ``kick2`` and ``drift``.
"""

import warp as wp

#: status bits a replica's overflow and error flags may carry
OVERFLOW_CELL = 1
OVERFLOW_LIST = 2


@wp.func
def pair_force(r2: wp.float64, dij: wp.float64, K: wp.float64, law: int):
    """|F| / r of one pair at r2 < dij^2: law 0 is Eq. (A3), K (D_ij / r - 1) / r; law 1 is K (1/r - 1/D_ij)."""
    inv_r = wp.float64(1.0) / wp.sqrt(r2)
    if law == 0:
        return K * (dij * inv_r - wp.float64(1.0)) * inv_r
    return K * (inv_r - wp.float64(1.0) / dij)


@wp.func
def nb_key(j: int, imx: int, imz: int):
    """A neighbour list entry: particle j of the replica (bits 4 and up) and its periodic image along x and z
    (-1, 0, 1; bits 2-3 and 0-1); the pair vector is x_i - x_j - (img_x L, 0, img_z L). Sorting keys sorts by j,
    then by image. One int32 an entry keeps a row in one 64-byte line in 2D: the force loop reads little."""
    return (j << 4) | ((imx + 1) << 2) | (imz + 1)


@wp.struct
class Batch:
    """The sizes and constants shared by every replica: ``N`` grains, ``n_plate`` plate particles and
    ``n_all`` particles in all (floor included) a replica; the box's periodic edge ``L`` (D); the half step
    ``h`` and the step ``dt``; ``half_skin2`` = (skin / 2)^2 (D^2) and the list's ``skin`` (D); the contact
    force's ``K`` and ``law`` (as :func:`pair_force`)."""

    N: int
    n_plate: int
    n_all: int
    L: wp.float64
    h: wp.float64
    dt: wp.float64
    half_skin2: wp.float64
    skin: wp.float64
    K: wp.float64
    law: int


@wp.struct
class Particles:
    """The replicas' particle arrays. Per particle (``r * n_all + i``): positions ``x``, contact forces
    ``F``, diameters ``diam``. Per grain (``r * N + i``): velocities ``v``, positions at the list build
    ``x_ref``, inverse masses ``inv_m``, drag rates ``bm`` (B_i / m_i), half-kick factors ``kc``
    (1 / (1 + h bm)) and periodic image counts ``image``."""

    x: wp.array(dtype=wp.vec3d)
    F: wp.array(dtype=wp.vec3d)
    diam: wp.array(dtype=wp.float64)
    v: wp.array(dtype=wp.vec3d)
    x_ref: wp.array(dtype=wp.vec3d)
    inv_m: wp.array(dtype=wp.float64)
    bm: wp.array(dtype=wp.float64)
    kc: wp.array(dtype=wp.float64)
    image: wp.array(dtype=wp.vec3i)


@wp.struct
class Plate:
    """The replicas' rigid plates. Per replica: position ``pos``, velocity ``vel``, position at the list
    build ``ref``, the sum ``F`` of the contact forces on it. Its particles' offsets ``off`` (n_plate, the
    same for every replica) and their periodic shifts ``shift`` (``r * n_plate + a``); the external force
    ``ext`` on the whole plate and its drag ``B``."""

    pos: wp.array(dtype=wp.vec3d)
    vel: wp.array(dtype=wp.vec3d)
    ref: wp.array(dtype=wp.vec3d)
    F: wp.array(dtype=wp.vec3d)
    off: wp.array(dtype=wp.vec3d)
    shift: wp.array(dtype=wp.vec3d)
    ext: wp.vec3d
    B: wp.float64


@wp.struct
class Flags:
    """One entry a replica: the masks ``active``, ``force`` (its list and forces are due now) and ``need``
    (it rebuilds now); ``moved`` (a particle moved more than skin/2), the counters ``step`` and
    ``rebuilds``; the error flags ``nonfinite``, ``below``, ``above``, ``overflow`` and ``bad_step`` (the
    first step with an overlap); the MS test's largest |F|^2 ``fmax2`` and |v|^2 ``vmax2`` of its grains."""

    active: wp.array(dtype=wp.int32)
    force: wp.array(dtype=wp.int32)
    need: wp.array(dtype=wp.int32)
    moved: wp.array(dtype=wp.int32)
    step: wp.array(dtype=wp.int32)
    rebuilds: wp.array(dtype=wp.int32)
    nonfinite: wp.array(dtype=wp.int32)
    below: wp.array(dtype=wp.int32)
    above: wp.array(dtype=wp.int32)
    overflow: wp.array(dtype=wp.int32)
    bad_step: wp.array(dtype=wp.int32)
    fmax2: wp.array(dtype=wp.float64)
    vmax2: wp.array(dtype=wp.float64)


@wp.struct
class Lists:
    """The cells and neighbour lists: particles a cell ``cell_count`` (``r * ncell + c``) and their indices
    ``cells`` (a row a cell); the neighbour rows ``nb`` (of :func:`nb_key` entries, a row per grain and plate
    particle, ``r * (N + n_plate) + i``) and their lengths ``nb_n``."""

    cell_count: wp.array(dtype=wp.int32)
    cells: wp.array2d(dtype=wp.int32)
    nb: wp.array2d(dtype=wp.int32)
    nb_n: wp.array(dtype=wp.int32)


@wp.struct
class CellGrid:
    """The cell grid of a rebuild: ``ncx x ncy x ncz`` cells of ``1 / hx`` along x (and z) and ``1 / hy``
    along y (D), from y = ``y0``."""

    hx: wp.float64
    hy: wp.float64
    y0: wp.float64
    ncx: int
    ncy: int
    ncz: int


@wp.kernel
def plate_kernel(
    mask: wp.array(dtype=wp.int32), bt: Batch, pa: Particles, pl: Plate, fl: Flags, kick2: int, drift: int
):
    """One replica's rigid plate: (``kick2`` 1) sum the contact force on it into its F and do the second half
    kick (``kick2`` 2: only the sum); (``drift``) the next first half kick and drift, its particles placed,
    ``moved`` set when it moved more than skin/2 since the list build, and the step counted. As run_kernel's
    plate, per particle."""
    r = wp.tid()
    if mask[r] == 0:
        return
    base = r * bt.n_all + bt.N
    one = wp.float64(1.0)
    npl = wp.float64(float(bt.n_plate))
    pv = pl.vel[r]
    if kick2 != 0:
        s = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
        for a in range(bt.n_plate):
            s = s + pa.F[base + a]
        pl.F[r] = s
        if kick2 == 1:
            fpp = (s + pl.ext) / npl
            pv = (pv + bt.h * fpp) / (one + bt.h * pl.B)
    if drift != 0:
        fpp = (pl.F[r] + pl.ext) / npl
        pv = pv + bt.h * (fpp - pl.B * pv)
        pp = pl.pos[r] + bt.dt * pv
        pl.pos[r] = pp
        for a in range(bt.n_plate):
            pa.x[base + a] = pp + pl.off[a] - pl.shift[r * bt.n_plate + a]
        d = pp - pl.ref[r]
        if wp.dot(d, d) > bt.half_skin2:
            fl.moved[r] = 1
        fl.step[r] = fl.step[r] + 1
    pl.vel[r] = pv


@wp.kernel
def grain_kernel(bt: Batch, pa: Particles, fl: Flags, kick2: int, drift: int):
    """One grain of an active replica: (``kick2``) v = (v + h F/m) / (1 + h B/m); (``drift``)
    v += h (F/m - (B/m) v), x += dt v, ``moved[r]`` set (a plain store of 1) when it moved more than skin/2
    since the list build."""
    g = wp.tid()
    r = g / bt.N
    if fl.active[r] == 0:
        return
    p = r * bt.n_all + (g - r * bt.N)
    im = pa.inv_m[g]
    a = pa.F[p] * im
    vi = pa.v[g]
    if kick2 != 0:
        vi = (vi + bt.h * a) * pa.kc[g]
    if drift != 0:
        vi = vi + bt.h * (a - pa.bm[g] * vi)
        xi = pa.x[p] + bt.dt * vi
        pa.x[p] = xi
        d = xi - pa.x_ref[g]
        if wp.dot(d, d) > bt.half_skin2:
            fl.moved[r] = 1
    pa.v[g] = vi


@wp.kernel
def check_kernel(bt: Batch, pa: Particles, pl: Plate, fl: Flags, has_plate: int):
    """The grains' part of the MS test: largest |F|^2 and |v|^2 per active replica, and the error flags of
    run_kernel (a non-finite force or speed, a grain below the floor or above the plate). Flags are plain
    stores of 1."""
    g = wp.tid()
    r = g / bt.N
    if fl.active[r] == 0:
        return
    p = r * bt.n_all + (g - r * bt.N)
    f = pa.F[p]
    w = pa.v[g]
    f2 = wp.dot(f, f)
    w2 = wp.dot(w, w)
    big = wp.float64(1e300)
    if not (f2 < big and w2 < big):
        fl.nonfinite[r] = 1
    else:
        wp.atomic_max(fl.fmax2, r, f2)
        wp.atomic_max(fl.vmax2, r, w2)
    y = pa.x[p][1]
    if y < wp.float64(0.0):
        fl.below[r] = 1
    if has_plate != 0 and y > pl.pos[r][1]:
        fl.above[r] = 1


@wp.kernel
def rebuild_begin_kernel(pl: Plate, fl: Flags, ls: Lists, ncell: int):
    """Per replica: a rebuild is needed when a particle moved more than skin/2 since the last (or ``force``);
    then empty its ``ncell`` cells, keep the plate's reference position, clear ``moved`` and count the
    rebuild."""
    r = wp.tid()
    n = 0
    if fl.active[r] != 0 and (fl.force[r] != 0 or fl.moved[r] != 0):
        n = 1
        for c in range(ncell):
            ls.cell_count[r * ncell + c] = 0
        pl.ref[r] = pl.pos[r]
        fl.moved[r] = 0
        fl.rebuilds[r] = fl.rebuilds[r] + 1
    fl.need[r] = n


@wp.func
def cell_coords(xi: wp.vec3d, grid: CellGrid):
    cx = wp.min(grid.ncx - 1, wp.max(0, int(xi[0] * grid.hx)))
    cy = wp.min(grid.ncy - 1, wp.max(0, int((xi[1] - grid.y0) * grid.hy)))
    cz = 0
    if grid.ncz > 1:
        cz = wp.min(grid.ncz - 1, wp.max(0, int(xi[2] * grid.hx)))
    return wp.vec3i(cx, cy, cz)


@wp.kernel
def bin_kernel(bt: Batch, pa: Particles, pl: Plate, fl: Flags, ls: Lists, grid: CellGrid):
    """Per particle of a replica that rebuilds: wrap it (grains: x and z into [0, L), counting images, as
    wrap_kernel; plate particles: from the plate's position) and put it into its cell (clamped along y)."""
    t = wp.tid()
    L = bt.L
    ncx = grid.ncx
    ncy = grid.ncy
    ncz = grid.ncz
    r = t / bt.n_all
    if fl.need[r] == 0:
        return
    i = t - r * bt.n_all
    xi = pa.x[t]
    if i < bt.N:
        g = r * bt.N + i
        im = pa.image[g]
        c = wp.floor(xi[0] / L)
        if c != wp.float64(0.0):
            xi[0] = xi[0] - c * L
            im[0] = im[0] + int(c)
            if xi[0] >= L:
                xi[0] = xi[0] - L
                im[0] = im[0] + 1
        if ncz > 1:
            c = wp.floor(xi[2] / L)
            if c != wp.float64(0.0):
                xi[2] = xi[2] - c * L
                im[2] = im[2] + int(c)
                if xi[2] >= L:
                    xi[2] = xi[2] - L
                    im[2] = im[2] + 1
        pa.image[g] = im
        pa.x[t] = xi
    elif i < bt.N + bt.n_plate:
        a = i - bt.N
        px = pl.pos[r] + pl.off[a]
        s = wp.vec3d(wp.floor(px[0] / L) * L, wp.float64(0.0), wp.float64(0.0))
        if ncz > 1:
            s[2] = wp.floor(px[2] / L) * L
        pl.shift[r * bt.n_plate + a] = s
        xi = px - s
        pa.x[t] = xi
    cc = cell_coords(xi, grid)
    ncell = ncx * ncy * ncz
    cell = r * ncell + (cc[2] * ncy + cc[1]) * ncx + cc[0]
    slot = wp.atomic_add(ls.cell_count, cell, 1)
    if slot < ls.cells.shape[1]:
        ls.cells[cell, slot] = i
    else:
        fl.overflow[r] = 1


@wp.kernel
def list_kernel(bt: Batch, pa: Particles, fl: Flags, ls: Lists, grid: CellGrid):
    """The full neighbour row of one grain (every other particle within D_ij + skin) or plate particle (its
    grains): one key per neighbour, :func:`nb_key` of j and its periodic image, the row sorted by key (so by j,
    then the image: independent of the order the cells were filled in)."""
    t = wp.tid()
    N = bt.N
    n_all = bt.n_all
    L = bt.L
    ncx = grid.ncx
    ncy = grid.ncy
    ncz = grid.ncz
    nm = N + bt.n_plate
    r = t / nm
    if fl.need[r] == 0:
        return
    i = t - r * nm
    p = r * n_all + i
    xi = pa.x[p]
    di = pa.diam[p]
    cc = cell_coords(xi, grid)
    ncell = ncx * ncy * ncz
    cap = ls.nb.shape[1]
    cell_cap = ls.cells.shape[1]
    n = int(0)  # noqa: UP018 - Warp needs a typed variable to mutate it in a dynamic loop
    zr = 0
    if ncz > 1:
        zr = 1
    for oz in range(-zr, zr + 1):
        czz = cc[2] + oz
        imz = 0
        if czz < 0:
            czz = czz + ncz
            imz = -1
        elif czz >= ncz:
            czz = czz - ncz
            imz = 1
        for oy in range(-1, 2):
            cyy = cc[1] + oy
            if cyy >= 0 and cyy < ncy:
                for ox in range(-1, 2):
                    cxx = cc[0] + ox
                    imx = 0
                    if cxx < 0:
                        cxx = cxx + ncx
                        imx = -1
                    elif cxx >= ncx:
                        cxx = cxx - ncx
                        imx = 1
                    cell = r * ncell + (czz * ncy + cyy) * ncx + cxx
                    m = wp.min(ls.cell_count[cell], cell_cap)
                    for q in range(m):
                        j = ls.cells[cell, q]
                        ok = j != i
                        if i >= N and j >= N:
                            ok = False
                        if ok:
                            s = wp.vec3d(
                                wp.float64(float(imx)) * L, wp.float64(0.0), wp.float64(float(imz)) * L
                            )
                            d = xi - (pa.x[r * n_all + j] + s)
                            rc = wp.float64(0.5) * (di + pa.diam[r * n_all + j]) + bt.skin
                            if wp.dot(d, d) < rc * rc:
                                if n < cap:
                                    ls.nb[p - r * n_all + r * nm, n] = nb_key(j, imx, imz)
                                n = n + 1
    row = p - r * n_all + r * nm
    if n > cap:
        fl.overflow[r] = 2
        n = cap
    # insertion sort of the row: the order the threads filled the cells in must not matter
    for a in range(1, n):
        key = ls.nb[row, a]
        b = a - 1
        while b >= 0 and ls.nb[row, b] > key:
            ls.nb[row, b + 1] = ls.nb[row, b]
            b = b - 1
        ls.nb[row, b + 1] = key
    ls.nb_n[row] = n
    if i < N:
        pa.x_ref[r * N + i] = xi


@wp.kernel
def forces_kernel(mask: wp.array(dtype=wp.int32), bt: Batch, pa: Particles, fl: Flags, ls: Lists):
    """Contact force on one grain or plate particle of a replica in ``mask``, gathered over its row; a pair
    closer than half its contact distance records the replica's step in ``bad_step`` (atomic min)."""
    t = wp.tid()
    L = bt.L
    nm = bt.N + bt.n_plate
    r = t / nm
    if mask[r] == 0:
        return
    p = r * bt.n_all + (t - r * nm)
    base = r * bt.n_all
    xi = pa.x[p]
    di = pa.diam[p]
    f = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    quarter = wp.float64(0.25)
    half = wp.float64(0.5)
    for q in range(ls.nb_n[t]):
        key = ls.nb[t, q]
        j = base + (key >> 4)
        xj = pa.x[j]
        sx = wp.float64(float(((key >> 2) & 3) - 1)) * L
        sz = wp.float64(float((key & 3) - 1)) * L
        d = wp.vec3d(xi[0] - xj[0] - sx, xi[1] - xj[1], xi[2] - xj[2] - sz)
        r2 = wp.dot(d, d)
        dij = half * (di + pa.diam[j])
        qq = dij * dij
        # |F|/r is 0 for a pair out of contact and the sum adds 0 * d (the same sum: x + 0 = x), so the loop
        # has no data-dependent branch around the sum (a mispredicted one per neighbour halves the CPU's speed)
        c = wp.float64(0.0)
        if r2 < qq:
            if r2 < quarter * qq:
                wp.atomic_min(fl.bad_step, r, fl.step[r])
            c = pair_force(r2, dij, bt.K, bt.law)
        f = f + c * d
    pa.F[p] = f
