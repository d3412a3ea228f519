"""Two-parameter curves of period doublings and Neimark-Sacker points of maps.

The system is a fixed point of a map P, F(u, p1, p2) = P(u) - u = 0 with
:math:`F_u = M - I` (M the monodromy for a periodic orbit), so that
:math:`M = F_u + I`. As for folds (:mod:`gearbif.continuation.twoparam`) each
curve is the solution set of an extended system continued in p2 by the
generic engine, with p1 an unknown.

Period doubling (a multiplier -1)
---------------------------------
Unknowns z = (u, v, p1) in R^(2n+1):

.. math::
    G = \\begin{pmatrix} F \\\\ (M + I)\\, v \\\\ \\ell \\cdot v - 1 \\end{pmatrix}, \\qquad
    G_z = \\begin{pmatrix} F_u & 0 & F_{p_1} \\\\ F_{uu}[v, \\cdot] & M + I & F_{u p_1} v \\\\
          0 & \\ell^T & 0 \\end{pmatrix}.

Neimark-Sacker (a pair :math:`e^{\\pm i\\theta}`, 0 < theta < pi)
-------------------------------------------------------------------
Unknowns z = (u, a, b, theta, p1) in R^(3n+2), with v = a + i b the eigenvector
of :math:`M v = e^{i\\theta} v` in real form and the complex normalization
:math:`\\bar\\ell \\cdot v = 1` (:math:`\\ell = \\ell_a + i \\ell_b`, the start
eigenvector), which fixes both the length and the phase of v:

.. math::
    M a - \\cos\\theta\\, a + \\sin\\theta\\, b = 0, \\quad
    M b - \\sin\\theta\\, a - \\cos\\theta\\, b = 0, \\quad
    \\ell_a \\cdot a + \\ell_b \\cdot b = 1, \\quad \\ell_a \\cdot b - \\ell_b \\cdot a = 0.

Both systems are regular at a PD (NS) point where that multiplier (pair) is
simple and crosses the circle transversally in p1. Second derivatives are
differences of Jacobians: :math:`F_{uu}` is symmetric, so
:math:`F_{uu}[w, \\cdot] \\approx (F_u(u + h w) - F_u(u - h w)) / 2h` (two Jacobians
per vector w: two for PD, four for NS) and
:math:`F_{u p_k} w \\approx (F_u(p_k + h) - F_u(p_k - h)) w / 2h`, with
:math:`h = \\epsilon_{fd} \\max(1, \\|u\\|)/\\|w\\|` (truncation :math:`O(h^2)`,
rounding :math:`O(\\epsilon_{mach}/h)` times the size of :math:`F_u`).
The NS curve reports theta (``monitor["angle"]``); it ends where theta reaches 0
or pi (a 1:1 or 1:2 resonance), where the system is singular.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .branch import Branch
from .engine import continuation
from .options import ContinuationOptions
from .problem import ContinuationProblem

__all__ = ["period_doubling_problem", "neimark_sacker_problem", "period_doubling_initial_point",
           "neimark_sacker_initial_point", "continue_period_doubling", "continue_neimark_sacker",
           "split_period_doubling_state", "split_neimark_sacker_state", "flowmap_functions"]

Residual2 = Callable[[np.ndarray, float, float], np.ndarray]


def split_period_doubling_state(z, n: int):
    """z = (u, v, p1) -> u, v, p1."""
    z = np.asarray(z, dtype=float)
    return z[..., :n], z[..., n:2 * n], z[..., 2 * n]


def split_neimark_sacker_state(z, n: int):
    """z = (u, a, b, theta, p1) -> u, a + i b, theta, p1."""
    z = np.asarray(z, dtype=float)
    return (z[..., :n], z[..., n:2 * n] + 1j * z[..., 2 * n:3 * n], z[..., 3 * n],
            z[..., 3 * n + 1])


class _Derivatives:
    """F, F_u, F_p1, F_p2 and the second-derivative actions of F(u, p1, p2) (differences)."""

    def __init__(self, residual, jacobian, dfdp1, dfdp2, eps):
        self.residual, self.jacobian = residual, jacobian
        self.dfdp1, self.dfdp2, self.eps = dfdp1, dfdp2, float(eps)

    def f(self, u, p1, p2):
        return np.asarray(self.residual(u, p1, p2), dtype=float)

    def fu(self, u, p1, p2):
        return np.asarray(self.jacobian(u, p1, p2), dtype=float)

    def fp(self, u, p1, p2, which: int):
        given = self.dfdp1 if which == 1 else self.dfdp2
        if given is not None:
            return np.asarray(given(u, p1, p2), dtype=float)
        hi, lo, h = self._shifted(p1, p2, which)
        return (self.f(u, *hi) - self.f(u, *lo)) / (2.0 * h)

    def _shifted(self, p1, p2, which: int):
        """(p1, p2) with p_which moved by +h and -h, and h."""
        p = [p1, p2]
        h = self.eps * max(1.0, abs(p[which - 1]))
        hi, lo = list(p), list(p)
        hi[which - 1] += h
        lo[which - 1] -= h
        return hi, lo, h

    def fuu(self, u, w, p1, p2):
        """The matrix F_uu[w, .]."""
        h = self.eps * max(1.0, float(np.linalg.norm(u))) / max(float(np.linalg.norm(w)), 1e-300)
        return (self.fu(u + h * w, p1, p2) - self.fu(u - h * w, p1, p2)) / (2.0 * h)

    def fup(self, u, p1, p2, which: int) -> np.ndarray:
        """The matrix F_{u p_k} (apply it to the eigenvector(s))."""
        hi, lo, h = self._shifted(p1, p2, which)
        return (self.fu(u, *hi) - self.fu(u, *lo)) / (2.0 * h)


def period_doubling_problem(residual: Residual2, jacobian, n: int, normal, *, dfdp1=None,
                            dfdp2=None, p2_min: float = -math.inf, p2_max: float = math.inf,
                            fd_rel_step: float = 6e-6) -> ContinuationProblem:
    """The period-doubling extended system in z = (u, v, p1), parameter p2.

    ``residual`` (u, p1, p2) -> F = P(u) - u; ``jacobian`` -> F_u = M - I;
    ``normal`` the vector l of l . v = 1. Monitor: ``{"p1": p1}``.
    """
    normal = np.asarray(normal, dtype=float)
    if normal.shape != (n,) or not np.any(normal) or not np.all(np.isfinite(normal)):
        raise ValueError(f"normal: must be a finite non-zero vector of shape ({n},)")
    d = _Derivatives(residual, jacobian, dfdp1, dfdp2, fd_rel_step)
    eye = np.eye(n)

    def g(z, p2):
        u, v, p1 = z[:n], z[n:2 * n], float(z[2 * n])
        return np.concatenate([d.f(u, p1, p2), (d.fu(u, p1, p2) + 2 * eye) @ v,
                               [normal @ v - 1.0]])

    def g_z(z, p2):
        u, v, p1 = z[:n], z[n:2 * n], float(z[2 * n])
        J = d.fu(u, p1, p2)
        out = np.zeros((2 * n + 1, 2 * n + 1))
        out[:n, :n] = J
        out[:n, 2 * n] = d.fp(u, p1, p2, 1)
        out[n:2 * n, :n] = d.fuu(u, v, p1, p2)
        out[n:2 * n, n:2 * n] = J + 2 * eye
        out[n:2 * n, 2 * n] = d.fup(u, p1, p2, 1) @ v
        out[2 * n, n:2 * n] = normal
        return out

    def g_p2(z, p2):
        u, v, p1 = z[:n], z[n:2 * n], float(z[2 * n])
        return np.concatenate([d.fp(u, p1, p2, 2), d.fup(u, p1, p2, 2) @ v, [0.0]])

    return ContinuationProblem(residual=g, jacobian=g_z, dfdp=g_p2,
                               monitor=lambda z, p2: {"p1": float(z[2 * n])},
                               p_min=p2_min, p_max=p2_max, fd_rel_step=fd_rel_step,
                               name="period-doubling curve")


def neimark_sacker_problem(residual: Residual2, jacobian, n: int, normal, *, dfdp1=None,
                           dfdp2=None, p2_min: float = -math.inf, p2_max: float = math.inf,
                           fd_rel_step: float = 6e-6) -> ContinuationProblem:
    """The Neimark-Sacker extended system in z = (u, a, b, theta, p1), parameter p2.

    ``normal`` is the complex vector l of conj(l) . (a + i b) = 1. Monitor:
    ``{"p1": p1, "angle": theta}``.
    """
    normal = np.asarray(normal, dtype=complex)
    if normal.shape != (n,) or not np.any(normal) or not np.all(np.isfinite(normal)):
        raise ValueError(f"normal: must be a finite non-zero complex vector of shape ({n},)")
    la, lb = normal.real.copy(), normal.imag.copy()
    d = _Derivatives(residual, jacobian, dfdp1, dfdp2, fd_rel_step)
    eye = np.eye(n)

    def split(z):
        return z[:n], z[n:2 * n], z[2 * n:3 * n], float(z[3 * n]), float(z[3 * n + 1])

    def g(z, p2):
        u, a, b, th, p1 = split(z)
        M = d.fu(u, p1, p2) + eye
        c, s = math.cos(th), math.sin(th)
        return np.concatenate([d.f(u, p1, p2), M @ a - c * a + s * b, M @ b - s * a - c * b,
                               [la @ a + lb @ b - 1.0, la @ b - lb @ a]])

    def g_z(z, p2):
        u, a, b, th, p1 = split(z)
        J = d.fu(u, p1, p2)
        M = J + eye
        c, s = math.cos(th), math.sin(th)
        Fup = d.fup(u, p1, p2, 1)
        m = 3 * n + 2
        out = np.zeros((m, m))
        out[:n, :n] = J
        out[:n, m - 1] = d.fp(u, p1, p2, 1)
        ra, rb = slice(n, 2 * n), slice(2 * n, 3 * n)
        out[ra, :n] = d.fuu(u, a, p1, p2)
        out[rb, :n] = d.fuu(u, b, p1, p2)
        out[ra, ra] = M - c * eye
        out[ra, rb] = s * eye
        out[rb, ra] = -s * eye
        out[rb, rb] = M - c * eye
        out[ra, 3 * n] = s * a + c * b
        out[rb, 3 * n] = -c * a + s * b
        out[ra, m - 1] = Fup @ a
        out[rb, m - 1] = Fup @ b
        out[3 * n, ra], out[3 * n, rb] = la, lb
        out[3 * n + 1, ra], out[3 * n + 1, rb] = -lb, la
        return out

    def g_p2(z, p2):
        u, a, b, th, p1 = split(z)
        Fup = d.fup(u, p1, p2, 2)
        return np.concatenate([d.fp(u, p1, p2, 2), Fup @ a, Fup @ b, [0.0, 0.0]])

    return ContinuationProblem(
        residual=g, jacobian=g_z, dfdp=g_p2,
        monitor=lambda z, p2: {"p1": float(z[3 * n + 1]), "angle": float(z[3 * n])},
        p_min=p2_min, p_max=p2_max, fd_rel_step=fd_rel_step, name="Neimark-Sacker curve")


def period_doubling_initial_point(jacobian, u, p1, p2):
    """z0 = (u, v, p1) and l = v from an approximate PD point (v: least singular vector of M + I)."""
    u = np.asarray(u, dtype=float)
    A = np.asarray(jacobian(u, p1, p2), dtype=float) + 2 * np.eye(u.size)
    v = np.linalg.svd(A)[2][-1]
    v = v / np.linalg.norm(v)
    return np.concatenate([u, v, [float(p1)]]), v.copy()


def neimark_sacker_initial_point(jacobian, u, p1, p2):
    """z0 = (u, a, b, theta, p1) and l from an approximate NS point.

    The pair is the eigenvalue of M with Im > 0 closest to the unit circle; v its
    eigenvector, l = v / |v| and v scaled so that conj(l) . v = 1.
    """
    u = np.asarray(u, dtype=float)
    M = np.asarray(jacobian(u, p1, p2), dtype=float) + np.eye(u.size)
    lam, vec = np.linalg.eig(M)
    cand = np.flatnonzero(lam.imag > 1e-12 * max(1.0, float(np.max(np.abs(lam)))))
    if cand.size == 0:
        raise ValueError("neimark_sacker_initial_point: M has no complex multiplier pair")
    k = int(cand[np.argmin(np.abs(np.abs(lam[cand]) - 1.0))])
    q = vec[:, k].astype(complex)
    ell = q / np.linalg.norm(q)
    v = q / np.vdot(ell, q)
    theta = float(np.angle(lam[k]))
    return np.concatenate([u, v.real, v.imag, [theta, float(p1)]]), ell


def continue_period_doubling(residual: Residual2, jacobian, u0, p1_0: float, p2_0: float,
                             options: ContinuationOptions | None = None, *, dfdp1=None,
                             dfdp2=None, p2_min: float = -math.inf, p2_max: float = math.inf,
                             tangent=None, progress=None) -> Branch:
    """Continue a period doubling of F(u, p1, p2) = 0 in the (p1, p2) plane.

    Returns the engine Branch: ``p`` = p2, ``u`` = (u, v, p1) per row
    (:func:`split_period_doubling_state`), ``monitor["p1"]`` = p1.
    """
    u0 = np.asarray(u0, dtype=float)
    z0, normal = period_doubling_initial_point(jacobian, u0, p1_0, p2_0)
    prob = period_doubling_problem(residual, jacobian, u0.size, normal, dfdp1=dfdp1, dfdp2=dfdp2,
                                   p2_min=p2_min, p2_max=p2_max)
    return continuation(prob, z0, p2_0, options, tangent=tangent, progress=progress)


def continue_neimark_sacker(residual: Residual2, jacobian, u0, p1_0: float, p2_0: float,
                            options: ContinuationOptions | None = None, *, dfdp1=None,
                            dfdp2=None, p2_min: float = -math.inf, p2_max: float = math.inf,
                            tangent=None, progress=None) -> Branch:
    """Continue a Neimark-Sacker point of F(u, p1, p2) = 0 in the (p1, p2) plane.

    Returns the engine Branch: ``p`` = p2, ``u`` = (u, a, b, theta, p1) per row
    (:func:`split_neimark_sacker_state`), ``monitor["p1"]``, ``monitor["angle"]`` = theta.
    """
    u0 = np.asarray(u0, dtype=float)
    z0, normal = neimark_sacker_initial_point(jacobian, u0, p1_0, p2_0)
    prob = neimark_sacker_problem(residual, jacobian, u0.size, normal, dfdp1=dfdp1, dfdp2=dfdp2,
                                  p2_min=p2_min, p2_max=p2_max)
    return continuation(prob, z0, p2_0, options, tangent=tangent, progress=progress)


def flowmap_functions(flowmap):
    """(residual, jacobian, dfdp1, dfdp2) of a flow map whose parameter is the pair (p1, p2).

    The flow map (e.g. :class:`~gearbif.periodic.system_flowmap.SystemFlowMap` of a
    user system with the pair of parameter names ``(p1, p2)``, or
    :class:`~gearbif.periodic.OdeFlowMap` with ``args_builder(p)`` and
    ``period(p)`` taking ``p = (p1, p2)``) gives
    F = P(u) - u and F_u = M - I, the parameter derivatives by central
    differences of two flows without the monodromy; one-point cache.
    """
    cache = {}

    def flow(u, p1, p2):
        key = (np.ascontiguousarray(u, dtype=float).tobytes(), float(p1), float(p2))
        if cache.get("key") != key:
            x_end, M, info = flowmap(np.asarray(u, dtype=float), (float(p1), float(p2)), True)
            if not info.ok:
                raise FloatingPointError(f"flow map failed at ({p1:.10g}, {p2:.10g}): "
                                         f"{info.message}")
            cache["key"], cache["value"] = key, (x_end, M)
        return cache["value"]

    def residual(u, p1, p2):
        return flow(u, p1, p2)[0] - np.asarray(u, dtype=float)

    def jacobian(u, p1, p2):
        return flow(u, p1, p2)[1] - np.eye(flowmap.n)

    def derivative(which):
        def dfdp(u, p1, p2):
            p = [float(p1), float(p2)]
            h = 6e-6 * max(1.0, abs(p[which]))
            ends = []
            for sgn in (1.0, -1.0):
                q = list(p)
                q[which] += sgn * h
                x_end, _, info = flowmap(np.asarray(u, dtype=float), tuple(q), False)
                if not info.ok:
                    raise FloatingPointError(f"flow map failed: {info.message}")
                ends.append(x_end)
            return (ends[0] - ends[1]) / (2.0 * h)
        return dfdp

    return residual, jacobian, derivative(0), derivative(1)
