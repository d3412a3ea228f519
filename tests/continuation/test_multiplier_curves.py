"""Two-parameter curves of period doublings and Neimark-Sacker points against known curves.

The Mathieu equation's first tongue (``MATHIEU`` of ``multiplier_systems.py``: multiplier -1 of x = 0,
edges delta = 1/4 +- eps/2 - eps^2/8 -+ eps^3/32 - eps^4/384 + O(eps^5)) and a focus
(``FOCUS`` of ``autonomous_systems.py``) whose time-1 map has the Neimark-Sacker curve p2 = -p1 with
angle theta = sqrt(1 - p1^2).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gearbif.continuation import ContinuationOptions
from gearbif.continuation.multiplier_curves import (continue_neimark_sacker,
                                                    continue_period_doubling, flowmap_functions,
                                                    split_neimark_sacker_state,
                                                    split_period_doubling_state)
from gearbif.model.case import CaseError
from gearbif.periodic.system_flowmap import SystemFlowMap
from gearbif.systems import compile_system
from autonomous_systems import FOCUS
from multiplier_systems import MATHIEU, mathieu_edges

DAMPING = 1e-3        # separates the two multipliers at the edge (-1 and -exp(-2 pi c))


@pytest.fixture(scope="module")
def mathieu():
    fm = SystemFlowMap(compile_system(MATHIEU), ("delta", "eps"), {"c": DAMPING}, rtol=1e-11,
                       atol=1e-13)
    return flowmap_functions(fm)


def _scipy_monodromy(delta, eps):
    def f(t, z):
        x, v, a, b, c, d = z
        k = delta + eps * np.cos(t)
        return [v, -DAMPING * v - k * x, c, d, -k * a - DAMPING * c, -k * b - DAMPING * d]
    sol = solve_ivp(f, (0, 2 * np.pi), [0, 0, 1, 0, 0, 1], rtol=1e-12, atol=1e-13,
                    method="DOP853")
    return sol.y[2:, -1].reshape(2, 2)


@pytest.mark.parametrize("side", [0, 1])
def test_mathieu_tongue_edges(mathieu, side):
    res, jac, d1, d2 = mathieu
    eps0 = 0.05
    br = continue_period_doubling(res, jac, np.zeros(2), mathieu_edges(eps0)[side], eps0,
                                  ContinuationOptions(ds=0.02, ds_max=0.05, newton_tol=1e-10),
                                  dfdp1=d1, dfdp2=d2, p2_min=eps0, p2_max=0.4)
    assert br.status == "bound" and br.p[-1] == pytest.approx(0.4) and br.n_points >= 5
    eps, delta = br.p, br.monitor["p1"]
    series = np.array([mathieu_edges(e)[side] for e in eps])
    # remainder: 11 q^5 / 36864 / 4 = 2.4e-3 eps^5 plus the damping shift c^2 / (4 eps)
    # (measured 5.0e-6 at eps = 0.05, 2.9e-5 at eps = 0.4)
    assert np.all(np.abs(delta - series) <= 4e-3 * eps ** 5 + 2 * DAMPING ** 2 / eps)
    # the edge moves inwards under damping (left edge up, right edge down) at small eps
    assert (delta[0] - series[0]) * (1 if side == 0 else -1) > 0
    u, v, p1 = split_period_doubling_state(br.u, 2)
    np.testing.assert_allclose(u, 0.0, atol=1e-12)
    # independent check: M from scipy has the multiplier -1 at two points of the curve
    for i in (1, br.n_points - 1):
        M = _scipy_monodromy(delta[i], eps[i])
        assert np.min(np.abs(np.linalg.eigvals(M) + 1.0)) < 1e-7
        np.testing.assert_allclose(M @ v[i], -v[i], atol=1e-7)


def test_rotating_focus_neimark_sacker_curve():
    fm = SystemFlowMap(compile_system(FOCUS), ("p1", "p2"), {"s": -1.0}, duration=1.0,
                       rtol=1e-11, atol=1e-13)
    res, jac, d1, d2 = flowmap_functions(fm)
    br = continue_neimark_sacker(res, jac, np.zeros(2), 0.01, 0.0,
                                 ContinuationOptions(ds=0.05, ds_max=0.1, newton_tol=1e-10),
                                 dfdp1=d1, dfdp2=d2, p2_min=-0.9, p2_max=0.9)
    assert br.status == "bound" and br.n_points >= 5
    p1, theta = br.monitor["p1"], br.monitor["angle"]
    np.testing.assert_allclose(p1, -br.p, atol=1e-9)                    # measured 2e-10
    np.testing.assert_allclose(theta, np.sqrt(1 - p1 ** 2), atol=1e-9)   # measured 2e-11
    u, v, th, _ = split_neimark_sacker_state(br.u, 2)
    for i in range(br.n_points):
        M = jac(u[i], p1[i], br.p[i]) + np.eye(2)
        np.testing.assert_allclose(M @ v[i], np.exp(1j * th[i]) * v[i], atol=1e-9)
    # a torus is born across the curve: off it the fixed point is a focus of the map,
    # attracting on one side and repelling on the other
    M_in = jac(np.zeros(2), -0.3, 0.2) + np.eye(2)
    M_out = jac(np.zeros(2), -0.3, 0.4) + np.eye(2)
    assert np.max(np.abs(np.linalg.eigvals(M_in))) < 1 < np.min(np.abs(np.linalg.eigvals(M_out)))


def test_system_flowmap_bad_input():
    focus, mathieu = compile_system(FOCUS), compile_system(MATHIEU)
    with pytest.raises(CaseError, match="system: focus is autonomous"):
        SystemFlowMap(focus, "p1")
    with pytest.raises(CaseError, match="duration: must be a positive finite number"):
        SystemFlowMap(focus, "p1", duration=0.0)
    with pytest.raises(CaseError, match="duration: mathieu is forced"):
        SystemFlowMap(mathieu, "delta", duration=1.0)
    with pytest.raises(CaseError, match="parameter: must be a parameter name or a pair"):
        SystemFlowMap(focus, ("p1", "p2", "s"), duration=1.0)
    with pytest.raises(CaseError, match="parameter: 'q' is not a parameter of focus"):
        SystemFlowMap(focus, ("p1", "q"), duration=1.0)
