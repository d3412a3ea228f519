"""Generic pseudo-arclength continuation (knows nothing about gears).

Problem (what), options (how) and branch (result) are kept apart, after
BifurcationKit.jl:

>>> import numpy as np
>>> from gearbif.continuation import ContinuationProblem, ContinuationOptions, continuation
>>> prob = ContinuationProblem(residual=lambda u, p: u**2 + p, p_min=-1.0, p_max=1.0)
>>> br = continuation(prob, np.array([1.0]), -1.0, ContinuationOptions(ds=0.05))
>>> [sp.kind for sp in br.special_points]
['fold']

Modules: :mod:`.problem`, :mod:`.options`, :mod:`.newton` (correctors),
:mod:`.events` (event tests and location), :mod:`.engine` (driver),
:mod:`.branch` (results), :mod:`.switching` (branch switching, diagram graph),
:mod:`.twoparam` (fold curves).


The exports are imported on first use (:mod:`gearbif._lazy`): importing the
package loads neither the gear model nor networkx until they are needed.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("BRANCH_STATUSES", "Branch",
                     "SpecialPoint", "from_jsonable", "to_jsonable"), ".branch"),
    **dict.fromkeys(("branch_tangent", "continuation"), ".engine"),
    **dict.fromkeys(("MULTIPLIER_KINDS", "critical_multiplier", "multiplier_counts"), ".events"),
    **dict.fromkeys(("NewtonResult", "arclength_weights", "newton_bordered",
                     "newton_fixed_parameter", "weighted_dot", "weighted_norm"), ".newton"),
    **dict.fromkeys(("ContinuationOptions",), ".options"),
    **dict.fromkeys(("ContinuationProblem",), ".problem"),
    **dict.fromkeys(("Exploration", "diagram_graph", "explore", "from_json", "perturb_along",
                     "to_graphml", "to_json"), ".switching"),
    **dict.fromkeys(("continue_fold", "fold_initial_point",
                     "fold_problem", "split_fold_state"), ".twoparam"),
    **dict.fromkeys(("LimitCycleBranch", "continue_limit_cycle"), ".cycles"),
    **dict.fromkeys(("EquilibriumBranch", "HopfPoint", "continue_equilibria"), ".equilibria"),
    **dict.fromkeys(("continue_from_hopf", "cycle_from_hopf"), ".hopf"),
}

lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
