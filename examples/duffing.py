"""Forced Duffing oscillator x'' + 0.1 x' + x + x^3 = 0.2 cos(omega t), continued in omega.

A user-defined system on gearbif's generic engine: the right-hand side in plain
Python (the Jacobian product by finite differences), compiled once into the
per-user cache (a second run loads it), period-1 orbits continued from
omega = 0.8 to 2.0 through the two folds of the hardening resonance curve.

Prints one JSON object on its last line: ``folds`` (fold frequencies omega,
ascending), ``points``, ``status``, ``stable_at_end``, ``seconds``.
"""

import json
import time

from gearbif.bifurcation.system_branch import SystemBranchOptions, continue_system
from gearbif.systems import System

DUFFING = System(
    name="duffing",
    state=("x", "v"),
    rhs="""
def rhs(t, y, p, out):
    c, k3, F, omega = p[0], p[1], p[2], p[3]
    out[0] = y[1]
    out[1] = -c * y[1] - y[0] - k3 * y[0] ** 3 + F * cos(omega * t)
""",
    parameters={"c": 0.1, "k3": 1.0, "F": 0.2, "omega": 0.8},
    units={"omega": "rad/s"},
    forcing_frequency="omega",
)


def main() -> dict:
    wall = time.perf_counter()
    branch = continue_system(DUFFING, "omega", 0.8, 2.0,
                             options=SystemBranchOptions(ds=0.05, ds_max=0.2))
    return {"system": branch.system, "folds": branch.folds, "points": len(branch.p),
            "status": branch.status, "stable_at_end": bool(branch.stable[-1]),
            "omega_end": float(branch.p[-1]), "seconds": time.perf_counter() - wall,
            "gearbif_version": branch.gearbif_version}


if __name__ == "__main__":
    print(json.dumps(main()))
