"""The named containers the kernels receive: the state and the constants of one system.

Choice: ``collections.namedtuple`` of numpy arrays and scalars. Numba passes a namedtuple as one LLVM struct
of its fields (the same arrays, no copy, no boxing inside compiled code), a kernel reads ``g.x`` or
``m.K`` by name, and a kernel that reallocates an array (the Verlet list grows) returns a new tuple of the
same type. The alternatives: structured arrays hold fields of one shape only (no (N_all, dim) positions
beside an (N + 1,) list start); jitclasses cannot be cached to disk (``cache=True``), so every process
would compile the engine again. Namedtuples are also typed by their fields: ``Model.plate_ext`` is a tuple of
``dim`` floats, so ``len(m.plate_ext)`` is a compile-time constant and each kernel is compiled once for 2D
and once for 3D from one source, with the z terms of 2D removed by the compiler.

Build them with :func:`model_of` and friends from a :class:`~grainshear.engine.integrate.Simulation`: the
arrays are the simulation's own (kernels write into them).

Units are the caller's (D = m = p = 1 for simple shear, D = m = g' = 1 for the riverbed).
"""

from collections import namedtuple

#: every particle's mutable state and per-grain constants (grains 0..N-1, plate, floor particles):
#: x (N_all, dim) positions, v (N, dim) velocities, F (N_all, dim) forces, diam (N_all,), mass, inv_m, B_i,
#: bm = B_i / m_i, kc = 1 / (1 + (dt/2) bm) (N,), image (N, dim) periodic images, touch (N,) on the flat
#: floor, perm (N,) original index of the grain in each slot
Grains = namedtuple("Grains", "x v F diam mass inv_m B_i bm kc image touch perm")
#: the boundaries' mutable state: the plate's position and velocity (dim,), its particles' offsets and wrap
#: shifts (n_plate, dim), and the flat floor's reaction wall_F (dim,)
Bounds = namedtuple("Bounds", "plate_pos plate_vel plate_off plate_shift wall_F")
#: the half Verlet list: start (N + 1,), j (cap,), img (cap, 2) periodic image of j along x and z,
#: geo (cap, dim) per-pair (s_x, D_ij[, s_z]), the reference positions of the last build (x_ref, plate_ref), and
#: counters (4,) int64 (counters[0]: rebuilds)
Verlet = namedtuple("Verlet", "start j img geo x_ref plate_ref counters")
#: the constants of the model and of its integration (see EngineConfig): N, L, K, law (code), floor_kind
#: (code), gravity, flow_rate, plate_ext (a tuple of dim floats: F_ext), plate_B, dt, skin, n_check, F_tol,
#: v_tol, plate_check_scale
Model = namedtuple(
    "Model",
    "N L K law floor_kind gravity flow_rate plate_ext plate_B dt skin n_check F_tol v_tol plate_check_scale",
)
#: one call's drive: the global step on entry, the steps to do, the plate's initial position (for the
#: strain gamma) and the strain cap (0: none)
Drive = namedtuple("Drive", "step0 n_steps x0_plate y0_plate strain_cap")
#: frictional grains' rotational state: w (N, 1 or 3) angular velocities, theta (N,) 2D angles, T torques
#: (N, 1 or 3), inv_I (N,), br (N,) rotational drag rate, hist (cap, dim) each listed pair's tangential
#: stretch, work (2,) frictional work and spare
Spin = namedtuple("Spin", "w theta T inv_I br hist work")
#: the tangential law's constants: k_t / k_n, the Coulomb mu, the torque arm (0 radius, 1 LAMMPS's)
Tangential = namedtuple("Tangential", "kt_ratio mu arm")
#: the FIRE finish's rule: see :func:`.fire_finish.finish_kernel`
FireRule = namedtuple("FireRule", "switch_F steady hist_every verify_tol dt_max max_fire_iter hand_back")
#: the FIRE finish's bookkeeping (``state``, slots S_*) and the state saved at an attempt's start
FireSaved = namedtuple(
    "FireSaved", "state xs vs Fs consts_s image_s touch_s perm_s plate_s plate_shift_s pred pred_plate"
)


def grains_of(s) -> Grains:
    """The :class:`Grains` of a Simulation ``s`` (its own arrays)."""
    return Grains(s.x, s.v, s.F, s.diam, s.mass, s.inv_m, s.B_i, s.bm, s.kc, s.image, s.touch, s.perm)


def bounds_of(s) -> Bounds:
    return Bounds(s.plate_pos, s.plate_vel, s.plate_off, s.plate_shift, s.wall_F)


def verlet_of(s) -> Verlet:
    return Verlet(s.nb_start, s.nb_j, s.nb_img, s.nb_geo, s.x_ref, s.plate_ref, s.counters)


def model_of(s, n_check: int | None = None) -> Model:
    """The :class:`Model` of a Simulation ``s``; ``n_check`` overrides the configuration's."""
    c = s.config
    return Model(
        int(s.N), float(s.L), float(c.K), int(s.law), int(s.floor_kind), float(c.gravity), float(c.flow_rate),
        tuple(float(f) for f in s.plate_ext), float(c.plate_B), float(c.dt), float(c.skin),
        int(c.n_check if n_check is None else n_check), float(c.F_tol), float(c.v_tol),
        float(s.plate_check_scale),
    )  # fmt: skip


def drive_of(step0: int, n_steps: int, x0_plate: float, y0_plate: float, strain_cap: float) -> Drive:
    return Drive(int(step0), int(n_steps), float(x0_plate), float(y0_plate), float(strain_cap))
