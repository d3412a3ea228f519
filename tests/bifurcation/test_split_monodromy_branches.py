"""Branches traced on the default path have the special points of the former paths on both
paper cases.

The default path: split monodromy (``monodromy_rtol=1e-7``), forward difference dF/df,
cubic Hermite predictor, derivatives extrapolated to the predicted point, location by
inverse quadratic interpolation with Hermite guesses, grazing-margin brackets of the last
orbit, the monitor's samples integrated with the corrector's last residual, and the
monodromy's columns in the modal coordinates of the mean-stiffness model. The former path
(``REFERENCE_PATHS["former"]``): the monodromy integrated with the state, central
difference, tangent predictor, the last point's derivatives, regula falsi location, two
integrations per margin evaluation and one more for the monitor, the monodromy's columns
in the state's coordinates.

Folds and grazings are located from residuals and orbit samples integrated at ``rtol`` in
both paths, to the same location tolerance, and a fold's parameter value is stationary in
the arclength, so the paths' special points differ by far less than the 1e-6 relative of
the issue (measured: 4.4e-10 on the rotational branch, 1.8e-10 on the translational one,
both within the location tolerance); multipliers differ by the monodromy pass's error
(measured <= 1.2e-5).
"""

from __future__ import annotations

import numpy as np
import pytest

from gearbif.bifurcation import OrbitContinuationOptions, continue_orbits
from gearbif.bifurcation.orbit_branch import REFERENCE_PATHS
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model

LOCATION_TOL = 1e-6     # relative
FORMER = REFERENCE_PATHS["former"]
RMS_TOL = 1e-6          # relative, RMS at the special points
MU_TOL = 1e-4


def _keyed(points):
    out, seen = {}, {}
    for sp in points:
        k = (sp.kind, sp.mesh, sp.side)
        seen[k] = seen.get(k, 0) + 1
        out[k + (seen[k],)] = sp
    return out


def _compare(split, joint):
    assert OrbitContinuationOptions().monodromy_rtol is not None
    a, b = _keyed(split.special_points), _keyed(joint.special_points)
    assert set(a) == set(b) and len(a) > 0
    kinds = {k[0] for k in a}
    for k in a:
        pa, pb = a[k].mesh_frequency_hz, b[k].mesh_frequency_hz
        assert abs(pa - pb) <= LOCATION_TOL * abs(pb), (k, pa, pb)
        assert abs(a[k].rms - b[k].rms) <= RMS_TOL * abs(b[k].rms), k
        if a[k].multiplier is not None:
            assert abs(a[k].multiplier - b[k].multiplier) <= MU_TOL, k
    # the branches pass through the same sequence of stable and unstable segments (their
    # rows differ: the tangents, hence the arclength points, are not the same)
    def runs(stable):
        flags = [bool(v) for v in np.asarray(stable)]
        return [v for k, v in enumerate(flags) if k == 0 or v != flags[k - 1]]
    assert runs(split.stable) == runs(joint.stable)
    assert runs(split.stable) and len(split) > 0.8 * len(joint)
    return kinds


def _work(branch) -> int:
    """Right-hand sides integrated by the flow map and the monitor (counted, not timed)."""
    c = branch.counters
    return c["rhs_evaluations"] + c["monitor_rhs_evaluations"]


def test_rotational_branch_has_the_joint_paths_folds_and_grazings(rot_model, rot_branch):
    joint = continue_orbits(rot_model, 1500.0, 1950.0,
                            options=OrbitContinuationOptions(**FORMER))
    kinds = _compare(rot_branch, joint)
    assert {"fold", "grazing"} <= kinds
    assert rot_branch.counters["jacobian_products"] < joint.counters["jacobian_products"]
    previous = continue_orbits(rot_model, 1500.0, 1950.0,
                               options=OrbitContinuationOptions(**REFERENCE_PATHS["previous"]))
    _compare(rot_branch, previous)
    # fewer right-hand sides per point (measured 4382 against 7444 and 8510)
    per_point = {name: _work(br) / len(br) for name, br in
                 (("default", rot_branch), ("previous", previous), ("former", joint))}
    assert per_point["default"] < 0.8 * per_point["previous"] < 0.8 * per_point["former"]
    assert rot_branch.counters["monitor_integrations"] < 0.2 * len(rot_branch)


@pytest.mark.slow
def test_translational_branch_has_the_joint_paths_grazings():
    model = build_model(load_case("masoumi2015-translational"))
    split = continue_orbits(model, 7500.0, 7000.0, options=OrbitContinuationOptions(max_steps=20))
    joint = continue_orbits(model, 7500.0, 7000.0,
                            options=OrbitContinuationOptions(max_steps=20, **FORMER))
    kinds = _compare(split, joint)
    assert "grazing" in kinds
    assert _work(split) / len(split) < 0.8 * _work(joint) / len(joint)


def test_options_validate_the_monodromy_tolerance_and_the_predictor():
    from gearbif.model.case import CaseError

    with pytest.raises(CaseError, match="options.monodromy_rtol"):
        OrbitContinuationOptions(rtol=1e-9, monodromy_rtol=1e-11)
    with pytest.raises(CaseError, match="options.monodromy_rtol"):
        OrbitContinuationOptions(monodromy_rtol=0.0)
    with pytest.raises(CaseError, match="options.predictor"):
        OrbitContinuationOptions(predictor="quadratic")
    assert OrbitContinuationOptions(monodromy_rtol=None).monodromy_rtol is None


@pytest.mark.parametrize("case, f", [("masoumi2015-rotational", 1800.0),
                                     ("masoumi2015-translational", 7200.0)])
def test_forward_dfdp_matches_the_central_one_with_one_flow(case, f, rot_model):
    """At a corrected point the forward difference reuses the cached residual: one flow
    instead of two, and the same dF/df within the integration noise of the differences
    (rtol / h = 1e-9 / 1e-6; measured 1.7e-5 and 1.3e-5 relative)."""
    from gearbif.bifurcation.orbit_problem import OrbitProblem
    from gearbif.periodic import GearFlowMap, gear_periodic_orbit

    model = rot_model if case == "masoumi2015-rotational" else build_model(load_case(case))
    orbit = gear_periodic_orbit(model, f, transient_periods=20, rtol=1e-9)
    assert orbit.converged
    out = {}
    for difference in ("central", "forward"):
        fm = GearFlowMap(model, 1, rtol=1e-9, monodromy_rtol=1e-7)
        prob = OrbitProblem(fm, f, dfdp_difference=difference)
        u = orbit.x0 / prob.scale
        prob.residual(u, 1.0)
        prob.jacobian(u, 1.0)
        before = fm.counters.flow_evaluations
        out[difference] = prob.dfdp(u, 1.0)
        assert fm.counters.flow_evaluations - before == (2 if difference == "central" else 1)
    ref = np.abs(out["central"]).max()
    assert np.abs(out["forward"] - out["central"]).max() <= 2e-4 * ref
