"""A forced oscillator with backlash and contact damping: a mode-dependent vector field.

    x'' + c x' + k g(x) + c_c [|x| > b] x' = F cos(omega t),
    g(x) = x - b (x > b), 0 (|x| <= b), x + b (x < -b).

The contact surfaces x = +b and x = -b are switching events; the discrete mode
is the side of each surface (``mode[i] = +1`` where h_i >= 0), the field reads
it. The contact damping c_c makes the field jump (by c_c x') when contact
begins or ends, so the monodromy carries saltation matrices at every crossing.

Prints one JSON object on its last line: the period-1 orbit at omega = 0.8
(start state, Floquet multipliers, contact crossings per period) and a branch
continued in omega from 0.8 to 1.2 (its folds and period doublings), and the time
spent in contact per period (Liouville: |mu_1 mu_2| = exp(-c T - c_c t_contact),
as every saltation matrix here has determinant 1).
"""

import json
import time

import numpy as np

from gearbif.bifurcation.system_branch import SystemBranchOptions, continue_system, system_orbit
from gearbif.periodic import ShootingOptions
from gearbif.systems import Event, System

BACKLASH = System(
    name="backlash_oscillator",
    state=("x", "v"),
    rhs="""
def rhs(t, y, mode, p, out):
    c, k, b, cc, F, omega = p[0], p[1], p[2], p[3], p[4], p[5]
    x = y[0]
    v = y[1]
    force = 0.0
    if mode[0] > 0:            # x >= b: contact on the upper side
        force = k * (x - b) + cc * v
    elif mode[1] < 0:          # x < -b: contact on the lower side
        force = k * (x + b) + cc * v
    out[0] = v
    out[1] = -c * v - force + F * cos(omega * t)
""",
    parameters={"c": 0.02, "k": 1.0, "b": 0.1, "cc": 0.05, "F": 0.5, "omega": 0.8},
    units={"omega": "rad/s"},
    events=(Event("upper_contact", "def h(t, y, p):\n    return y[0] - p[2]\n"),
            Event("lower_contact", "def h(t, y, p):\n    return y[0] + p[2]\n")),
    forcing_frequency="omega",
)


def period_one_orbit(omega: float = 0.8, rtol: float = 1e-12, atol: float = 1e-14):
    """The period-1 orbit at ``omega`` by shooting from rest (relaxation first)."""
    return system_orbit(BACKLASH, "omega", omega, rtol=rtol, atol=atol,
                        shooting=ShootingOptions(tol=1e-11, relaxation_periods=200))


def main() -> dict:
    wall = time.perf_counter()
    fm, orbit = period_one_orbit()
    _, _, info = fm(orbit.x0, orbit.p, False)
    T = fm.period(orbit.p)
    # contact intervals: from a falling crossing of the lower surface (or a rising one of
    # the upper) to the next crossing of the same surface
    times = np.r_[info.event_time, T]
    in_contact = orbit.x0[0] >= 0.1 or orbit.x0[0] < -0.1
    t_contact, last = 0.0, 0.0
    for t in times:
        if in_contact:
            t_contact += t - last
        in_contact = not in_contact
        last = t
    branch = continue_system(BACKLASH, "omega", 0.8, 1.2, x0=orbit.x0,
                             options=SystemBranchOptions(ds=0.05, ds_max=0.2))
    return {"system": BACKLASH.name, "omega": orbit.p, "status": orbit.status,
            "x0": orbit.x0.tolist(),
            "multipliers": [[m.real, m.imag] for m in orbit.multipliers],
            "crossings": fm.contact_signature(info), "period": T,
            "time_in_contact": t_contact,
            "branch_status": branch.status, "branch_points": len(branch.p),
            "folds": branch.folds,
            "period_doublings": sorted(sp.p for sp in branch.points("period_doubling")),
            "seconds": time.perf_counter() - wall}


if __name__ == "__main__":
    print(json.dumps(main()))
