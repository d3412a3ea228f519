"""Periodic orbits by shooting, Floquet multipliers (a periodic orbit as F(x, p) = 0).

F(x, p) = phi_{kT}(x; p) - x with F_x = M - I (M: monodromy from the variational
equations), so that Newton and the continuation share residual and Jacobian.
"""

from .flowmap import FlowCounters, FlowInfo, FlowMap, GearFlowMap, OdeFlowMap, contact_signature
from .gear_orbits import (GrazingMargins, OrbitSamples, gear_periodic_orbit, grazing_margins,
                          initial_guess, orbit_samples, orbit_samples_and_margins)
from .shooting import (STABILITY_TOL, PeriodicOrbit, ShootingOptions, ShootingSystem,
                       find_periodic_orbit, floquet, is_stable, stability_margin)

__all__ = ["FlowMap", "FlowInfo", "FlowCounters", "GearFlowMap", "OdeFlowMap", "contact_signature",
           "ShootingOptions", "PeriodicOrbit", "ShootingSystem", "find_periodic_orbit", "floquet",
           "stability_margin", "is_stable", "STABILITY_TOL", "gear_periodic_orbit",
           "orbit_samples", "OrbitSamples", "grazing_margins", "GrazingMargins", "initial_guess",
           "orbit_samples_and_margins"]
