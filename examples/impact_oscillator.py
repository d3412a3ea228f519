"""A harmonically forced oscillator against a rigid stop with restitution: a reset map.

    x'' + 2 zeta x' + x = F cos(omega t),   x <= d,
    at x = d (reached from below):  x' -> -r x'.

The stop is an event with direction -1 on h = d - x and a reset map; the
monodromy carries the saltation matrix of the impact. Its period-1 orbit with
one impact per period has a closed form (the impact velocity solves a
quadratic; see tests/systems/test_impact_oscillator.py).

Prints one JSON object on its last line: the period-1 orbit at omega = 0.8
(start state, multipliers, impacts per period, the impact time and velocity).
"""

import json
import time

import numpy as np

from gearbif.bifurcation.system_branch import system_orbit
from gearbif.integrate.system_flow import system_flow
from gearbif.periodic import ShootingOptions
from gearbif.systems import Event, System

IMPACT = System(
    name="impact_oscillator",
    state=("x", "v"),
    rhs="""
def rhs(t, y, p, out):
    zeta, F, omega = p[0], p[1], p[2]
    out[0] = y[1]
    out[1] = -2.0 * zeta * y[1] - y[0] + F * cos(omega * t)
""",
    parameters={"zeta": 0.05, "F": 1.0, "omega": 0.8, "d": 1.0, "r": 0.8},
    units={"omega": "rad/s"},
    events=(Event("stop", "def h(t, y, p):\n    return p[3] - y[0]\n", direction=-1,
                  reset="def reset(t, y, p, out):\n    out[0] = y[0]\n    out[1] = -p[4] * y[1]\n"),),
    forcing_frequency="omega",
)


def period_one_orbit(omega: float = 0.8, rtol: float = 1e-12, atol: float = 1e-14):
    """The impacting period-1 orbit at ``omega`` by shooting from rest (relaxation first)."""
    return system_orbit(IMPACT, "omega", omega, rtol=rtol, atol=atol,
                        shooting=ShootingOptions(tol=1e-11, relaxation_periods=300))


def impacts(fm, orbit):
    """(times, velocities before impact) over one period of the orbit."""
    args = fm.args(orbit.p)
    T = fm.period(orbit.p)
    fr = system_flow(fm.csys, args, orbit.x0, 0.0, T, rtol=fm.rtol, atol=fm.atol)
    times = fr.event_t[fr.event_index == 0]
    # the velocity just before each impact: integrate to it from the start
    v = [system_flow(fm.csys, args, orbit.x0, 0.0, float(te) * (1 - 1e-15), rtol=fm.rtol,
                     atol=fm.atol).y_end[1] for te in times]
    return times, np.array(v)


def main() -> dict:
    wall = time.perf_counter()
    fm, orbit = period_one_orbit()
    t_imp, v_imp = impacts(fm, orbit)
    return {"system": IMPACT.name, "omega": orbit.p, "status": orbit.status,
            "x0": orbit.x0.tolist(),
            "multipliers": [[m.real, m.imag] for m in orbit.multipliers],
            "impacts_per_period": int(len(t_imp)), "impact_time": t_imp.tolist(),
            "impact_velocity": v_imp.tolist(), "seconds": time.perf_counter() - wall}


if __name__ == "__main__":
    print(json.dumps(main()))
