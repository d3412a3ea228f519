"""Time integration of the gear model: :func:`simulate` and the kernel driver.

The exports are imported on first use (:mod:`gearbif._lazy`), so that
``gearbif.integrate.result`` (options and results) loads without the kernels.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    **{name: ".flow" for name in ("FlowResult", "default_atol", "gear_flow")},
    **{name: ".result" for name in ("ContactEvent", "SimulationOptions", "SimulationResult")},
    "simulate": ".simulate",
}

lazy_exports(__name__, _EXPORTS)

__all__ = ["simulate", "SimulationOptions", "SimulationResult", "ContactEvent",
           "gear_flow", "FlowResult", "default_atol"]
