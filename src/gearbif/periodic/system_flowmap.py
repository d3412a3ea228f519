"""The stroboscopic map of a forced user system (:mod:`gearbif.systems`), events and impacts included.

:class:`SystemFlowMap` is the flow map :math:`P(x; p) = \\varphi_{t_0 + kT(p)}(x)`
of a compiled system with one of its parameters as the continuation parameter
p (in the user's units); the other parameters are fixed. Its monodromy is the
variational matrix carried through every switching event (saltation of the
field jump, in the kernel) and every reset (saltation of the impact,
:func:`gearbif.integrate.system_flow.reset_saltation`). The initial mode is the
side of every switching surface at the start point.

The continuation parameter may be a pair of parameter names (p is then the
pair of their values: two-parameter curves,
:func:`gearbif.continuation.multiplier_curves.flowmap_functions`). An
autonomous system has no forcing period: with ``duration`` = τ the map is its
time-τ map :math:`x \\mapsto \\varphi_\\tau(x)` (e.g. the time-1 map of a focus);
its limit cycles, whose period is unknown, belong to
:class:`gearbif.periodic.autonomous.AutonomousFlow`.
"""

from __future__ import annotations

import time

import numpy as np

from ..integrate.system_flow import system_flow
from ..kernels import rk
from ..model.case import CaseError
from .flowmap import FlowInfo, FlowMap, _kernel_counts

__all__ = ["SystemFlowMap"]


class SystemFlowMap(FlowMap):
    """Flow map of a compiled forced system over ``period_k`` forcing periods.

    Parameters
    ----------
    csys : CompiledSystem
    parameter : str or pair of str
        Name of the continuation parameter p (a pair: p is the pair of values).
    values : dict, optional
        Values of the other parameters (default: the system's defaults).
    period_k : int
    t0 : float
        Phase of the section (start time).
    rtol, atol : float
        Integration tolerances.
    state_scale : float
        Typical state magnitude.
    method : "dp5" or "dop853"
    max_resets : int
        Impacts allowed per period (more: the evaluation fails, chattering).
    duration : float, optional
        For an autonomous system only: the return time τ of the map (the
        "forcing period" of the time-τ map).
    """

    autonomous = False

    def __init__(self, csys, parameter: str | tuple, values: dict | None = None, *, period_k: int = 1,
                 t0: float = 0.0, rtol: float = 1e-11, atol: float = 1e-13,
                 state_scale: float = 1.0, method: str = "dp5", max_steps: int = 10_000_000,
                 max_resets: int = 10_000, duration: float | None = None):
        super().__init__()
        system = csys.system
        if system.autonomous and duration is None:
            raise CaseError(f"system: {system.name} is autonomous (no forcing period); "
                            f"its periodic orbits are limit cycles "
                            f"(gearbif.periodic.AutonomousFlow), or give duration for its "
                            f"time-duration map")
        if duration is not None:
            if not system.autonomous:
                raise CaseError(f"duration: {system.name} is forced; its map lasts its "
                                f"forcing period")
            if isinstance(duration, bool) or not isinstance(duration, (int, float)) \
                    or not (np.isfinite(duration) and duration > 0):
                raise CaseError(f"duration: must be a positive finite number, got {duration!r}")
        self.duration = None if duration is None else float(duration)
        if isinstance(period_k, bool) or not isinstance(period_k, (int, np.integer)) \
                or period_k < 1:
            raise CaseError(f"period_k: must be a positive integer, got {period_k!r}")
        names = ((parameter,) if isinstance(parameter, str)
                 else tuple(parameter) if isinstance(parameter, (tuple, list)) else ())
        if not 1 <= len(names) <= 2 or not all(isinstance(k, str) for k in names):
            raise CaseError(f"parameter: must be a parameter name or a pair of them, "
                            f"got {parameter!r}")
        self.index = np.array([system.index(k) for k in names], dtype=np.int64)
        self.csys = csys
        self.base = system.params(values)
        self.n = system.n
        self.period_k = int(period_k)
        self.parameter = parameter
        self.t0 = float(t0)
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.state_scale = float(state_scale)
        self.method = method
        self.max_steps = int(max_steps)
        self.max_resets = int(max_resets)

    def args(self, p: float) -> np.ndarray:
        """The parameter array at continuation parameter value p."""
        out = self.base.copy()
        out[self.index] = np.asarray(p, dtype=np.float64).reshape(self.index.shape)
        return out

    def parameters(self, p: float) -> dict:
        return self.csys.system.as_dict(self.args(p))

    def forcing_period(self, p: float) -> float:
        if self.duration is not None:
            return self.duration
        return self.csys.system.period(self.args(p))

    def period(self, p: float) -> float:
        return self.period_k * self.forcing_period(p)

    def tolerances(self) -> dict:
        return {"rtol": self.rtol, "atol": self.atol, "method": self.method}

    def __call__(self, x, p, with_monodromy: bool = False):
        x = self._check_state(x)
        args = self.args(p)
        t1 = self.t0 + self.period(p)
        mode0 = self.csys.initial_mode(self.t0, x, args)
        cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
        wall = time.perf_counter()
        fr = system_flow(self.csys, args, x, self.t0, t1,
                         V0=np.eye(self.n) if with_monodromy else None, mode0=mode0,
                         rtol=self.rtol, atol=self.atol, method=self.method,
                         max_steps=self.max_steps, max_resets=self.max_resets, counters=cnt)
        seconds = time.perf_counter() - wall
        self.counters.add(cnt, with_monodromy, seconds)
        ok = fr.ok and fr.t_end >= t1 - 1e-12 * max(1.0, abs(t1)) \
            and bool(np.all(np.isfinite(fr.y_end)))
        info = FlowInfo(ok, "ok" if ok else fr.message, fr.event_t, fr.event_index,
                        fr.event_sign, mode0, fr.mode_end,
                        {**_kernel_counts(cnt), "resets": fr.resets, "seconds": seconds})
        return fr.y_end.copy(), (fr.V_end if with_monodromy else None), info

    def contact_signature(self, info: FlowInfo) -> dict:
        """Number of firings of every event over the period, by name and direction."""
        names = [e.name for e in self.csys.system.events]
        out = {name: {"rising": 0, "falling": 0} for name in names}
        for i, s in zip(info.event_index, info.event_sign):
            out[names[int(i)]]["rising" if s > 0 else "falling"] += 1
        return out
