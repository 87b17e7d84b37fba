"""The one statement of units in grainshear.

Simple shear: lengths in the small-grain diameter D, masses in the small-grain mass m, stresses in the applied
normal stress p; so D = m = p = 1 and time is in sqrt(m / (p D^(d-2))). Riverbed: D = m = g' = 1, forces in
m g', time in sqrt(D / g'). The dimensionless groups of the paper (Eqs. 1-6) then give the dimensional
constants directly:

* kappa = K / (p D^(d-1))  ->  K = kappa        (force scale of the contact law)
* Gamma = B / sqrt(m p D^(d-2))  ->  B = Gamma  (drag coefficient of a grain)
* Sigma = tau / p  ->  tau = Sigma              (shear stress on the plate)
* riverbed: kappa' = K/(m g'), Gamma' = (B/m)/sqrt(g'/D), Sigma' = B v0/(m g')  ->  v0 = Sigma' / Gamma'
"""

import math

#: Small-grain diameter, mass and applied normal stress (or buoyant weight m g' in the riverbed).
D = 1.0
m = 1.0
p = 1.0


def spring_constant(kappa: float) -> float:
    """K in units of p D^(d-1) (riverbed: m g'); numerically equal to kappa."""
    return float(kappa) * p * D


def drag_coefficient(Gamma: float) -> float:
    """B in units of sqrt(m p D^(d-2)) (riverbed: m sqrt(g'/D)); numerically equal to Gamma."""
    return float(Gamma) * math.sqrt(m * p)


def shear_stress(sigma: float) -> float:
    """tau = Sigma p, in units of p."""
    return float(sigma) * p


def time_step(kappa: float, dt_factor: float = 0.1) -> float:
    """dt = dt_factor sqrt(m_small / K'), K' = K / D the pair stiffness; in units of sqrt(m/(p D^(d-2)))."""
    return dt_factor * math.sqrt(m / (spring_constant(kappa) / D))
