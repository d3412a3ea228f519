"""Period-doubling curves of gear orbits in (mesh frequency, torque), drawn on the map.

The paper's rotational case is positively homogeneous in the torque while no back-side
contact occurs (see test_fold_curve.py): T -> alpha T maps orbits to orbits with the same
multipliers, so every period-doubling curve is the vertical line f = f_PD. Shifting the
ring-planet mesh phase of one planet keeps the homogeneity but breaks the exchange symmetry
of the planets, which in the equally phased case makes the period-doubling multipliers
cross -1 in pairs (a degenerate crossing that the extended system must refuse).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gearbif import build_model, load_case
from gearbif.bifurcation import FoldCurveOptions, continue_orbits
from gearbif.bifurcation.multiplier_curve import neimark_sacker_curve, period_doubling_curve
from gearbif.model.case import CaseError
from gearbif.periodic import GearFlowMap


@pytest.fixture(scope="module")
def phased():
    case = load_case("masoumi2015-rotational")
    case = case.with_(name="rotational-phased",
                      ring_planet=dataclasses.replace(case.ring_planet, phase=(0.0, 0.0, 0.08)))
    model = build_model(case)
    return model, continue_orbits(model, 1700.0, 1800.0)


def test_period_doubling_curve_of_the_homogeneous_model_is_vertical(phased):
    model, branch = phased
    pds = [sp for sp in branch.specials("period_doubling")
           if abs(sp.unstable_after - sp.unstable_before) == 1]
    assert pds, [(sp.kind, sp.mesh_frequency_hz) for sp in branch.special_points]
    pd = pds[0]
    curve = period_doubling_curve(model, pd, 1300.0, options=FoldCurveOptions(max_steps=6))
    assert curve.kind == "period_doubling" and curve.status == "bound"
    assert curve.torque[-1] == pytest.approx(1300.0) and len(curve) >= 3
    np.testing.assert_allclose(curve.mesh_frequency_hz, pd.mesh_frequency_hz, rtol=1e-8)
    # every point is a period-1 orbit with a multiplier -1
    fm = GearFlowMap(model, 1, "mesh_frequency", {"torque": float(curve.torque[-1])})
    x = curve.states[-1]
    x_end, M, info = fm(x, float(curve.mesh_frequency_hz[-1]), True)
    assert info.ok and np.linalg.norm(x_end - x) < 1e-6 * fm.state_scale
    assert np.min(np.abs(np.linalg.eigvals(M) + 1.0)) < 1e-5
    d = curve.to_dict()
    assert d["kind"] == "period_doubling" and len(d["torque"]) == len(curve)


def test_degenerate_period_doubling_is_refused(rot_model, rot_branch):
    pd = [sp for sp in rot_branch.specials("period_doubling")
          if abs(sp.unstable_after - sp.unstable_before) == 2][0]
    with pytest.raises(CaseError, match="multipliers lie at -1 together"):
        period_doubling_curve(rot_model, pd, 1300.0)


def test_wrong_kind_is_refused(phased):
    model, branch = phased
    fold = branch.specials("fold")[0]
    with pytest.raises(CaseError, match="not a neimark_sacker"):
        neimark_sacker_curve(model, fold, 1300.0)
    with pytest.raises(CaseError, match="not a period_doubling"):
        period_doubling_curve(model, fold, 1300.0)
