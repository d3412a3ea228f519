"""Flows of a compiled user system (:mod:`gearbif.systems`), impacts included.

Switching events (mode changes, jumps of the vector field) are handled inside
the kernel (:func:`gearbif.kernels.rk.integrate`, with the saltation matrix
of the field jump). A reset event is terminal for the kernel: the driver
applies the state jump y+ = R(y-) and maps the variational matrix by the
saltation matrix of the reset

.. math:: S = R_y + \\frac{(f^+ - R_y f^-)\\, \\nabla h^T}{\\nabla h \\cdot f^- + h_t},

then restarts the kernel at the event time (Müller, "Calculation of Lyapunov
exponents for dynamic systems with discontinuities", Chaos Solitons Fractals
5, 1995; Leine & Nijmeijer, *Dynamics and Bifurcation of Non-Smooth
Mechanical Systems*, 2004, Sec. 3.5). After a reset the state lies on the
surface h = 0 with the trajectory leaving it; the crossing back to the free
side is not in the event's direction and does not fire.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels import codes as rk
from ..kernels.codes import step_control
from .flow import check_method
from .generic import OdeFlowResult

__all__ = ["SystemFlowResult", "system_flow", "reset_saltation"]

STATUS_TOO_MANY_RESETS = -10
"""Status of a flow that reached ``max_resets`` impacts (chattering, Zeno)."""


@dataclass(frozen=True)
class SystemFlowResult(OdeFlowResult):
    """:class:`~gearbif.integrate.generic.OdeFlowResult` with the number of resets (impacts);
    the event log includes the reset events."""

    resets: int = 0

    @property
    def message(self) -> str:
        if self.status == STATUS_TOO_MANY_RESETS:
            return f"too many resets ({self.resets}): chattering or an accumulation of impacts"
        return super().message


def reset_saltation(csys, i: int, t: float, y_minus: np.ndarray, y_plus: np.ndarray,
                    p: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """Saltation matrix S of reset event i at (t, y-) -> y+ (module docstring)."""
    n = csys.n
    f = csys.fields
    R = np.empty((n, n))
    f.reset_jacobian(i, t, y_minus, p, R)
    fm = np.empty(n)
    fp = np.empty(n)
    f.rhs(t, y_minus, mode, p, fm)
    f.rhs(t, y_plus, mode, p, fp)
    grad = np.empty(n + 1)
    f.event_grad(i, t, y_minus, mode, p, grad)
    den = float(grad[:n] @ fm + grad[n])
    if den == 0.0:
        raise FloatingPointError(f"event {csys.system.events[i].name}: the trajectory is "
                                 f"tangent to the surface at t = {t} (grazing impact)")
    return R + np.outer(fp - R @ fm, grad[:n]) / den


def system_flow(csys, p, y0, t0: float, t1: float, *, V0=None, mode0=None, rtol=1e-10,
                atol=1e-12, t_out=None, method="dp5", max_steps=10_000_000, max_events=10_000,
                max_resets=10_000, counters=None, var_error=True, h0=0.0,
                hmax=0.0) -> SystemFlowResult:
    """Integrate a compiled system from t0 to t1 with its events and resets.

    Parameters
    ----------
    csys : CompiledSystem
    p : (n_par,) float array of parameters (user units, :meth:`CompiledSystem.params`).
    y0 : (n,) initial state.
    V0 : (n, m) initial variational matrix (None: no variational equations).
    mode0 : initial mode (default :meth:`CompiledSystem.initial_mode` at (t0, y0)).
    t_out : sample times in [t0, t1] (y_out rows; NaN where not reached).
    max_events : capacity of the event log; max_resets : impacts allowed.
    var_error : include V in the step-size control (as :class:`OdeFlowMap`).
    """
    check_method(method)
    max_events = max(int(max_events), 1)       # the terminal reset event must be logged
    p = np.ascontiguousarray(p, dtype=np.float64)
    y = np.array(y0, dtype=np.float64)
    n = csys.n
    if y.shape != (n,):
        raise ValueError(f"y0: expected shape ({n},), got {y.shape}")
    V = (np.empty((n, 0)) if V0 is None else np.array(V0, dtype=np.float64, order="C"))
    mode = (csys.initial_mode(t0, y, p) if mode0 is None
            else np.array(mode0, dtype=np.int64))
    t_out = np.empty(0) if t_out is None else np.ascontiguousarray(t_out, dtype=float)
    y_out = np.full((t_out.shape[0], n), np.nan)
    mode_out = np.empty((t_out.shape[0], mode.shape[0]), dtype=np.int64)
    nev = csys.n_events
    ev_dir = csys.directions if nev else np.zeros(0, np.int64)
    ev_term = csys.reset_events if nev else np.zeros(0, np.bool_)
    cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64) if counters is None else counters
    ctrl = step_control(method, rtol, atol, n, h0=h0, hmax=hmax, max_steps=max_steps,
                        var_error=var_error and V.shape[1] > 0)
    log_t, log_i, log_s = [], [], []
    t = float(t0)
    resets = 0
    status = rk.STATUS_OK
    while True:
        ev_t = np.empty(max_events)
        ev_i = np.empty(max_events, dtype=np.int64)
        ev_s = np.empty(max_events, dtype=np.int64)
        # samples strictly after t: those at or before were written by the last segment
        first = int(np.searchsorted(t_out, t, side="right")) if resets else 0
        seg_out = t_out[first:]
        seg_y = np.empty((seg_out.shape[0], n))
        seg_mode = np.empty((seg_out.shape[0], mode.shape[0]), dtype=np.int64)
        t_end, y_end, status, n_log = csys.integrate(
            p, t, float(t1), y, mode, V, ctrl, seg_out, seg_y, seg_mode, ev_dir, ev_term,
            ev_t, ev_i, ev_s, cnt)
        reached = seg_out <= t_end
        y_out[first:][reached] = seg_y[reached]
        mode_out[first:][reached] = seg_mode[reached]
        log_t.extend(ev_t[:n_log])
        log_i.extend(ev_i[:n_log])
        log_s.extend(ev_s[:n_log])
        t, y = float(t_end), np.array(y_end)
        if status != rk.STATUS_TERMINAL_EVENT:
            break
        if resets >= max_resets:
            status = STATUS_TOO_MANY_RESETS
            break
        i = next(int(k) for k in ev_i[:n_log][::-1] if ev_term[k])
        y_plus = np.empty(n)
        csys.fields.reset(i, t, y, p, y_plus)
        if V.shape[1]:
            V = np.ascontiguousarray(reset_saltation(csys, i, t, y, y_plus, p, mode) @ V)
        y = y_plus
        resets += 1
        if t >= t1 - 1e-14 * max(abs(t0), abs(t1), 1.0):
            status = rk.STATUS_OK
            break
    return SystemFlowResult(t, y, V if V.shape[1] else None, y_out, mode, status, cnt,
                            np.array(log_t), np.array(log_i, dtype=np.int64),
                            np.array(log_s, dtype=np.int64), resets)
