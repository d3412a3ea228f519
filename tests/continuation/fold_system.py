"""A 2D system with an analytic fold, shared by the continuation tests.

u1 = u2^2, u2^3 - u2 + p (1 + u1/2) = 0. Eliminating u1: p(u2) = (u2 - u2^3) / (1 + u2^2/2);
dp/du2 = 0  <=>  1 - 3.5 x - 0.5 x^2 = 0 with x = u2^2, so the folds are at u2 = +-sqrt(x*),
x* = -3.5 + sqrt(14.25).
"""

import math

import numpy as np


def f2(u, p):
    return np.array([u[0] - u[1] ** 2, u[1] ** 3 - u[1] + p * (1.0 + 0.5 * u[0])])


def j2(u, p):
    return np.array([[1.0, -2.0 * u[1]], [0.5 * p, 3.0 * u[1] ** 2 - 1.0]])


def fp2(u, p):
    return np.array([0.0, 1.0 + 0.5 * u[0]])


X_STAR = -3.5 + math.sqrt(14.25)
U2_FOLD = math.sqrt(X_STAR)
P_FOLD = (U2_FOLD - U2_FOLD ** 3) / (1.0 + 0.5 * U2_FOLD ** 2)
