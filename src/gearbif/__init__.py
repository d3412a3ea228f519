"""gearbif: nonlinear dynamics of planetary gears.

Continuation and bifurcation analysis, event-located simulation across backlash
contact changes, chaos diagnostics and regime maps for the lumped-parameter
planetary gear model of Masoumi, Pellicano, Samani & Barbieri (Nonlinear
Dynamics 80, 2015).

The names below are imported on first use (:mod:`gearbif._lazy`), so that
``import gearbif`` does not compile or load the numba kernels.
"""

from ._lazy import lazy_exports
from ._version import __version__

_EXPORTS = {name: ".model" for name in (
    "Body", "Case", "CaseError", "CaseWarning", "Damping", "GearModel", "Mesh", "build_model",
    "builtin_case_names", "dumps_case", "load_case", "modal_analysis")}
_EXPORTS.update({name: ".integrate" for name in (
    "SimulationOptions", "SimulationResult", "simulate")})

lazy_exports(__name__, _EXPORTS)

__all__ = ["__version__", "Body", "Case", "CaseError", "CaseWarning", "Damping", "Mesh",
           "GearModel", "build_model", "load_case", "dumps_case", "builtin_case_names",
           "modal_analysis", "simulate", "SimulationOptions", "SimulationResult"]
