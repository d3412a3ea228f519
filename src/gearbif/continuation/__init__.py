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
"""

from .branch import BRANCH_STATUSES, Branch, SpecialPoint, from_jsonable, to_jsonable
from .engine import branch_tangent, continuation
from .events import MULTIPLIER_KINDS, critical_multiplier, multiplier_counts
from .newton import (NewtonResult, arclength_weights, newton_bordered, newton_fixed_parameter,
                     weighted_dot, weighted_norm)
from .options import ContinuationOptions
from .problem import ContinuationProblem
from .switching import (Exploration, diagram_graph, explore, from_json, perturb_along, to_graphml,
                        to_json)
from .twoparam import continue_fold, fold_initial_point, fold_problem, split_fold_state

__all__ = [
    "BRANCH_STATUSES", "Branch", "SpecialPoint", "to_jsonable", "from_jsonable",
    "continuation", "branch_tangent",
    "MULTIPLIER_KINDS", "multiplier_counts", "critical_multiplier",
    "NewtonResult", "newton_bordered", "newton_fixed_parameter", "arclength_weights",
    "weighted_dot", "weighted_norm",
    "ContinuationOptions", "ContinuationProblem",
    "Exploration", "diagram_graph", "explore", "perturb_along", "to_graphml", "to_json",
    "from_json",
    "continue_fold", "fold_initial_point", "fold_problem", "split_fold_state",
]

# equilibria with Hopf points, limit-cycle branches, switching at Hopf points
from .cycles import LimitCycleBranch, continue_limit_cycle  # noqa: E402
from .equilibria import EquilibriumBranch, HopfPoint, continue_equilibria  # noqa: E402
from .hopf import continue_from_hopf, cycle_from_hopf  # noqa: E402

__all__ += ["LimitCycleBranch", "continue_limit_cycle", "EquilibriumBranch", "HopfPoint",
            "continue_equilibria", "continue_from_hopf", "cycle_from_hopf"]
