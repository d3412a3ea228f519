"""Planetary gear model: cases, case files, assembly, modes, static equilibrium.

The exports are imported on first use (:mod:`gearbif._lazy`): reading a case
file does not load scipy or the numba kernels, building a model does.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    **{name: ".case" for name in ("Body", "Case", "CaseError", "CaseWarning", "Damping",
                                  "Mesh")},
    **{name: ".casefile" for name in ("builtin_case_names", "dumps_case", "load_case",
                                      "loads_case")},
    **{name: ".gear_model" for name in ("GearModel", "StaticEquilibrium", "build_model",
                                        "static_equilibrium")},
    **{name: ".modal" for name in ("ModalResult", "ModeGroup", "modal_analysis")},
    "mesh_phases": ".phasing",
}

lazy_exports(__name__, _EXPORTS)

__all__ = ["Body", "Case", "CaseError", "CaseWarning", "Damping", "Mesh", "load_case",
           "loads_case", "dumps_case", "builtin_case_names", "GearModel", "StaticEquilibrium",
           "build_model", "static_equilibrium", "ModalResult", "ModeGroup", "modal_analysis",
           "mesh_phases"]
