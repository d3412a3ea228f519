"""The flow of an autonomous user system over a free duration (limit cycles, equilibria).

An autonomous system :math:`\\dot x = f(x; p)` has no forcing period: a periodic
orbit (limit cycle) has an unknown period T, so the map to integrate is

.. math::  (x, T) \\mapsto \\varphi_T(x; p), \\qquad
           \\frac{\\partial \\varphi_T}{\\partial x} = M, \\qquad
           \\frac{\\partial \\varphi_T}{\\partial T} = f(\\varphi_T(x)),

with M the solution at T of the variational equations :math:`\\dot V = J V`,
:math:`V(0) = I` (J = f_x from the system's Jacobian product, analytic when
the system gives one, else its central-difference default). The same object
gives :math:`f` and :math:`J` at a point, which is all an equilibrium branch
needs (:mod:`gearbif.continuation.equilibria`).

The system is a :class:`gearbif.systems.System` without a forcing period (or
its :class:`~gearbif.systems.CompiledSystem`), integrated by
:func:`gearbif.integrate.system_flow.system_flow` on the integrator kernel
shared by all user systems: a new system compiles only its own small
functions. Events are integrated like those of a forced system (switching
with the saltation matrix of the field jump, resets of impacts); the mode at
the start of every integration is the side of each surface at x (the tests of
limit cycles cover smooth systems only).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..integrate.flow import check_method
from ..integrate.system_flow import system_flow
from ..kernels import rk
from ..model.case import CaseError
from ..systems import CompiledSystem, System, compile_system
from .flowmap import FlowCounters

__all__ = ["AutonomousFlow", "CycleFlow"]


@dataclass(frozen=True)
class CycleFlow:
    """One integration of an autonomous system over [0, T].

    Attributes
    ----------
    x_end : (n,) the end state :math:`\\varphi_T(x)`.
    monodromy : (n, n) or None, :math:`\\partial \\varphi_T / \\partial x`.
    field_end : (n,) :math:`f(\\varphi_T(x))` (the derivative of the end state in T).
    samples : (m, n) states at ``m`` equally spaced times in [0, T] (m = 0: none).
    ok : the integration reached T with a finite state; ``message`` says why not.
    counters : rhs evaluations, Jacobian products, steps, rejected steps, seconds.
    """

    x_end: np.ndarray
    monodromy: np.ndarray | None
    field_end: np.ndarray
    samples: np.ndarray
    ok: bool
    message: str
    counters: dict = field(default_factory=dict)


class AutonomousFlow:
    """Flow, vector field and Jacobian of an autonomous user system at parameter p.

    Parameters
    ----------
    system : System or CompiledSystem
        An autonomous system (no ``forcing_frequency`` / ``forcing_period``);
        a System is compiled (:func:`gearbif.systems.compile_system`).
    parameter : str
        Name of the continuation parameter p: one of the system's parameters,
        or, with ``parameters_at``, the label of p in results.
    values : dict, optional
        Values of the other parameters (default: the system's defaults).
    parameters_at : callable ``p -> {name: value}``, optional
        The parameter values that depend on p (p may then be anything,
        e.g. a tuple for two-parameter problems), applied over ``values``;
        default ``{parameter: p}``.
    rtol, atol : float
        Integration tolerances (the monodromy is included in the error control).
    state_scale : float
        Typical state magnitude (floor of relative Newton tolerances).
    method : ``"dp5"`` or ``"dop853"``.
    max_steps : int
        Step budget of one integration.
    """

    def __init__(self, system, parameter: str, values: dict | None = None, *,
                 parameters_at: Callable | None = None, rtol: float = 1e-10,
                 atol: float = 1e-12, state_scale: float = 1.0, method: str = "dop853",
                 max_steps: int = 10_000_000):
        if not isinstance(system, (System, CompiledSystem)):
            raise CaseError(f"system: must be a gearbif.systems.System or CompiledSystem, "
                            f"got {type(system).__name__}")
        desc = system if isinstance(system, System) else system.system
        if not desc.autonomous:
            raise CaseError(f"system: {desc.name} is forced (it has a forcing period); its "
                            f"periodic orbits are fixed points of "
                            f"gearbif.periodic.system_flowmap.SystemFlowMap")
        if not isinstance(parameter, str) or not parameter:
            raise CaseError(f"parameter: must be a non-empty string, got {parameter!r}")
        if parameters_at is None:
            desc.index(parameter)                  # CaseError naming the parameters
        elif not callable(parameters_at):
            raise CaseError("parameters_at: must be callable p -> {name: value}")
        for name, v in (("rtol", rtol), ("atol", atol), ("state_scale", state_scale)):
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise CaseError(f"{name}: must be a positive finite number, got {v!r}")
        check_method(method)
        self.values = dict(values or {})
        self.base = desc.params(self.values)
        self.csys = compile_system(system) if isinstance(system, System) else system
        self.parameters_at = parameters_at
        self.n = desc.n
        self.rtol, self.atol = float(rtol), float(atol)
        self.parameter = parameter
        self.state_scale = float(state_scale)
        self.method = method
        self.max_steps = int(max_steps)
        self.counters = FlowCounters()

    def args(self, p) -> np.ndarray:
        """The system's parameter array at p (user units)."""
        if self.parameters_at is None:
            out = self.base.copy()
            out[self.csys.system.index(self.parameter)] = float(p)
            return out
        return self.csys.system.params({**self.values, **self.parameters_at(p)})

    def parameters(self, p) -> dict:
        """All parameter values at p, by name."""
        return self.csys.system.as_dict(self.args(p))

    def tolerances(self) -> dict:
        return {"rtol": self.rtol, "atol": self.atol, "method": self.method}

    def _state(self, x) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"state: expected shape ({self.n},), got {x.shape}")
        return x

    def field(self, x, p) -> np.ndarray:
        """f(x; p) (in the mode of x)."""
        return self.csys.field(0.0, self._state(x), self.args(p))

    def jacobian(self, x, p) -> np.ndarray:
        """J = f_x(x; p) (the Jacobian product applied to the identity, in the mode of x)."""
        x = self._state(x)
        args = self.args(p)
        out = np.empty((self.n, self.n))
        self.csys.fields.jvp(0.0, x, self.csys.initial_mode(0.0, x, args), args,
                             np.eye(self.n), out)
        return out

    def __call__(self, x, T: float, p, with_monodromy: bool = True,
                 samples: int = 0) -> CycleFlow:
        """Integrate from x over [0, T] (``samples`` equally spaced states recorded)."""
        x = self._state(x)
        T = float(T)
        if not (np.isfinite(T) and T > 0):
            return CycleFlow(np.full(self.n, np.nan), None, np.full(self.n, np.nan),
                             np.empty((0, self.n)), False,
                             f"period: must be positive and finite, got {T}")
        args = self.args(p)
        cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
        t_out = np.linspace(0.0, T, samples) if samples > 0 else None
        wall = time.perf_counter()
        fr = system_flow(self.csys, args, x, 0.0, T,
                         V0=np.eye(self.n) if with_monodromy else None, rtol=self.rtol,
                         atol=self.atol, max_steps=self.max_steps, counters=cnt, t_out=t_out,
                         method=self.method)
        seconds = time.perf_counter() - wall
        self.counters.add(cnt, with_monodromy, seconds)
        ok = fr.ok and fr.t_end >= T * (1 - 1e-12) and bool(np.all(np.isfinite(fr.y_end)))
        msg = "ok" if ok else (fr.message if not fr.ok else
                               "the integration stopped early or the state is not finite")
        f_end = (self.csys.field(T, fr.y_end, args, fr.mode_end) if ok
                 else np.full(self.n, np.nan))
        return CycleFlow(fr.y_end.copy(), fr.V_end.copy() if with_monodromy else None, f_end,
                         fr.y_out.copy() if samples > 0 else np.empty((0, self.n)), ok, msg,
                         {"rhs_evaluations": int(cnt[rk.C_NFEV]),
                          "jacobian_products": int(cnt[rk.C_NJVP]),
                          "steps": int(cnt[rk.C_NSTEP]), "seconds": seconds,
                          "resets": fr.resets})
