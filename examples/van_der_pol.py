"""Van der Pol oscillator x'' - mu (1 - x^2) x' + x = 0: Hopf point and limit cycles in mu.

An autonomous user system (a ``gearbif.systems.System``: plain Python source, compiled
once and cached) on gearbif's generic engine:

1. the equilibrium x = 0 continued in mu from -1 to 1, with its Hopf point at mu = 0
   (eigenvalues mu/2 +- i sqrt(1 - mu^2/4), so omega = 1 there);
2. the limit cycle at mu = 1 by shooting with a phase condition and the period as unknown
   (known value T(1) = 6.663286859323130);
3. the cycle family continued in mu over [0.1, 10], compared with the Poincare-Lindstedt
   series T = 2 pi (1 + mu^2/16 - 5 mu^4/3072) for small mu and Dorodnitsyn's relaxation
   asymptotics T = (3 - 2 ln 2) mu + 3 a mu^(-1/3) - (2/3) ln(mu)/mu (a = 2.338107...)
   for large mu.

The Hopf point of van der Pol is degenerate (at mu = 0 the system is the linear
oscillator, every amplitude is a cycle, and the family of mu > 0 is born with amplitude 2),
so the cycles are started from the guess x = (2, 0), T = 2 pi rather than switched onto
at the Hopf point (``gearbif.continuation.continue_from_hopf`` does that at a generic one).

Prints one JSON object on its last line: ``hopf`` (mu, omega), ``period_at_1`` and its
error, ``small_mu`` and ``large_mu`` tables (mu, T, the series, the difference),
``points``, ``status``, ``seconds``.
"""

import json
import math
import time

import numpy as np

from gearbif import __version__
from gearbif.continuation import (ContinuationOptions, continue_equilibria,
                                  continue_limit_cycle)
from gearbif.periodic import AutonomousFlow, find_limit_cycle
from gearbif.systems import System

T_AT_1 = 6.663286859323130
AIRY_ZERO = 2.338107410459767


def rhs(t, y, p, out):
    mu = p[0]
    out[0] = y[1]
    out[1] = mu * (1.0 - y[0] * y[0]) * y[1] - y[0]


def jvp(t, y, p, V, out):
    mu = p[0]
    a = -2.0 * mu * y[0] * y[1] - 1.0
    d = mu * (1.0 - y[0] * y[0])
    for j in range(V.shape[1]):
        out[0, j] = V[1, j]
        out[1, j] = a * V[0, j] + d * V[1, j]


VAN_DER_POL = System("van_der_pol", rhs, {"mu": 1.0}, state=("x", "v"), jvp=jvp)


def main() -> dict:
    wall = time.perf_counter()
    flow = AutonomousFlow(VAN_DER_POL, "mu", rtol=1e-11, atol=1e-13)
    eq = continue_equilibria(flow, np.zeros(2), -1.0, p_min=-1.0, p_max=1.0,
                             options=ContinuationOptions(ds=0.1, ds_max=0.2))
    cycle = find_limit_cycle(flow, np.array([2.0, 0.0]), 2 * math.pi, 1.0)
    opts = dict(newton_tol=1e-9, ds=0.1)
    down = continue_limit_cycle(flow, cycle, p_min=0.1, p_max=1.0,
                                options=ContinuationOptions(ds_max=0.3, direction=-1, **opts))
    up = continue_limit_cycle(flow, cycle, p_min=1.0, p_max=10.0,
                              options=ContinuationOptions(ds_max=1.0, direction=1, **opts))
    small = [{"mu": float(m), "T": float(T),
              "series": 2 * math.pi * (1 + m * m / 16 - 5 * m ** 4 / 3072)}
             for m, T in zip(down.p, down.period)]
    large = [{"mu": float(m), "T": float(T),
              "asymptotic": (3 - 2 * math.log(2)) * m + 3 * AIRY_ZERO * m ** (-1 / 3)
              - 2 / 3 * math.log(m) / m}
             for m, T in zip(up.p, up.period) if m >= 3]
    for row in small:
        row["difference"] = row["T"] - row["series"]
    for row in large:
        row["difference"] = row["T"] - row["asymptotic"]
    return {"system": "van der Pol",
            "hopf": [{"mu": h.p, "omega": h.omega} for h in eq.hopf_points],
            "period_at_1": cycle.period, "period_at_1_error": cycle.period - T_AT_1,
            "stable": bool(np.all(down.stable) and np.all(up.stable)),
            "small_mu": small, "large_mu": large, "points": len(down) + len(up),
            "status": [down.status, up.status], "seconds": time.perf_counter() - wall,
            "gearbif_version": __version__}


if __name__ == "__main__":
    result = main()
    print(f"Hopf point(s): {result['hopf']}")
    print(f"T(1) = {result['period_at_1']:.12f} (error {result['period_at_1_error']:.2e})")
    print(json.dumps(result))
