"""Autonomous textbook systems (jitted) with known limit cycles, Hopf and Neimark-Sacker points.

* Focus, args = [p1, p2, s]:
      x' = p1 x - y + s x (x^2 + y^2),  y' = x + p2 y + s y (x^2 + y^2);
  with p1 = p2 = mu the Hopf normal form.
  In polar coordinates r' = r (mu + s r^2), theta' = 1: the origin has a Hopf point at
  mu = 0 (eigenvalues mu +- i) and the cycles are circles r^2 = -mu / s of period
  exactly 2 pi; s = -1 supercritical (stable cycles for mu > 0), s = +1 subcritical
  (unstable cycles for mu < 0). The non-trivial multiplier is exp(-2 mu * 2 pi) for s = -1
  (r' linearised at r^2 = mu: -2 mu). With p1 != p2 (test_multiplier_curves.py) the
  origin has eigenvalues (p1 + p2)/2 +- i sqrt(1 - (p1 - p2)^2/4): over the period T = 1 its
  time-1 map has the Neimark-Sacker curve p2 = -p1 (|p1| < 1), angle theta = sqrt(1 - p1^2).
* Van der Pol, args = [mu]:  x' = y,  y' = mu (1 - x^2) y - x.
* Brusselator, args = [a, b]:  x' = a - (b + 1) x + x^2 y,  y' = b x - x^2 y;
  equilibrium (a, b / a), Hopf at b = 1 + a^2 with frequency omega = a.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def focus_rhs(t, y, mode, args, out):
    p1, p2, s = args[0], args[1], args[2]
    r2 = y[0] * y[0] + y[1] * y[1]
    out[0] = p1 * y[0] - y[1] + s * y[0] * r2
    out[1] = y[0] + p2 * y[1] + s * y[1] * r2


@njit(cache=True)
def focus_jvp(t, y, mode, args, V, out):
    p1, p2, s = args[0], args[1], args[2]
    x0, x1 = y[0], y[1]
    r2 = x0 * x0 + x1 * x1
    a = p1 + s * (r2 + 2 * x0 * x0)
    b = -1.0 + s * 2 * x0 * x1
    c = 1.0 + s * 2 * x0 * x1
    d = p2 + s * (r2 + 2 * x1 * x1)
    for j in range(V.shape[1]):
        out[0, j] = a * V[0, j] + b * V[1, j]
        out[1, j] = c * V[0, j] + d * V[1, j]


@njit(cache=True)
def vdp_rhs(t, y, mode, args, out):
    mu = args[0]
    out[0] = y[1]
    out[1] = mu * (1.0 - y[0] * y[0]) * y[1] - y[0]


@njit(cache=True)
def vdp_jvp(t, y, mode, args, V, out):
    mu = args[0]
    a = -2.0 * mu * y[0] * y[1] - 1.0
    d = mu * (1.0 - y[0] * y[0])
    for j in range(V.shape[1]):
        out[0, j] = V[1, j]
        out[1, j] = a * V[0, j] + d * V[1, j]


@njit(cache=True)
def bruss_rhs(t, y, mode, args, out):
    a, b = args[0], args[1]
    out[0] = a - (b + 1.0) * y[0] + y[0] * y[0] * y[1]
    out[1] = b * y[0] - y[0] * y[0] * y[1]


@njit(cache=True)
def bruss_jvp(t, y, mode, args, V, out):
    a, b = args[0], args[1]
    j00 = -(b + 1.0) + 2.0 * y[0] * y[1]
    j01 = y[0] * y[0]
    j10 = b - 2.0 * y[0] * y[1]
    j11 = -y[0] * y[0]
    for j in range(V.shape[1]):
        out[0, j] = j00 * V[0, j] + j01 * V[1, j]
        out[1, j] = j10 * V[0, j] + j11 * V[1, j]

