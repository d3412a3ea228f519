"""Periodic orbits of any flow map as a scaled continuation problem (generic base).

A period-k orbit of the stroboscopic map :math:`P_k(x; p) = \\varphi_{kT}(x; p)`
(:mod:`gearbif.periodic.flowmap`) is a zero of the scaled shooting residual

.. math::  F(u, \\lambda) = \\frac{P_k(s u;\\, p_{ref} \\lambda) - s u}{s}, \\qquad
           F_u = M - I,

with ``s`` a typical state magnitude (the gear: the static mesh deflection, so
u is O(1)) and :math:`\\lambda = p / p_{ref}` the parameter relative to a
reference value (also O(1)), so that the arclength metric of the engine
weighs state and parameter evenly. The monodromy M (variational equations
with saltation) is shared by the residual and the Jacobian through the
one-point cache of :class:`~gearbif.periodic.ShootingSystem`; the parameter
derivative is a central difference of two flows without the monodromy.

Every monitored point records its Floquet multipliers (the engine's fold,
period-doubling and Neimark-Sacker events) and ``period`` = k (so a special
point carries the period of the branch it lies on).

Period-doubled branches and their end
-------------------------------------
A period-2k branch born at a period doubling of a period-k branch may return
to a period-k branch at another period doubling (a "bubble"). Its orbit
collapses there onto the period-k orbit: the half-period defect

.. math::  d(u, \\lambda) = \\frac{P_k(s u) - s u}{s}

(zero exactly on period-k orbits) passes through zero and reverses direction,
and past that point the branch only repeats its own orbits shifted by k
periods. With :meth:`OrbitProblem.watch_collapse` the monitor records d and
stops the run (raising :class:`SubharmonicCollapse`, which the engine turns
into a stop) at the first point where d reversed, i.e. where
:math:`\\cos\\angle(d_j, d_{j-1}) < -1/2` while both are small against the
largest defect seen on the branch; :meth:`OrbitProblem.finalize` then reports
the branch as ``"completed"``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..continuation import Branch, ContinuationProblem
from ..periodic import (FlowCounters, FlowMap, PeriodicOrbit, ShootingSystem, floquet, is_stable,
                        stability_margin)

__all__ = ["OrbitProblem", "SubharmonicCollapse", "Collapse", "with_period"]

MONITOR_CACHE_SIZE = 64
RECENT_MONODROMIES = 8
"""Monodromies kept by :meth:`OrbitProblem.orbit` (the probes of one location and their ends)."""


class SubharmonicCollapse(Exception):
    """Raised by the monitor of a period-2k problem whose orbit returned to a period-k orbit."""


@dataclass(frozen=True)
class Collapse:
    """Where a period-2k branch met a period-k orbit.

    Attributes
    ----------
    u, p : the last point on the branch before the defect reversed (scaled).
    u_past, p_past : the first point past it (not on the branch).
    defect : |d| at the last point (scaled state units).
    """

    u: np.ndarray
    p: float
    u_past: np.ndarray
    p_past: float
    defect: float


def with_period(flowmap: FlowMap, period_k: int) -> FlowMap:
    """A shallow copy of ``flowmap`` over ``period_k`` forcing periods (fresh counters)."""
    if isinstance(period_k, bool) or not isinstance(period_k, (int, np.integer)) or period_k < 1:
        raise ValueError(f"period_k: must be a positive integer, got {period_k!r}")
    out = copy.copy(flowmap)
    out.period_k = int(period_k)
    out.counters = FlowCounters()
    return out


class OrbitProblem:
    """Period-k orbits of a flow map as a scaled continuation problem.

    Parameters
    ----------
    flowmap : FlowMap
        Its ``period_k`` is the period of the orbits.
    p_ref : float
        Reference parameter value (non-zero): the engine's parameter is p / p_ref.
    scale : float, optional
        State scale s (default ``flowmap.state_scale``).
    dfdp_step : float
        Relative step h of the difference dF/dlambda.
    dfdp_difference : {"central", "forward"}
        ``"central"``: (F(lambda + h) - F(lambda - h)) / 2h, two flows.
        ``"forward"``: (F(lambda + h) - F(lambda)) / h, one flow when
        F(lambda) is the cached residual of the point (a corrected point:
        its last corrector iterate). The truncation error O(h) = 1e-6
        relative is below the integration noise of either difference
        (about rtol / h).
    name : str
        Label of the problem.
    residual_with_monodromy : bool
        Integrate the monodromy with every residual (one flow serves F and
        F_u: right for a corrector that evaluates F_u at every iterate);
        False evaluates F by a plain flow and F_u by one with the monodromy
        (right when the corrector reuses its Jacobian).
    """

    def __init__(self, flowmap: FlowMap, p_ref: float, *, scale: float | None = None,
                 dfdp_step: float = 1e-6, name: str = "", residual_with_monodromy: bool = True,
                 dfdp_difference: str = "central"):
        if dfdp_difference not in ("central", "forward"):
            raise ValueError(f"dfdp_difference: must be 'central' or 'forward', got "
                             f"{dfdp_difference!r}")
        self.dfdp_difference = dfdp_difference
        if not (math.isfinite(p_ref) and p_ref != 0.0):
            raise ValueError(f"p_ref: must be a finite non-zero number, got {p_ref!r}")
        self.flowmap = flowmap
        self.system = ShootingSystem(flowmap)
        self.scale = float(flowmap.state_scale if scale is None else scale)
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"scale: must be a positive finite number, got {scale!r}")
        self.p_ref = float(p_ref)
        self.period_k = int(flowmap.period_k)
        self.dfdp_step = float(dfdp_step)
        self.residual_with_monodromy = bool(residual_with_monodromy)
        self.name = name or f"period-{self.period_k} orbits"
        self._monitor_cache: OrderedDict = OrderedDict()
        self._recent: OrderedDict = OrderedDict()      # (x, p) -> (F, M, info), monodromies
        self.monitor_evaluations = 0
        self.monitor_seconds = 0.0
        # collapse watch (period-doubled branches)
        self.half_flowmap: FlowMap | None = None
        self.collapse: Collapse | None = None
        self._last_defect: np.ndarray | None = None
        self._last_point: tuple | None = None
        self._max_defect = 0.0
        self._watching = False

    # ------------------------------------------------------------ units
    def physical(self, lam: float) -> float:
        """Physical parameter p = p_ref * lambda."""
        return float(lam) * self.p_ref

    def scaled(self, p: float) -> float:
        """Engine parameter lambda = p / p_ref."""
        return float(p) / self.p_ref

    def state(self, u) -> np.ndarray:
        """Flow-map state x = s u."""
        return np.ascontiguousarray(u, dtype=float) * self.scale

    def spawn_problem(self, period_k: int) -> "OrbitProblem":
        """The same problem for period-``period_k`` orbits (same scaling)."""
        return OrbitProblem(with_period(self.flowmap, period_k), self.p_ref, scale=self.scale,
                            dfdp_step=self.dfdp_step,
                            residual_with_monodromy=self.residual_with_monodromy,
                            dfdp_difference=self.dfdp_difference)

    # ------------------------------------------------------------ F, F_u, F_p
    def residual(self, u, lam) -> np.ndarray:
        F, _, info = self.system.evaluate(self.state(u), self.physical(lam),
                                          with_monodromy=self.residual_with_monodromy)
        if not info.ok:
            raise FloatingPointError(f"flow map failed: {info.message}")
        return F / self.scale

    def jacobian(self, u, lam) -> np.ndarray:
        return self.system.jacobian(self.state(u), self.physical(lam))

    def monodromy(self, u, lam) -> np.ndarray:
        """M at the orbit through s u (cached with the residual)."""
        return self.system.monodromy(self.state(u), self.physical(lam))

    def dfdp(self, u, lam) -> np.ndarray:
        """dF/dlambda by a central or forward difference of flows (``dfdp_difference``).

        The flow map is called directly for the shifted parameters, so the
        shooting system's cached monodromy at (u, lambda) is kept for the
        Jacobian; the forward difference reads F(u, lambda) from that cache.
        """
        x = self.state(u)
        h = self.dfdp_step * max(1.0, abs(lam))
        shifted = (lam + h, lam - h) if self.dfdp_difference == "central" else (lam + h,)
        ends = []
        for lp in shifted:
            x_end, _, info = self.flowmap(x, self.physical(lp), False)
            if not info.ok:
                raise FloatingPointError(f"flow map failed: {info.message}")
            ends.append(x_end)
        if self.dfdp_difference == "central":
            return (ends[0] - ends[1]) / (2.0 * h * self.scale)
        F, _, info = self.system.evaluate(x, self.physical(lam), with_monodromy=False)
        if not info.ok:
            raise FloatingPointError(f"flow map failed: {info.message}")
        return (ends[0] - x - F) / (h * self.scale)

    def half_defect(self, u, lam, flowmap: FlowMap | None = None) -> np.ndarray:
        """(P_j(s u) - s u) / s with ``flowmap`` (default: the watched half-period map)."""
        fm = flowmap if flowmap is not None else self.half_flowmap
        if fm is None:
            raise ValueError("half_defect: no half-period flow map (call watch_collapse)")
        x = self.state(u)
        x_end, _, info = fm(x, self.physical(lam), False)
        if not info.ok:
            raise FloatingPointError(f"flow map failed: {info.message}")
        return (x_end - x) / self.scale

    # ------------------------------------------------------------ orbit and monitor
    def orbit(self, u, lam, with_multipliers: bool = True) -> PeriodicOrbit:
        """The PeriodicOrbit of a point (multipliers from the cached monodromy).

        ``with_multipliers=False``: a plain flow only, the multipliers, vectors
        and monodromy are NaN (for quantities of the orbit itself: samples,
        grazing margins).
        """
        x = self.state(u)
        pp = self.physical(lam)
        key = (x.tobytes(), pp)
        if with_multipliers and key in self._recent:
            F, M, info = self._recent[key]          # e.g. a location probe's, at the located point
        else:
            F, M, info = self.system.evaluate(x, pp, with_monodromy=with_multipliers)
        if not info.ok:
            raise FloatingPointError(f"flow map failed: {info.message}")
        if M is not None:
            self._recent[key] = (F, M, info)
            self._recent.move_to_end(key)
            while len(self._recent) > RECENT_MONODROMIES:
                self._recent.popitem(last=False)
        if M is None:
            n = x.size
            M = np.full((n, n), np.nan)
            mu, vec = np.full(n, np.nan + 0j), np.full((n, n), np.nan + 0j)
            return PeriodicOrbit(
                x0=x, p=pp, parameter=self.flowmap.parameter,
                parameters=self.flowmap.parameters(pp), period_k=self.period_k,
                period=self.flowmap.period(pp), multipliers=mu, floquet_vectors=vec, monodromy=M,
                residual_norm=float(np.linalg.norm(F)), residual_history=(), iterations=0,
                status="converged", stable=False, stability_margin=float("nan"),
                contact_signature=self.flowmap.contact_signature(info), counters={},
                tolerances=self.flowmap.tolerances())
        mu, vec = floquet(M)
        return PeriodicOrbit(
            x0=x, p=pp, parameter=self.flowmap.parameter, parameters=self.flowmap.parameters(pp),
            period_k=self.period_k, period=self.flowmap.period(pp), multipliers=mu,
            floquet_vectors=vec, monodromy=M, residual_norm=float(np.linalg.norm(F)),
            residual_history=(), iterations=0, status="converged", stable=is_stable(mu),
            stability_margin=stability_margin(mu),
            contact_signature=self.flowmap.contact_signature(info), counters={},
            tolerances=self.flowmap.tolerances())

    def extra_monitor(self, u, lam, orbit: PeriodicOrbit, out: dict) -> None:
        """Subclass hook: add monitored quantities to ``out``."""

    def extra_probe_monitor(self, u, lam, orbit: PeriodicOrbit, out: dict) -> None:
        """Subclass hook: what the test functions read, for :meth:`probe_monitor`."""

    test_names: tuple = ()

    final_residual = None
    """Subclass hook: the residual computing what the monitor needs in the same flow
    (:class:`~gearbif.continuation.ContinuationProblem`); None: the plain residual."""

    def test_functions(self, u, lam, info) -> np.ndarray:
        """User event functions (none in the base class)."""
        return np.zeros(0)

    def watch_collapse(self, half_flowmap: FlowMap) -> None:
        """Monitor the defect against ``half_flowmap`` (period k/2) and stop on its reversal."""
        self.half_flowmap = half_flowmap
        self.collapse = None
        self._last_defect = None
        self._last_point = None
        self._max_defect = 0.0
        self._watching = True

    def monitor(self, u, lam) -> dict:
        key = (np.asarray(u, dtype=float).tobytes(), float(lam))
        hit = self._monitor_cache.get(key)
        if hit is not None:
            return hit
        wall = time.perf_counter()
        orbit = self.orbit(u, lam)
        out = {"multipliers": orbit.multipliers, "period": self.period_k}
        if self.half_flowmap is not None:
            d = self.half_defect(u, lam)
            nd = float(np.linalg.norm(d))
            out["half_defect"] = nd
            if self._watching:
                self._check_collapse(np.asarray(u, dtype=float), float(lam), d, nd)
        self.extra_monitor(u, lam, orbit, out)
        self.monitor_evaluations += 1
        self.monitor_seconds += time.perf_counter() - wall
        self._monitor_cache[key] = out
        while len(self._monitor_cache) > MONITOR_CACHE_SIZE:
            self._monitor_cache.popitem(last=False)
        return out

    def probe_monitor(self, u, lam, need: str) -> dict:
        """What a location probe needs: the multipliers (``need == "multipliers"``), or what
        the test functions read (``"test_functions"``: a plain flow, no monodromy)."""
        wall = time.perf_counter()
        out = {"period": self.period_k}
        if need == "multipliers":
            out["multipliers"] = self.orbit(u, lam).multipliers
        else:
            self.extra_probe_monitor(u, lam, self.orbit(u, lam, with_multipliers=False), out)
        self.monitor_evaluations += 1
        self.monitor_seconds += time.perf_counter() - wall
        return out

    def _check_collapse(self, u, lam, d, nd) -> None:
        last = self._last_defect
        if last is not None:
            nl = float(np.linalg.norm(last))
            cos = float(d @ last) / max(nd * nl, 1e-300)
            small = max(nd, nl) < 0.5 * self._max_defect
            if cos < -0.5 and small:
                lu, lp, ln = self._last_point
                self.collapse = Collapse(u=lu, p=lp, u_past=u.copy(), p_past=lam, defect=ln)
                raise SubharmonicCollapse(
                    f"the period-{self.period_k} orbit returned to a period-"
                    f"{self.half_flowmap.period_k} orbit near p = {self.physical(lp):.10g}")
        self._max_defect = max(self._max_defect, nd)
        self._last_defect = d
        self._last_point = (u.copy(), lam, nd)

    def describe(self, u, lam) -> str:
        """What the orbit was doing (for stop reasons)."""
        try:
            info = self.monitor(u, lam)
        except Exception as exc:  # the orbit itself may be the problem
            return f"the orbit could not be evaluated ({type(exc).__name__}: {exc})"
        mu = np.asarray(info["multipliers"])
        near_one = float(np.min(np.abs(mu - 1.0)))
        if near_one < 1e-2:
            return (f"a Floquet multiplier is near +1 (|mu - 1| = {near_one:.2e}, "
                    f"a fold or branch point)")
        return "regular orbit"

    def problem(self, p_from: float, p_to: float) -> ContinuationProblem:
        """The engine's problem on the physical parameter range [p_from, p_to]."""
        lo, hi = sorted((self.scaled(p_from), self.scaled(p_to)))
        names = tuple(self.test_names)
        return ContinuationProblem(
            residual=self.residual, jacobian=self.jacobian, dfdp=self.dfdp, monitor=self.monitor,
            test_functions=self.test_functions if names else None, test_names=names,
            probe_monitor=self.probe_monitor, final_residual=self.final_residual,
            describe=self.describe, p_min=lo, p_max=hi, name=self.name)

    def finalize(self, branch: Branch) -> Branch:
        """The engine branch with a collapse stop reported as ``"completed"``.

        Ends the collapse watch (later monitor calls only record the defect).
        """
        self._watching = False
        if self.collapse is None or branch.status != "error" \
                or "SubharmonicCollapse" not in branch.stop_reason:
            return branch
        c = self.collapse
        k2 = self.half_flowmap.period_k
        reason = (f"the period-{self.period_k} orbit collapsed onto a period-{k2} orbit between "
                  f"p = {self.physical(c.p):.10g} and {self.physical(c.p_past):.10g} (half-period "
                  f"defect {c.defect:.3g} s and reversing): the branch ends at a period doubling "
                  f"of a period-{k2} branch after {branch.n_steps} steps")
        return dataclasses.replace(branch, status="completed", stop_reason=reason,
                                   stop={"kind": "collapsed", "steps": int(branch.n_steps),
                                         "p": float(c.p), "detail": reason})

    def cost(self) -> dict:
        """Flow-map counters (``flow_seconds``: time inside the flow map) plus the monitor's."""
        out = self.flowmap.counters.snapshot()
        out["flow_seconds"] = out.pop("seconds")
        if self.half_flowmap is not None:
            out["half_period_flows"] = self.half_flowmap.counters.flow_evaluations
            out["half_period_seconds"] = self.half_flowmap.counters.seconds
        out["monitor_evaluations"] = self.monitor_evaluations
        out["monitor_seconds"] = self.monitor_seconds
        return out
