"""Continuation of limit cycles of autonomous systems in one parameter.

The unknowns are :math:`u = (x, T)` (a point of the cycle and its period), the
residual the bordered shooting residual of :mod:`gearbif.periodic.limit_cycle`

.. math::
    G(x, T; p) = \\begin{pmatrix} \\varphi_T(x; p) - x \\\\ n \\cdot (x - x_{ref}) \\end{pmatrix},
    \\qquad G_u = \\begin{pmatrix} M - I & f(\\varphi_T(x)) \\\\ n^T & 0 \\end{pmatrix},
    \\qquad G_p = \\begin{pmatrix} \\partial_p \\varphi_T \\\\ 0 \\end{pmatrix},

with :math:`G_p` a central difference of two flows without the monodromy. The
phase condition moves with the branch: after every accepted point the section
is replaced by the one through that point orthogonal to the flow there
(:math:`x_{ref} = x_k`, :math:`n = f(x_k)/|f(x_k)|`), which the point satisfies
exactly, so the section never drifts away from the cycles (the same idea as the
phase condition relative to the previous solution in AUTO).

Each point records the non-trivial Floquet multipliers under the monitor key
``"multipliers"``, so the engine's multiplier events apply to cycles: a real
multiplier through -1 is a period doubling of cycles, a complex pair through
the unit circle a Neimark-Sacker (torus) bifurcation, a real multiplier through
+1 a fold of cycles. Parameters stay in the user's units.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.case import CaseError
from ..periodic.autonomous import AutonomousFlow
from ..periodic.limit_cycle import LimitCycle, split_trivial_multiplier
from ..periodic.shooting import floquet
from .branch import SpecialPoint
from .engine import continuation
from .options import ContinuationOptions
from .problem import ContinuationProblem

__all__ = ["LimitCycleBranch", "limit_cycle_problem", "continue_limit_cycle"]

SAMPLES = 64


@dataclass(frozen=True)
class LimitCycleBranch:
    """A branch of limit cycles (struct of arrays, one row per point).

    Attributes
    ----------
    parameter : name of p.
    p : (m,) parameter values (user units).
    period : (m,) periods T.
    x0 : (m, n) start points of the cycles (on their sections).
    amplitude : (m, n) half the peak-to-peak range of each component over the cycle.
    multipliers : (m, n - 1) non-trivial Floquet multipliers (largest modulus first).
    trivial_multiplier_error : (m,) |mu_trivial - 1| (integration error indicator).
    stable : (m,) all non-trivial |mu| < 1.
    special_points : located folds of cycles, period doublings, Neimark-Sacker points
        (engine SpecialPoints; ``u`` = (x, T)).
    status, stop_reason, stop : how the run ended (engine records).
    counters : flows, monodromies, seconds, engine counts.
    engine_branches : the engine Branches, one per section (see :func:`continue_limit_cycle`).
    """

    parameter: str
    p: np.ndarray
    period: np.ndarray
    x0: np.ndarray
    amplitude: np.ndarray
    multipliers: np.ndarray
    trivial_multiplier_error: np.ndarray
    stable: np.ndarray
    special_points: tuple
    status: str
    stop_reason: str
    stop: dict = field(default_factory=dict)
    counters: dict = field(default_factory=dict)
    engine_branches: tuple = ()

    def __len__(self) -> int:
        return int(self.p.size)

    def specials(self, kind: str) -> list[SpecialPoint]:
        return [sp for sp in self.special_points if sp.kind == kind]

    def to_dict(self) -> dict:
        """Plain JSON data of the branch (with the gearbif version)."""
        from .._version import __version__
        return {"gearbif_version": __version__, "parameter": self.parameter, "p": self.p.tolist(), "period": self.period.tolist(),
                "amplitude": self.amplitude.tolist(), "stable": self.stable.tolist(),
                "status": self.status, "stop_reason": self.stop_reason,
                "special_points": [{"kind": sp.kind, "p": sp.p, "period": float(sp.u[-1]),
                                    "located": sp.located} for sp in self.special_points],
                "counters": self.counters}


class _CycleSystem:
    """Residual, Jacobian, parameter derivative and monitor of (x, T) at p, one-point cache."""

    def __init__(self, flow: AutonomousFlow, normal, x_ref, fd_rel_step: float):
        self.flow = flow
        self.n = flow.n
        self.normal = np.array(normal, dtype=float)
        self.x_ref = np.array(x_ref, dtype=float)
        self.step = float(fd_rel_step)
        self._key = None
        self._fr = None

    def _flow(self, u, p):
        key = (np.ascontiguousarray(u, dtype=float).tobytes(), float(p))
        if self._key != key:
            fr = self.flow(u[:self.n], float(u[self.n]), p, with_monodromy=True, samples=SAMPLES)
            if not fr.ok:
                raise FloatingPointError(f"flow failed at p={p:.10g}: {fr.message}")
            self._key, self._fr = key, fr
        return self._fr

    def residual(self, u, p):
        fr = self._flow(u, p)
        x = u[:self.n]
        return np.concatenate([fr.x_end - x, [float(self.normal @ (x - self.x_ref))]])

    def jacobian(self, u, p):
        fr = self._flow(u, p)
        n = self.n
        J = np.zeros((n + 1, n + 1))
        J[:n, :n] = fr.monodromy - np.eye(n)
        J[:n, n] = fr.field_end
        J[n, :n] = self.normal
        return J

    def dfdp(self, u, p):
        h = self.step * max(1.0, abs(p))
        ends = []
        for q in (p + h, p - h):
            fr = self.flow(u[:self.n], float(u[self.n]), q, with_monodromy=False)
            if not fr.ok:
                raise FloatingPointError(f"flow failed at p={q:.10g}: {fr.message}")
            ends.append(fr.x_end)
        return np.concatenate([(ends[0] - ends[1]) / (2.0 * h), [0.0]])

    def monitor(self, u, p):
        fr = self._flow(u, p)
        mu, _ = floquet(fr.monodromy)
        trivial, rest = split_trivial_multiplier(mu)
        s = fr.samples
        return {"multipliers": rest, "trivial_multiplier_error": abs(trivial - 1.0),
                "period": float(u[self.n]),
                "amplitude": 0.5 * (s.max(axis=0) - s.min(axis=0))}

    def move_section(self, u, p) -> None:
        """Section through the accepted point, orthogonal to the flow there."""
        x = np.array(u[:self.n], dtype=float)
        f = self.flow.field(x, p)
        nf = float(np.linalg.norm(f))
        if math.isfinite(nf) and nf > 0:
            self.normal, self.x_ref = f / nf, x


def limit_cycle_problem(flow: AutonomousFlow, normal, section_point, *, p_min: float = -math.inf,
                        p_max: float = math.inf, fd_rel_step: float = 6e-6):
    """The cycle continuation problem and its system (``system.move_section`` moves the phase).

    Returns ``(ContinuationProblem, system)``; the problem's unknowns are u = (x, T).
    """
    sys = _CycleSystem(flow, normal, section_point, fd_rel_step)
    prob = ContinuationProblem(residual=sys.residual, jacobian=sys.jacobian, dfdp=sys.dfdp,
                               monitor=sys.monitor, p_min=p_min, p_max=p_max,
                               fd_rel_step=fd_rel_step, name="limit cycles",
                               describe=lambda u, p: f"cycle of period {u[-1]:.6g}")
    return prob, sys


def continue_limit_cycle(flow: AutonomousFlow, cycle: LimitCycle, *, p_min: float = -math.inf,
                         p_max: float = math.inf, options: ContinuationOptions | None = None,
                         tangent=None, section_tolerance: float = 0.9,
                         progress=None) -> LimitCycleBranch:
    """Continue a converged limit cycle in its (scalar) parameter.

    Parameters
    ----------
    flow : AutonomousFlow (the one the cycle was found with).
    cycle : LimitCycle (converged, e.g. from :func:`~gearbif.periodic.find_limit_cycle`
        or :func:`~gearbif.continuation.hopf.cycle_from_hopf`).
    p_min, p_max : parameter bounds (user units).
    options : ContinuationOptions (``direction``: initial sense of p; ``max_steps``
        counts the steps of all segments).
    tangent : (n + 2,) initial direction in (x, T, p), optional.
    section_tolerance : the phase section is renewed when the cosine between its
        normal and the flow at the current point drops below this (0: never).
    progress : passed to the engine.

    Returns
    -------
    LimitCycleBranch

    Notes
    -----
    Renewing the section changes the problem, hence its tangent, so the branch is
    computed in segments: the engine stops at the first point where the section
    became oblique, and a new run starts there with the section through that point
    orthogonal to the flow and the old tangent as the initial direction (refined
    by the engine to the new problem's tangent with the same orientation).
    """
    if not isinstance(cycle, LimitCycle):
        raise CaseError(f"cycle: expected a LimitCycle, got {type(cycle).__name__}")
    if not cycle.converged:
        raise CaseError(f"cycle: not converged ({cycle.status})")
    if not (isinstance(section_tolerance, (int, float)) and 0 <= section_tolerance < 1):
        raise CaseError(f"section_tolerance: must be in [0, 1), got {section_tolerance!r}")
    options = options or ContinuationOptions()
    wall = time.perf_counter()
    before = flow.counters.snapshot()
    prob, sys = limit_cycle_problem(flow, cycle.section_normal, cycle.section_point,
                                    p_min=p_min, p_max=p_max)
    n = flow.n
    state = {"renew": False}

    def on_point(step, u, p, ds):
        if progress is not None and progress(step, u, p, ds) is False:
            return False
        f = flow.field(u[:n], p)
        cos = abs(float(sys.normal @ f)) / max(float(np.linalg.norm(f)), 1e-300)
        if cos < section_tolerance:
            state["renew"] = True
            return False
        return None

    u0 = np.concatenate([cycle.x0, [cycle.period]])
    p0 = float(cycle.p)
    segments = []
    remaining = options.max_steps
    opts = options
    while True:
        state["renew"] = False
        br = continuation(prob, u0, p0, opts, tangent=tangent, progress=on_point)
        segments.append(br)
        remaining -= br.n_steps
        if not state["renew"] or remaining < 1 or br.n_points < 2:
            break
        u0, p0 = br.u[-1].copy(), float(br.p[-1])
        tangent = br.tangent[-1].copy()
        sys.move_section(u0, p0)
        opts = dataclasses.replace(options, max_steps=remaining,
                                   ds=min(max(float(br.ds[-1]), options.ds_min), options.ds_max))
    return _cycle_branch(segments, flow, before, wall, renewed=state["renew"])


def _cycle_branch(segments, flow, before, wall, renewed: bool) -> LimitCycleBranch:
    n = flow.n
    rows, specials, offset = [], [], 0
    for k, br in enumerate(segments):
        skip = 0 if k == 0 else 1          # a later segment starts at the previous end
        m = br.n_points
        for i in range(skip, m):
            rows.append((br.p[i], br.u[i], br.monitor, i, br.stable))
        for sp in br.special_points:
            specials.append(dataclasses.replace(sp, index=sp.index + offset - skip))
        offset += m - skip
    last = segments[-1]
    m = len(rows)
    p = np.array([r[0] for r in rows], dtype=float)
    u = np.array([r[1] for r in rows], dtype=float).reshape(m, n + 1)

    def col(key, width):
        return np.array([np.asarray(r[2][key][r[3]]) for r in rows]).reshape((m,) + width)

    stable = np.array([bool(r[4][r[3]]) if r[4] is not None else False for r in rows], dtype=bool)
    status, reason, stop = last.status, last.stop_reason, dict(last.stop)
    total = sum(b.n_steps for b in segments)
    if len(segments) > 1:      # the engine counted the steps of its own segment only
        reason = re.sub(r"after \d+ steps", f"after {total} steps", reason)
        stop["steps"] = total
    if renewed:      # the last segment stopped to renew the section but no steps were left
        status, reason = "max_steps", f"reached max_steps at p={p[-1]:.10g}"
        stop = {**stop, "kind": "max_steps", "option": "max_steps"}
    counters = {"points": m, "segments": len(segments),
                "continuation_steps": total,
                "residual_evaluations": sum(b.n_residual_evals for b in segments),
                **flow.counters.since(before), "seconds": time.perf_counter() - wall}
    return LimitCycleBranch(
        parameter=flow.parameter, p=p, period=u[:, n].copy(), x0=u[:, :n].copy(),
        amplitude=col("amplitude", (n,)), multipliers=col("multipliers", (n - 1,)),
        trivial_multiplier_error=col("trivial_multiplier_error", ()).astype(float),
        stable=stable, special_points=tuple(specials), status=status, stop_reason=reason,
        stop=stop, counters=counters, engine_branches=tuple(segments))
