"""Autonomous textbook systems (gearbif.systems descriptions) with known limit cycles, Hopf and Neimark-Sacker points.

* Focus ``FOCUS``, parameters p1, p2, s:
      x' = p1 x - y + s x (x^2 + y^2),  y' = x + p2 y + s y (x^2 + y^2);
  with p1 = p2 = mu the Hopf normal form.
  In polar coordinates r' = r (mu + s r^2), theta' = 1: the origin has a Hopf point at
  mu = 0 (eigenvalues mu +- i) and the cycles are circles r^2 = -mu / s of period
  exactly 2 pi; s = -1 supercritical (stable cycles for mu > 0), s = +1 subcritical
  (unstable cycles for mu < 0). The non-trivial multiplier is exp(-2 mu * 2 pi) for s = -1
  (r' linearised at r^2 = mu: -2 mu). With p1 != p2 (test_multiplier_curves.py) the
  origin has eigenvalues (p1 + p2)/2 +- i sqrt(1 - (p1 - p2)^2/4): over the period T = 1 its
  time-1 map has the Neimark-Sacker curve p2 = -p1 (|p1| < 1), angle theta = sqrt(1 - p1^2).
* Twisted bundle ``TWISTED``, parameters a, b, kappa, state (x, z, u, w):
      (x, z)' = Hopf normal form with mu = 1 (the cycle x^2 + z^2 = 1 of period 2 pi, theta' = 1),
      (u, w)' = kappa J (u, w) + (a I + b [[x, z], [z, -x]]) (u, w) - (u^2 + w^2) (u, w).
  On the cycle (u = w = 0) the matrix [[x, z], [z, -x]] = R(theta/2) diag(1, -1) R(theta/2)^T,
  so in the frame turning with theta/2 the transverse field is diag(a + b, a - b) plus a turn
  at the rate kappa - 1/2. Multipliers: trivial 1, radial exp(-4 pi), and for kappa = 1/2
  the real pair -exp(2 pi (a +- b)) (a period doubling where a + |b| = 0), for b = 0 the pair
  exp(2 pi a) exp(+-2 pi i kappa) (a Neimark-Sacker point at a = 0 with angle 2 pi kappa).
* Brusselator ``BRUSSELATOR``, parameters a, b:  x' = a - (b + 1) x + x^2 y,  y' = b x - x^2 y;
  equilibrium (a, b / a), Hopf at b = 1 + a^2 with frequency omega = a.
"""

from gearbif.systems import System


def focus_rhs(t, y, p, out):
    p1, p2, s = p[0], p[1], p[2]
    r2 = y[0] * y[0] + y[1] * y[1]
    out[0] = p1 * y[0] - y[1] + s * y[0] * r2
    out[1] = y[0] + p2 * y[1] + s * y[1] * r2


def focus_jvp(t, y, p, V, out):
    p1, p2, s = p[0], p[1], p[2]
    x0, x1 = y[0], y[1]
    r2 = x0 * x0 + x1 * x1
    a = p1 + s * (r2 + 2 * x0 * x0)
    b = -1.0 + s * 2 * x0 * x1
    c = 1.0 + s * 2 * x0 * x1
    d = p2 + s * (r2 + 2 * x1 * x1)
    for j in range(V.shape[1]):
        out[0, j] = a * V[0, j] + b * V[1, j]
        out[1, j] = c * V[0, j] + d * V[1, j]


def bruss_rhs(t, y, p, out):
    a, b = p[0], p[1]
    out[0] = a - (b + 1.0) * y[0] + y[0] * y[0] * y[1]
    out[1] = b * y[0] - y[0] * y[0] * y[1]


def bruss_jvp(t, y, p, V, out):
    a, b = p[0], p[1]
    j00 = -(b + 1.0) + 2.0 * y[0] * y[1]
    j01 = y[0] * y[0]
    j10 = b - 2.0 * y[0] * y[1]
    j11 = -y[0] * y[0]
    for j in range(V.shape[1]):
        out[0, j] = j00 * V[0, j] + j01 * V[1, j]
        out[1, j] = j10 * V[0, j] + j11 * V[1, j]



def twisted_rhs(t, y, p, out):
    a, b, kappa = p[0], p[1], p[2]
    x, z, u, w = y[0], y[1], y[2], y[3]
    r2 = x * x + z * z
    q = u * u + w * w
    out[0] = x - z - x * r2
    out[1] = x + z - z * r2
    out[2] = -kappa * w + (a + b * x) * u + b * z * w - q * u
    out[3] = kappa * u + b * z * u + (a - b * x) * w - q * w


def twisted_jvp(t, y, p, V, out):
    a, b, kappa = p[0], p[1], p[2]
    x, z, u, w = y[0], y[1], y[2], y[3]
    r2 = x * x + z * z
    q = u * u + w * w
    j00 = 1.0 - r2 - 2 * x * x
    j01 = -1.0 - 2 * x * z
    j10 = 1.0 - 2 * x * z
    j11 = 1.0 - r2 - 2 * z * z
    j20 = b * u
    j21 = b * w
    j22 = a + b * x - q - 2 * u * u
    j23 = -kappa + b * z - 2 * u * w
    j30 = -b * w
    j31 = b * u
    j32 = kappa + b * z - 2 * u * w
    j33 = a - b * x - q - 2 * w * w
    for j in range(V.shape[1]):
        v0, v1, v2, v3 = V[0, j], V[1, j], V[2, j], V[3, j]
        out[0, j] = j00 * v0 + j01 * v1
        out[1, j] = j10 * v0 + j11 * v1
        out[2, j] = j20 * v0 + j21 * v1 + j22 * v2 + j23 * v3
        out[3, j] = j30 * v0 + j31 * v1 + j32 * v2 + j33 * v3


FOCUS = System("focus", focus_rhs, {"p1": 0.0, "p2": 0.0, "s": -1.0}, state=("x", "y"),
               jvp=focus_jvp)
BRUSSELATOR = System("brusselator", bruss_rhs, {"a": 1.5, "b": 2.0}, state=("x", "y"),
                     jvp=bruss_jvp)
TWISTED = System("twisted_bundle", twisted_rhs, {"a": 0.0, "b": 0.0, "kappa": 0.5},
                 state=("x", "z", "u", "w"), jvp=twisted_jvp)
