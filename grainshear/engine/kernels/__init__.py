"""Every numba kernel of grainshear, one home per piece of physics, composed into the drivers.

- :mod:`.cache`: numba's cache kept consistent with these sources (emptied when any of them changed);
- :mod:`.codes`: status codes and the Verlet list's dtypes;
- :mod:`.containers`: the named containers (namedtuples) the kernels take, and why namedtuples;
- :mod:`.contact`: the contact law: normal (two laws), the flat floor's normal force, the riverbed's body
  forces, the Cundall-Strack tangential spring;
- :mod:`.neighbours`: wrapping, the cell list, the half Verlet list and its per-pair constants, the sort;
- :mod:`.pairs`: the frictionless neighbour loop (one row of the list); the frictional row is its twin in
  :mod:`.friction` (numba reference-counts arrays passed to inlined helpers: see there);
- :mod:`.motion`: the half kicks and drift, the plate's coupling, the MS test and the strain gamma;
- :mod:`.history`: the tangential stretches carried through list rebuilds;
- drivers: :mod:`.frictionless` (run_kernel), :mod:`.friction` (friction_run_kernel), :mod:`.fire` and
  :mod:`.fire_finish` (the FIRE finish); the riverbed is the same drivers with body forces and the flat
  floor.

Pure functions over plain float64 arrays, serial and bit-reproducible. Units are the caller's (D = m = p = 1
for shear, D = m = g' = 1 for the riverbed).
"""

from .cache import drop_stale_cache

drop_stale_cache()  # before any kernel is loaded from numba's cache (see .cache: numba tracks one file each)

from .codes import (  # noqa: E402
    ERR_ABOVE_PLATE,
    ERR_BELOW_FLOOR,
    ERR_NONFINITE,
    ERR_OVERLAP,
    MS_REACHED,
    NB_INDEX_DTYPE,
    NB_START_DTYPE,
    RAN_OUT,
    STRAIN_CAP,
)
from .contact import pair_energy_kernel, pair_force_kernel  # noqa: E402
from .containers import Bounds, Drive, FireRule, FireSaved, Grains, Model, Spin, Tangential, Verlet  # noqa: E402
from .frictionless import forces_kernel, run_kernel  # noqa: E402
from .neighbours import (  # noqa: E402
    brute_force_pairs_kernel,
    build_list_kernel,
    pair_geometry_kernel,
    rebuild_kernel,
    sort_kernel,
    wrap_kernel,
)

__all__ = [
    "Bounds",
    "Drive",
    "ERR_ABOVE_PLATE",
    "ERR_BELOW_FLOOR",
    "ERR_NONFINITE",
    "ERR_OVERLAP",
    "FireRule",
    "FireSaved",
    "Grains",
    "MS_REACHED",
    "Model",
    "NB_INDEX_DTYPE",
    "NB_START_DTYPE",
    "RAN_OUT",
    "STRAIN_CAP",
    "Spin",
    "Tangential",
    "Verlet",
    "brute_force_pairs_kernel",
    "build_list_kernel",
    "forces_kernel",
    "pair_energy_kernel",
    "pair_force_kernel",
    "pair_geometry_kernel",
    "rebuild_kernel",
    "run_kernel",
    "sort_kernel",
    "wrap_kernel",
]
