"""Resets on a bouncing ball: impact times form a geometric series, then Zeno stops the flow.

x'' = -1 above the floor x = 0, v+ = -r v- at impact. Dropped from x = 1 at rest the
first impact is at sqrt(2) with speed sqrt(2); every flight after impact k lasts
2 sqrt(2) r^k, so the impacts accumulate at t* = sqrt(2) (1 + 2 r / (1 - r)). A flow
past t* must fail (too many resets or a step too small), never return a state.
"""

import math

import numpy as np

from gearbif.integrate.system_flow import STATUS_TOO_MANY_RESETS, system_flow
from gearbif.systems import Event, System, compile_system

BALL = System(
    name="bouncing_ball", state=("x", "v"), parameters={"g": 1.0, "r": 0.5},
    rhs="def rhs(t, y, p, out):\n    out[0] = y[1]\n    out[1] = -p[0]\n",
    events=(Event("floor", "def h(t, y, p):\n    return y[0]\n", direction=-1,
                  reset="def reset(t, y, p, out):\n    out[0] = y[0]\n    out[1] = -p[1] * y[1]\n"),))


def test_impact_times_are_a_geometric_series():
    cs = compile_system(BALL)
    r = 0.5
    t_star = math.sqrt(2) * (1 + 2 * r / (1 - r))
    fr = system_flow(cs, cs.params(), [1.0, 0.0], 0.0, t_star - 1e-3, rtol=1e-12, atol=1e-14)
    assert fr.ok
    k = np.arange(fr.resets)
    expected = math.sqrt(2) * (1 + 2 * r * (1 - r ** k) / (1 - r))
    print("impacts", fr.resets, "worst time error", np.abs(fr.event_t - expected).max())
    np.testing.assert_allclose(fr.event_t, expected, rtol=0, atol=1e-10)
    assert fr.resets >= 8


def test_zeno_accumulation_fails_with_a_status():
    cs = compile_system(BALL)
    fr = system_flow(cs, cs.params(), [1.0, 0.0], 0.0, 10.0, rtol=1e-12, atol=1e-14,
                     max_resets=200)
    t_star = math.sqrt(2) * 3.0
    assert not fr.ok
    assert abs(fr.t_end - t_star) < 1e-6          # it stops at the accumulation point
    assert fr.message in ("step size became too small",
                          f"too many resets ({fr.resets}): chattering or an accumulation of "
                          f"impacts")
    assert fr.status != STATUS_TOO_MANY_RESETS or fr.resets == 200
