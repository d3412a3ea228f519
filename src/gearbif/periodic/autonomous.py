"""The flow of an autonomous jitted system over a free duration (limit cycles, equilibria).

An autonomous system :math:`\\dot x = f(x; p)` has no forcing period: a periodic
orbit (limit cycle) has an unknown period T, so the map to integrate is

.. math::  (x, T) \\mapsto \\varphi_T(x; p), \\qquad
           \\frac{\\partial \\varphi_T}{\\partial x} = M, \\qquad
           \\frac{\\partial \\varphi_T}{\\partial T} = f(\\varphi_T(x)),

with M the solution at T of the variational equations :math:`\\dot V = J V`,
:math:`V(0) = I` (J = f_x from the system's Jacobian product). The same
object gives :math:`f` and :math:`J` at a point, which is all an equilibrium
branch needs (:mod:`gearbif.continuation.equilibria`).

The system is the generic dispatcher pair of
:func:`gearbif.integrate.generic.ode_flow`: ``rhs(t, y, mode, args, out)`` and
``jvp(t, y, mode, args, V, out)`` (J @ V); t is passed but must not matter.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..integrate.generic import ode_flow
from ..kernels import rk
from ..model.case import CaseError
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
    """Flow, vector field and Jacobian of an autonomous jitted system at parameter p.

    Parameters
    ----------
    rhs, jvp : numba dispatchers
        ``rhs(t, y, mode, args, out)`` and ``jvp(t, y, mode, args, V, out)``;
        ``jvp`` is required (monodromy and Jacobian).
    args_builder : callable ``p -> args``
        The numba-typable ``args`` at parameter value p (p may be a tuple for
        two-parameter problems).
    n : int
        State dimension.
    rtol, atol : float
        Integration tolerances (the monodromy is included in the error control).
    parameter : str
        Name of p (documentation and results).
    state_scale : float
        Typical state magnitude (floor of relative Newton tolerances).
    method : ``"dp5"`` or ``"dop853"``.
    max_steps : int
        Step budget of one integration.
    """

    def __init__(self, rhs, jvp, args_builder, n: int, *, rtol: float = 1e-10,
                 atol: float = 1e-12, parameter: str = "p", state_scale: float = 1.0,
                 method: str = "dop853", max_steps: int = 10_000_000):
        if jvp is None:
            raise CaseError("jvp: an autonomous flow needs the Jacobian product (got None)")
        if not callable(args_builder):
            raise CaseError("args_builder: must be callable p -> args")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise CaseError(f"n: must be a positive integer, got {n!r}")
        for name, v in (("rtol", rtol), ("atol", atol), ("state_scale", state_scale)):
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise CaseError(f"{name}: must be a positive finite number, got {v!r}")
        self.rhs, self.jvp, self.args_builder = rhs, jvp, args_builder
        self.n = int(n)
        self.rtol, self.atol = float(rtol), float(atol)
        self.parameter = str(parameter)
        self.state_scale = float(state_scale)
        self.method = method
        self.max_steps = int(max_steps)
        self.counters = FlowCounters()
        self._mode = np.zeros(1, dtype=np.int64)

    def tolerances(self) -> dict:
        return {"rtol": self.rtol, "atol": self.atol, "method": self.method}

    def _state(self, x) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"state: expected shape ({self.n},), got {x.shape}")
        return x

    def field(self, x, p) -> np.ndarray:
        """f(x; p)."""
        x = self._state(x)
        out = np.empty(self.n)
        self.rhs(0.0, x, self._mode, self.args_builder(p), out)
        return out

    def jacobian(self, x, p) -> np.ndarray:
        """J = f_x(x; p) (the Jacobian product applied to the identity)."""
        x = self._state(x)
        out = np.empty((self.n, self.n))
        self.jvp(0.0, x, self._mode, self.args_builder(p), np.eye(self.n), out)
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
        args = self.args_builder(p)
        cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
        t_out = np.linspace(0.0, T, samples) if samples > 0 else None
        V0 = np.eye(self.n) if with_monodromy else np.empty((self.n, 0))
        wall = time.perf_counter()
        fr = ode_flow(self.rhs, args, x, 0.0, T, jvp=self.jvp, V0=V0, var_error=True,
                      rtol=self.rtol, atol=self.atol, max_steps=self.max_steps, counters=cnt,
                      t_out=t_out, method=self.method)
        seconds = time.perf_counter() - wall
        self.counters.add(cnt, with_monodromy, seconds)
        ok = fr.ok and fr.t_end >= T * (1 - 1e-12) and bool(np.all(np.isfinite(fr.y_end)))
        msg = "ok" if ok else (fr.message if not fr.ok else
                               "the integration stopped early or the state is not finite")
        f_end = self.field(fr.y_end, p) if ok else np.full(self.n, np.nan)
        return CycleFlow(fr.y_end.copy(), fr.V_end.copy() if with_monodromy else None, f_end,
                         fr.y_out.copy() if samples > 0 else np.empty((0, self.n)), ok, msg,
                         {"rhs_evaluations": int(cnt[rk.C_NFEV]),
                          "jacobian_products": int(cnt[rk.C_NJVP]),
                          "steps": int(cnt[rk.C_NSTEP]), "seconds": seconds})
