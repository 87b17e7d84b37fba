"""The plain description of one system: the dimensional constants of a run, built by a geometry
(:mod:`grainshear.model.geometry`) and read by the engine (:mod:`grainshear.engine`, which knows it as
``EngineConfig``). Plain data of the model layer: no numba, and no import of the engine or the parameter sets,
so the arrows point down (model <- engine <- protocols)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SystemDescription:
    """Dimensional constants of one run (units of :mod:`grainshear.units`: D = m = p = 1, or g' = 1).

    K : contact force scale; law : a contact law of :mod:`grainshear.model.laws` ("inverse" or "linear");
    floor : a floor of that registry ("frozen_lattice" or "flat_noslip");
    B_i : (N,) drag coefficients; gravity : g' (riverbed) or 0; flow_rate : v0/H (riverbed) or 0;
    plate_ext : (dim,) total external force on the plate, F_ext; plate_B : drag per plate particle;
    dt, skin, F_tol, v_tol, n_check : integration and stopping rule.
    plate_check : "total" (|F_plate,contact + F_ext| < F_tol, the LAMMPS cross-check's rule) or
        "per_particle" (that force divided by n_plate, the spec's literal wording).
    friction : mu, the Coulomb coefficient (0: frictionless grains, the frictionless engine);
    kt_ratio : k_t / k_n, with k_n = K / D_ij; rot_drag : (B_rot / I) / (B_i / m_i);
    torque_arm : "radius" (a_i = D_i / 2 in torques and sliding velocity alike) or "lammps" (the torques
        use a_i - delta / 2, as LAMMPS's pair_style granular does; for the cross-check only).
    """

    K: float
    law: str
    floor: str
    B_i: np.ndarray
    dt: float
    skin: float
    F_tol: float
    v_tol: float
    n_check: int
    plate_ext: np.ndarray
    plate_B: float
    gravity: float = 0.0
    flow_rate: float = 0.0
    plate_check: str = "total"
    friction: float = 0.0
    kt_ratio: float = 2.0 / 7.0
    rot_drag: float = 1.0
    torque_arm: str = "radius"
