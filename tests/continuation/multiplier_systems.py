"""A parametrically forced system (gearbif.systems description) with known period-doubling curves.

* Damped Mathieu equation ``MATHIEU``, parameters c, delta, eps:
  x'' + c x' + (delta + eps cos t) x = 0, period 2 pi. Undamped, the first instability
  tongue (a multiplier -1 of x = 0) is bounded by
  delta = 1/4 +- eps/2 - eps^2/8 -+ eps^3/32 - eps^4/384 + O(eps^5) (from the Mathieu
  characteristic values a_1, b_1 = 1 +- q - q^2/8 -+ q^3/64 - q^4/1536 with
  delta = a/4, q = 2 eps); a small damping c shifts the edges by about c^2 / (4 eps).

The Neimark-Sacker test system is ``FOCUS`` of ``autonomous_systems.py``.
"""

import math

from gearbif.systems import System


def mathieu_rhs(t, y, p, out):
    c, d, e = p[0], p[1], p[2]
    out[0] = y[1]
    out[1] = -c * y[1] - (d + e * cos(t)) * y[0]


def mathieu_jvp(t, y, p, V, out):
    c, d, e = p[0], p[1], p[2]
    k = d + e * cos(t)
    for j in range(V.shape[1]):
        out[0, j] = V[1, j]
        out[1, j] = -k * V[0, j] - c * V[1, j]


MATHIEU = System("mathieu", mathieu_rhs, {"c": 1e-3, "delta": 0.25, "eps": 0.05},
                 state=("x", "v"), jvp=mathieu_jvp, forcing_period=2 * math.pi)


def mathieu_edges(eps):
    """(left, right) tongue edges of the undamped equation to O(eps^4)."""
    common = 0.25 - eps ** 2 / 8 - eps ** 4 / 384
    odd = eps / 2 - eps ** 3 / 32
    return common - odd, common + odd
