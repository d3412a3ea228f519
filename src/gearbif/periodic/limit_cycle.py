"""Limit cycles of autonomous systems: shooting with a phase condition and the period unknown.

A limit cycle of :math:`\\dot x = f(x; p)` through a point x with period T is a
zero of the bordered shooting residual in the unknowns (x, T)

.. math::
    G(x, T) = \\begin{pmatrix} \\varphi_T(x) - x \\\\ n \\cdot (x - x_{ref}) \\end{pmatrix} = 0,
    \\qquad
    G' = \\begin{pmatrix} M - I & f(\\varphi_T(x)) \\\\ n^T & 0 \\end{pmatrix},

where the second row is the *phase condition*: the start point lies on the
Poincaré section through :math:`x_{ref}` with normal n (default
:math:`n = f(x_{ref})`, the hyperplane orthogonal to the flow at the reference
point, which every nearby cycle crosses transversally). Without it any point
of the cycle would do and :math:`M - I` is singular (f is its null vector).
:math:`G'` is regular exactly when the multiplier +1 of the cycle is
algebraically simple (a hyperbolic or generic cycle; not at a fold of cycles).

Floquet multipliers
-------------------
The monodromy M of an autonomous cycle always has the trivial multiplier +1
(:math:`M f(x) = f(x)`). It is reported apart (``trivial_multiplier``, whose
distance from 1 measures the integration error) and left out of the stability
test: the cycle is orbitally asymptotically stable when the remaining n - 1
multipliers lie inside the unit circle.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.case import CaseError
from .autonomous import AutonomousFlow
from .shooting import STABILITY_TOL, floquet

__all__ = ["LimitCycleOptions", "LimitCycle", "find_limit_cycle", "split_trivial_multiplier",
           "cycle_residual"]


@dataclass(frozen=True)
class LimitCycleOptions:
    """How Newton's method on G(x, T) = 0 runs.

    Parameters
    ----------
    tol : float
        Converged when :math:`\\|\\varphi_T(x) - x\\|_2 \\le tol \\max(\\|x\\|_2, s)`
        (s: the flow's ``state_scale``) and the phase residual is as small.
    max_iter : int
        Newton steps.
    max_halvings : int
        Backtracking halvings of a Newton step (Armijo on \\|G\\|).
    stability_tol : float
        The "tiny" of the stability test :math:`|\\mu| < 1 - tiny` (non-trivial multipliers).
    samples : int
        States recorded along the converged cycle (for amplitudes and plots).
    """

    tol: float = 1e-9
    max_iter: int = 30
    max_halvings: int = 10
    stability_tol: float = STABILITY_TOL
    samples: int = 200

    def __post_init__(self):
        if not (isinstance(self.tol, float) and 0 < self.tol < 1):
            raise CaseError(f"options.tol: must be a float in (0, 1), got {self.tol!r}")
        for name in ("max_iter", "max_halvings", "samples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise CaseError(f"options.{name}: must be a non-negative integer, got {v!r}")
        if not (0 <= self.stability_tol < 1):
            raise CaseError(f"options.stability_tol: must be in [0, 1), got {self.stability_tol}")


def split_trivial_multiplier(multipliers) -> tuple[complex, np.ndarray]:
    """(the multiplier closest to +1, the other n - 1 multipliers in their order)."""
    mu = np.asarray(multipliers, dtype=complex).ravel()
    if mu.size == 0:
        return complex(math.nan, math.nan), mu
    j = int(np.argmin(np.abs(mu - 1.0)))
    return complex(mu[j]), np.delete(mu, j)


@dataclass(frozen=True)
class LimitCycle:
    """A limit cycle found by shooting, with its Floquet multipliers.

    Attributes
    ----------
    x0 : (n,) start point on the cycle (on the section).
    period : T, in the system's time unit.
    p : parameter value; ``parameter`` its name.
    multipliers : (n - 1,) complex, the non-trivial multipliers, largest modulus first.
    trivial_multiplier : complex, the eigenvalue of M closest to +1 (exactly 1 in exact
        arithmetic; its error measures the integration).
    monodromy : (n, n) M at x0.
    section_normal, section_point : the phase condition n . (x - x_ref) = 0.
    samples : (m, n) states at m equally spaced times over one period.
    amplitude : (n,) half the peak-to-peak range of each component over the samples.
    residual_norm, residual_history, iterations, status : Newton's record
        (``"converged"`` or ``"not converged: <reason>"``).
    stable : converged and every non-trivial |mu| < 1 - tiny; ``stability_margin`` = 1 - max |mu|.
    counters, tolerances : cost and integration tolerances.
    """

    x0: np.ndarray
    period: float
    p: object
    parameter: str
    multipliers: np.ndarray
    trivial_multiplier: complex
    monodromy: np.ndarray
    section_normal: np.ndarray
    section_point: np.ndarray
    samples: np.ndarray
    amplitude: np.ndarray
    residual_norm: float
    residual_history: tuple
    iterations: int
    status: str
    stable: bool
    stability_margin: float
    counters: dict = field(default_factory=dict)
    tolerances: dict = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def all_multipliers(self) -> np.ndarray:
        """All n multipliers (the trivial one first)."""
        return np.concatenate([[self.trivial_multiplier], self.multipliers])


def cycle_residual(flow: AutonomousFlow, x, T, p, normal, x_ref, *, with_jacobian: bool = True,
                   samples: int = 0):
    """G(x, T), G' and the flow record (``G'`` None without ``with_jacobian``)."""
    fr = flow(x, T, p, with_monodromy=with_jacobian, samples=samples)
    if not fr.ok:
        return None, None, fr
    G = np.concatenate([fr.x_end - x, [float(normal @ (x - x_ref))]])
    if not with_jacobian:
        return G, None, fr
    n = flow.n
    J = np.zeros((n + 1, n + 1))
    J[:n, :n] = fr.monodromy - np.eye(n)
    J[:n, n] = fr.field_end
    J[n, :n] = normal
    return G, J, fr


def _amplitude(samples: np.ndarray) -> np.ndarray:
    if samples.shape[0] == 0:
        return np.full(samples.shape[1], np.nan)
    return 0.5 * (samples.max(axis=0) - samples.min(axis=0))


def find_limit_cycle(flow: AutonomousFlow, x0, period: float, p, *,
                     options: LimitCycleOptions | None = None, normal=None,
                     section_point=None) -> LimitCycle:
    """Newton shooting for the limit cycle near (x0, period) at parameter p.

    Parameters
    ----------
    flow : AutonomousFlow
    x0 : (n,) initial guess of a point on the cycle (e.g. the end of a transient).
    period : initial guess of the period T > 0.
    p : parameter value.
    options : LimitCycleOptions
    normal, section_point : the phase condition n . (x - x_ref) = 0; defaults
        x_ref = x0 and n = f(x0) / |f(x0)|.

    Returns
    -------
    LimitCycle
        ``status == "converged"`` on success; otherwise the last iterate and the reason
        (maximum iterations, line search failed, singular Jacobian, integrator failure).
        Never raises for a failed solve; raises CaseError for bad input.
    """
    opts = options or LimitCycleOptions()
    x = np.array(x0, dtype=float).ravel()
    n = flow.n
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise CaseError(f"x0: must be a finite array of shape ({n},), got shape {x.shape}")
    if isinstance(period, bool) or not isinstance(period, (int, float, np.floating)) \
            or not (math.isfinite(period) and period > 0):
        raise CaseError(f"period: must be a positive finite number, got {period!r}")
    T = float(period)
    x_ref = x.copy() if section_point is None else np.array(section_point, dtype=float)
    if normal is None:
        f0 = flow.field(x_ref, p)
        nf = float(np.linalg.norm(f0))
        if not (math.isfinite(nf) and nf > 0):
            raise CaseError("x0: the vector field vanishes there (an equilibrium, not a point "
                            "of a cycle); give section normal and point")
        normal = f0 / nf
    normal = np.asarray(normal, dtype=float)
    if normal.shape != (n,) or not np.any(normal) or not np.all(np.isfinite(normal)):
        raise CaseError(f"normal: must be a finite non-zero vector of shape ({n},)")
    before = flow.counters.snapshot()
    wall = time.perf_counter()
    scale = flow.state_scale

    def small(G, xv):
        return float(np.linalg.norm(G)) <= opts.tol * max(float(np.linalg.norm(xv)), scale)

    G, J, fr = cycle_residual(flow, x, T, p, normal, x_ref)
    history, iterations, status = [], 0, None
    if G is None:
        status = f"not converged: integrator failure ({fr.message})"
    else:
        history.append(float(np.linalg.norm(G)))
        while status is None:
            if small(G, x):
                status = "converged"
                break
            if iterations >= opts.max_iter:
                status = f"not converged: maximum iterations ({opts.max_iter}) reached"
                break
            try:
                d = np.linalg.solve(J, -G)
            except np.linalg.LinAlgError:
                d = None
            if d is None or not np.all(np.isfinite(d)):
                status = ("not converged: singular Jacobian (the multiplier +1 is not simple, "
                          "or the section is tangent to the flow)")
                break
            lam, accepted = 1.0, False
            r = history[-1]
            for _ in range(opts.max_halvings + 1):
                xt, Tt = x + lam * d[:n], T + lam * d[n]
                if Tt > 0:
                    Gt, Jt, ft = cycle_residual(flow, xt, Tt, p, normal, x_ref)
                    if Gt is not None and (np.linalg.norm(Gt) <= (1 - 1e-4 * lam) * r
                                           or small(Gt, xt)):
                        accepted = True
                        break
                lam *= 0.5
            iterations += 1
            if not accepted:
                status = ("not converged: line search failed" if r > 1e3 * opts.tol * max(
                    float(np.linalg.norm(x)), scale) else
                    f"not converged: stagnated at residual {r:.3g} (tighten rtol or loosen tol)")
                break
            x, T, G, J, fr = xt, Tt, Gt, Jt, ft
            history.append(float(np.linalg.norm(G)))
    M = fr.monodromy if (fr is not None and fr.ok and fr.monodromy is not None) else None
    samples = np.empty((0, n))
    if status == "converged" and opts.samples > 0:
        sr = flow(x, T, p, with_monodromy=False, samples=opts.samples)
        if sr.ok:
            samples = sr.samples
    if M is not None and np.all(np.isfinite(M)):
        mu, _ = floquet(M)
        trivial, nontrivial = split_trivial_multiplier(mu)
        margin = float(1.0 - np.max(np.abs(nontrivial))) if nontrivial.size else 1.0
    else:
        M = np.full((n, n), np.nan)
        trivial, nontrivial, margin = complex(math.nan, math.nan), np.full(n - 1, np.nan + 0j), \
            math.nan
    counters = flow.counters.since(before)
    counters["newton_seconds"] = time.perf_counter() - wall
    return LimitCycle(x0=x, period=float(T), p=p, parameter=flow.parameter,
                      multipliers=nontrivial, trivial_multiplier=trivial, monodromy=M,
                      section_normal=normal, section_point=x_ref, samples=samples,
                      amplitude=_amplitude(samples) if samples.size else np.full(n, np.nan),
                      residual_norm=history[-1] if history else math.nan,
                      residual_history=tuple(history), iterations=iterations, status=status,
                      stable=bool(status == "converged" and margin > opts.stability_tol),
                      stability_margin=margin, counters=counters, tolerances=flow.tolerances())
