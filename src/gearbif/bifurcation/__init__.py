"""Bifurcation analysis of gear periodic orbits: branches, special points, diagrams.

* :func:`continue_orbits` -- one branch of period-k orbits in mesh frequency or torque
  (:mod:`.orbit_branch`; the problem in :mod:`.gear_problem`, its generic part in
  :mod:`.orbit_problem`);
* :func:`bifurcation_diagram` -- recursive branch switching at period doublings, the
  diagram as a graph (:mod:`.diagram`, start points in :mod:`.switching`);
* :func:`fold_curve`, :func:`grazing_curve` -- two-parameter continuation in
  (mesh frequency, torque) (:mod:`.fold_curve`);
* :func:`continue_system` -- branches of user-defined systems (:mod:`gearbif.systems`) in
  the user's parameter units (:mod:`.system_branch`).

The exports are imported on first use (:mod:`gearbif._lazy`), so that a user system's
branch does not load the gear model.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    **{name: ".diagram" for name in ("BifurcationDiagram", "DiagramOptions", "OrbitExploration",
                                     "bifurcation_diagram", "orbit_diagram",
                                     "period_doubled_branch")},
    **{name: ".fold_curve" for name in ("FoldCurve", "FoldCurveOptions", "fold_curve",
                                        "grazing_curve")},
    **{name: ".orbit_branch" for name in ("SPECIAL_POINT_KINDS", "GearBranch",
                                          "GearSpecialPoint", "OrbitContinuationOptions",
                                          "continue_orbits", "gear_branch")},
    "GearOrbitProblem": ".gear_problem",
    **{name: ".orbit_problem" for name in ("Collapse", "OrbitProblem", "SubharmonicCollapse",
                                           "with_period")},
    **{name: ".switching" for name in ("SwitchStart", "candidate_directions",
                                       "commuting_symmetries", "critical_basis",
                                       "period_doubling_start", "planet_transpositions")},
    **{name: ".system_branch" for name in ("SystemBranch", "SystemBranchOptions",
                                           "SystemSpecialPoint", "continue_system", "system_orbit")},
}

lazy_exports(__name__, _EXPORTS)

__all__ = ["GearBranch", "GearOrbitProblem", "GearSpecialPoint", "OrbitContinuationOptions",
           "continue_orbits", "gear_branch", "SPECIAL_POINT_KINDS",
           "OrbitProblem", "SubharmonicCollapse", "Collapse", "with_period",
           "SwitchStart", "critical_basis", "planet_transpositions", "commuting_symmetries",
           "candidate_directions", "period_doubling_start",
           "DiagramOptions", "OrbitExploration", "BifurcationDiagram", "orbit_diagram",
           "bifurcation_diagram", "period_doubled_branch",
           "FoldCurveOptions", "FoldCurve", "fold_curve", "grazing_curve",
           "SystemBranch", "SystemBranchOptions", "SystemSpecialPoint", "continue_system",
           "system_orbit"]
