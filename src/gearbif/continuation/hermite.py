"""The cubic Hermite curve of a continuation step: predictor and location guesses.

Between two branch points :math:`x_0, x_1` with unit tangents :math:`t_0, t_1`
(theta-norm, oriented along the branch) an arclength h apart, the cubic

.. math::  x(\\sigma) = h_{00}\\, x_0 + h\\, h_{10}\\, t_0 + h_{01}\\, x_1 + h\\, h_{11}\\, t_1,
           \\qquad \\sigma \\in [0, h],

with the Hermite basis of :math:`\\varsigma = \\sigma / h`
(:math:`h_{00} = 2\\varsigma^3 - 3\\varsigma^2 + 1`, :math:`h_{10} = \\varsigma^3 -
2\\varsigma^2 + \\varsigma`, :math:`h_{01} = -2\\varsigma^3 + 3\\varsigma^2`,
:math:`h_{11} = \\varsigma^3 - \\varsigma^2`) matches the points and the tangents
and stays :math:`O(h^4)` from the branch, against :math:`O(h^2)` for the chord.
Continued past :math:`x_1` it is the ``"hermite"`` predictor (error
:math:`O(h^3)` at a step ds ~ h); inside the step it gives the initial guesses
of the location probes (:class:`StepCurve`).
"""

from __future__ import annotations

import numpy as np

from .newton import weighted_dot

__all__ = ["hermite_extrapolation", "StepCurve"]


def hermite_extrapolation(x0: np.ndarray, t0: np.ndarray, x1: np.ndarray, t1: np.ndarray,
                          h: float, ds: float) -> np.ndarray:
    """The cubic Hermite curve through (x0, t0) at s = -h and (x1, t1) at s = 0, at s = ds.

    With sigma = 1 + s/h: x(s) = h00 x0 + h h10 t0 + h01 x1 + h h11 t1,
    h00 = 2 sigma^3 - 3 sigma^2 + 1, h10 = sigma^3 - 2 sigma^2 + sigma,
    h01 = -2 sigma^3 + 3 sigma^2, h11 = sigma^3 - sigma^2 (t: unit tangents in
    arclength, h: the arclength between the points).
    """
    sg = 1.0 + ds / h
    s2, s3 = sg * sg, sg * sg * sg
    return ((2 * s3 - 3 * s2 + 1) * x0 + h * (s3 - 2 * s2 + sg) * t0
            + (-2 * s3 + 3 * s2) * x1 + h * (s3 - s2) * t1)


class StepCurve:
    """Initial guesses for the corrector at chord coordinates of one step.

    The step from x0 to x1 has the chord direction :math:`d = (x_1 - x_0) / s_1`,
    :math:`s_1 = \\|x_1 - x_0\\|_\\theta`, and the chord coordinate
    :math:`s(x) = \\langle d, x - x_0\\rangle_\\theta`. :meth:`at` returns the point of
    the Hermite curve (taking h = s_1) whose chord coordinate is s (two fixed-point
    iterations on sigma, starting from sigma = s), and :meth:`guess` that point
    shifted by the linear interpolation of the curve's offsets
    :math:`x_q - x(\\sigma_q)` at two corrected points a, b around s: at the step's
    ends the offsets vanish, so the first guesses are the curve's, and as a and b
    close in the guess tends to the chord between them, with the curve's
    curvature taken off.

    Parameters
    ----------
    x0, t0, x1, t1 : ndarray (n+1,)
        The step's ends and their unit tangents.
    weights : ndarray (n+1,)
        Weights of the theta inner product.
    """

    def __init__(self, x0: np.ndarray, t0: np.ndarray, x1: np.ndarray, t1: np.ndarray,
                 weights: np.ndarray):
        self.x0, self.t0, self.x1, self.t1 = x0, t0, x1, t1
        self.weights = weights
        chord = x1 - x0
        self.length = float(np.sqrt(weighted_dot(chord, chord, weights)))
        self.direction = chord / self.length

    def at(self, s: float) -> np.ndarray:
        """The curve's point with chord coordinate s (0 <= s <= the chord length)."""
        h = self.length
        sigma = float(s)
        for _ in range(2):
            x = hermite_extrapolation(self.x0, self.t0, self.x1, self.t1, h, sigma - h)
            sigma += s - weighted_dot(self.direction, x - self.x0, self.weights)
        return hermite_extrapolation(self.x0, self.t0, self.x1, self.t1, h, sigma - h)

    def guess(self, s: float, a_s: float, a_x: np.ndarray, b_s: float,
              b_x: np.ndarray) -> np.ndarray:
        """Guess at s between corrected points (a_s, a_x) and (b_s, b_x) (class docstring)."""
        lam = (s - a_s) / (b_s - a_s)
        return self.at(s) + (1.0 - lam) * (a_x - self.at(a_s)) + lam * (b_x - self.at(b_s))
