"""Branch switching at a Hopf point onto the family of limit cycles born there.

Near a Hopf point :math:`(x^*, p^*)` with critical eigenvector
:math:`q = q_r + i q_i` (:math:`J q = i\\omega q`, :math:`q_r \\perp q_i`,
:math:`|q_r| = 1`) the cycles are, to first order in their amplitude
:math:`\\varepsilon`,

.. math::  x(t) \\approx x^* + \\varepsilon\\,(q_r \\cos\\omega t - q_i \\sin\\omega t),
           \\qquad T \\approx 2\\pi/\\omega,

and the parameter moves by :math:`O(\\varepsilon^2)` to a side that depends on
the (unknown) first Lyapunov coefficient. So the first cycle is computed with
the amplitude fixed instead of the parameter, in the unknowns (x, T, p):

.. math::
    \\varphi_T(x; p) - x = 0, \\qquad q_i \\cdot (x - x^*) = 0, \\qquad
    q_r \\cdot (x - x^*) = \\varepsilon,

(the section through :math:`x^*` normal to the velocity :math:`-\\varepsilon\\omega q_i`
of the start point), by Newton from :math:`x = x^* + \\varepsilon q_r`,
:math:`T = 2\\pi/\\omega`, :math:`p = p^*`; the parameter side is whatever Newton
finds (super- or subcritical alike). A second cycle at amplitude
:math:`2\\varepsilon` gives the initial direction of the continuation away from
the Hopf point (the secant in (x, T, p)).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..model.case import CaseError
from ..periodic.autonomous import AutonomousFlow
from ..periodic.limit_cycle import LimitCycle, split_trivial_multiplier
from ..periodic.shooting import STABILITY_TOL, floquet
from .cycles import LimitCycleBranch, continue_limit_cycle
from .equilibria import HopfPoint
from .options import ContinuationOptions

__all__ = ["cycle_from_hopf", "continue_from_hopf"]


def _fixed_amplitude_system(flow, hopf, eps, u, fd_step):
    n = flow.n
    x, T, p = u[:n], float(u[n]), float(u[n + 1])
    qr, qi = hopf.eigenvector.real, hopf.eigenvector.imag
    fr = flow(x, T, p, with_monodromy=True)
    if not fr.ok:
        return None, None, fr
    d = x - hopf.x
    G = np.concatenate([fr.x_end - x, [float(qi @ d), float(qr @ d) - eps]])
    h = fd_step * max(1.0, abs(p))
    ends = []
    for q in (p + h, p - h):
        fq = flow(x, T, q, with_monodromy=False)
        if not fq.ok:
            return None, None, fq
        ends.append(fq.x_end)
    J = np.zeros((n + 2, n + 2))
    J[:n, :n] = fr.monodromy - np.eye(n)
    J[:n, n] = fr.field_end
    J[:n, n + 1] = (ends[0] - ends[1]) / (2.0 * h)
    J[n, :n] = qi
    J[n + 1, :n] = qr
    return G, J, fr


def cycle_from_hopf(flow: AutonomousFlow, hopf: HopfPoint, amplitude: float, *,
                    tol: float = 1e-9, max_iter: int = 30,
                    fd_rel_step: float = 6e-6) -> LimitCycle:
    """The cycle of amplitude ``amplitude`` (along Re q) born at a Hopf point.

    Returns a LimitCycle whose ``p`` is the parameter found by Newton and whose
    phase condition is the section q_i . (x - x*) = 0. Status ``"not converged: ..."``
    when Newton fails (try a smaller amplitude).
    """
    if not isinstance(hopf, HopfPoint):
        raise CaseError(f"hopf: expected a HopfPoint, got {type(hopf).__name__}")
    if isinstance(amplitude, bool) or not isinstance(amplitude, (int, float)) \
            or not (math.isfinite(amplitude) and amplitude > 0):
        raise CaseError(f"amplitude: must be a positive finite number, got {amplitude!r}")
    n = flow.n
    before = flow.counters.snapshot()
    wall = time.perf_counter()
    eps = float(amplitude)
    u = np.concatenate([hopf.x + eps * hopf.eigenvector.real, [hopf.period, hopf.p]])
    history, status, fr, it = [], None, None, 0
    scale = max(flow.state_scale, float(np.linalg.norm(hopf.x)))
    for it in range(max_iter + 1):
        G, J, fr = _fixed_amplitude_system(flow, hopf, eps, u, fd_rel_step)
        if G is None:
            status = f"not converged: integrator failure ({fr.message})"
            break
        history.append(float(np.linalg.norm(G)))
        if history[-1] <= tol * scale:
            status = "converged"
            break
        if it == max_iter:
            status = f"not converged: maximum iterations ({max_iter}) reached"
            break
        try:
            step = np.linalg.solve(J, -G)
        except np.linalg.LinAlgError:
            status = "not converged: singular Jacobian at the Hopf start"
            break
        # keep the period positive and the step no larger than the amplitude's scale
        lam = 1.0
        while u[n] + lam * step[n] <= 0:
            lam *= 0.5
        u = u + lam * step
    x, T, p = u[:n], float(u[n]), float(u[n + 1])
    M = fr.monodromy if (fr is not None and fr.ok) else np.full((n, n), np.nan)
    if np.all(np.isfinite(M)):
        trivial, rest = split_trivial_multiplier(floquet(M)[0])
        margin = float(1.0 - np.max(np.abs(rest))) if rest.size else 1.0
    else:
        trivial, rest, margin = complex(math.nan), np.full(n - 1, np.nan + 0j), math.nan
    samples = flow(x, T, p, with_monodromy=False, samples=200).samples \
        if status == "converged" else np.empty((0, n))
    amp = 0.5 * (samples.max(axis=0) - samples.min(axis=0)) if samples.size \
        else np.full(n, np.nan)
    counters = flow.counters.since(before)
    counters["newton_seconds"] = time.perf_counter() - wall
    return LimitCycle(x0=x.copy(), period=T, p=p, parameter=flow.parameter, multipliers=rest,
                      trivial_multiplier=trivial, monodromy=M,
                      section_normal=hopf.eigenvector.imag / np.linalg.norm(hopf.eigenvector.imag),
                      section_point=hopf.x.copy(), samples=samples, amplitude=amp,
                      residual_norm=history[-1] if history else math.nan,
                      residual_history=tuple(history), iterations=it, status=status,
                      stable=bool(status == "converged" and margin > STABILITY_TOL),
                      stability_margin=margin, counters=counters, tolerances=flow.tolerances())


def continue_from_hopf(flow: AutonomousFlow, hopf: HopfPoint, *, amplitude: float | None = None,
                       p_min: float = -math.inf, p_max: float = math.inf,
                       options: ContinuationOptions | None = None) -> LimitCycleBranch:
    """Switch at a Hopf point onto its cycle family and continue it.

    Parameters
    ----------
    flow : AutonomousFlow
    hopf : HopfPoint (``EquilibriumBranch.hopf_points[i]``).
    amplitude : amplitude of the first cycle along Re q (default: the continuation step
        ``options.ds``).
    p_min, p_max, options : as for :func:`~gearbif.continuation.cycles.continue_limit_cycle`;
        ``options.direction`` is ignored (the branch leaves the Hopf point).

    Returns
    -------
    LimitCycleBranch
        Its first row is the cycle of amplitude ``amplitude``; raises CaseError when
        that first cycle cannot be computed.
    """
    options = options or ContinuationOptions()
    eps = float(options.ds if amplitude is None else amplitude)
    first = cycle_from_hopf(flow, hopf, eps)
    second = cycle_from_hopf(flow, hopf, 2.0 * eps)
    if not (first.converged and second.converged):
        a, bad = (eps, first) if not first.converged else (2 * eps, second)
        raise CaseError(f"amplitude: no cycle found at amplitude {a:.3g} near the Hopf "
                        f"point p={hopf.p:.10g} ({bad.status}); try a smaller amplitude")
    tangent = np.concatenate([second.x0 - first.x0, [second.period - first.period,
                                                     second.p - first.p]])
    return continue_limit_cycle(flow, first, p_min=p_min, p_max=p_max, options=options,
                                tangent=tangent)
