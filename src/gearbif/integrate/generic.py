"""Generic ODE flows on the numba integrator (any jitted system, for textbook problems).

The system is ``rhs(t, y, mode, args, out)`` with optional ``jvp(t, y, mode, args, V, out)``
(J @ V) and optional events (see :mod:`gearbif.kernels.rk`). ``args`` is any
numba-typable value (a tuple of arrays and floats).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..kernels import codes as rk
from ..kernels import pairs
from ..kernels.codes import step_control
from ..kernels.rk import integrate
from ..kernels.noop import no_event_grad, no_events, no_jvp, no_on_event
from .flow import KernelStatus, check_method


@dataclass(frozen=True)
class OdeFlowResult(KernelStatus):
    """End state, optional variational matrix, samples, event log, status and counters.

    ``event_t``, ``event_index``, ``event_sign``: the located events (time, event
    function, +1 rising / -1 falling), at most ``max_events`` of them.
    """

    t_end: float
    y_end: np.ndarray
    V_end: np.ndarray | None
    y_out: np.ndarray
    mode_end: np.ndarray
    status: int
    counters: np.ndarray
    event_t: np.ndarray = field(default_factory=lambda: np.empty(0))
    event_index: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    event_sign: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))


def ode_flow(rhs, args, y0, t0, t1, *, jvp=None, V0=None, rtol=1e-10, atol=1e-12,
             t_out=None, mode0=None, events=None, event_grad=None, on_event=None,
             n_events=0, max_steps=10_000_000, counters=None, var_error=False,
             method="dp5", h0=0.0, hmax=0.0, y_bound=np.inf, event_direction=None,
             max_events=0) -> OdeFlowResult:
    """Integrate a generic jitted system from t0 to t1 (DP5 or DOP853 with dense output).

    Parameters
    ----------
    rhs : numba dispatcher ``rhs(t, y, mode, args, out)``.
    args : numba-typable parameters passed through to rhs/jvp.
    jvp, V0 : Jacobian product and initial variational matrix (n, m) for V' = J V.
    events, event_grad, on_event, n_events : optional event machinery.
    event_direction : (n_events,) 0 any, +1 rising, -1 falling crossings count (default 0).
    max_events : capacity of the event log (0: no log).
    var_error : include V in the step-size control (see :func:`gearbif.kernels.rk.integrate`).
    method : ``"dp5"`` (Dormand-Prince 5(4)) or ``"dop853"`` (8(5,3)), both on
        :func:`gearbif.kernels.rk.integrate`.
    h0, hmax : initial and maximum step (<= 0: automatic, none); h0 = hmax with loose
        tolerances gives fixed steps (order tests).
    y_bound : a state with some |y_i| beyond it has diverged (status ``diverged``).
    """
    check_method(method)
    y0 = np.ascontiguousarray(y0, dtype=float)
    n = y0.shape[0]
    with_var = V0 is not None
    if with_var and jvp is None:
        raise ValueError("ode_flow: V0 given without jvp")
    V = np.array(V0, dtype=float, order="C") if with_var else np.empty((n, 0))
    t_out = np.empty(0) if t_out is None else np.ascontiguousarray(t_out, dtype=float)
    y_out = np.empty((t_out.shape[0], n))
    mode = np.zeros(1, dtype=np.int64) if mode0 is None else np.array(mode0, dtype=np.int64)
    mode_out = np.empty((t_out.shape[0], mode.shape[0]), dtype=np.int64)
    ev_dir = (np.zeros(n_events, dtype=np.int64) if event_direction is None
              else np.array(np.broadcast_to(event_direction, (n_events,)), dtype=np.int64))
    ev_term = np.zeros(n_events, dtype=np.bool_)
    ev_t = np.empty(max_events)
    ev_i = np.empty(max_events, dtype=np.int64)
    ev_s = np.empty(max_events, dtype=np.int64)
    cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64) if counters is None else counters
    ctrl = step_control(method, rtol, atol, n, h0=h0, hmax=hmax, max_steps=max_steps,
                        y_bound=y_bound, var_error=var_error)
    t_end, y_end, status, n_log = integrate(
        rhs, jvp if with_var else no_jvp, events or no_events, event_grad or no_event_grad,
        on_event or no_on_event, args, float(t0), float(t1), y0, mode, V, ctrl, t_out, y_out,
        mode_out, ev_dir, ev_term, ev_t, ev_i, ev_s, cnt, pairs.BOTH)
    return OdeFlowResult(t_end, y_end, V if with_var else None, y_out, mode, status, cnt,
                         ev_t[:n_log].copy(), ev_i[:n_log].copy(), ev_s[:n_log].copy())
