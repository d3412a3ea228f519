"""Periodic orbits by shooting, Floquet multipliers (a periodic orbit as F(x, p) = 0).

F(x, p) = phi_{kT}(x; p) - x with F_x = M - I (M: monodromy from the variational
equations), so that Newton and the continuation share residual and Jacobian.

The exports are imported on first use (:mod:`gearbif._lazy`): importing the
package loads neither the gear model nor networkx until they are needed.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("FlowCounters", "FlowInfo", "FlowMap", "GearFlowMap", "OdeFlowMap",
                     "contact_signature"), ".flowmap"),
    **dict.fromkeys(("OrbitSamples", "gear_periodic_orbit", "initial_guess", "orbit_samples"),
                    ".gear_orbits"),
    **dict.fromkeys(("GrazingMargins", "grazing_margins", "orbit_samples_and_margins"),
                    ".grazing"),
    **dict.fromkeys(("STABILITY_TOL", "PeriodicOrbit", "ShootingOptions", "ShootingSystem",
                     "find_periodic_orbit", "floquet", "is_stable", "stability_margin"),
                    ".shooting"),
    **dict.fromkeys(("AutonomousFlow", "CycleFlow"), ".autonomous"),
    **dict.fromkeys(("LimitCycle", "LimitCycleOptions", "find_limit_cycle"), ".limit_cycle"),
}

lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
