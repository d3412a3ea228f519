"""Cross-check path: the gear model integrated by :func:`scipy.integrate.solve_ivp`.

The vector field is the same jitted kernel as the numba path
(:func:`gearbif.kernels.gear.gear_rhs`), but with the contact state derived
from the deflections at every call, so that scipy sees a pure function of
``(tau, y)``:

.. math::
    y' = f(\\tau, y; s(\\tau, y)), \\qquad
    s_m = \\begin{cases} +1 & D_m \\ge b_m \\\\ 0 & |D_m| < b_m \\\\ -1 & D_m \\le -b_m
    \\end{cases}

(``D_m = Delta_m - e_m(tau)``). The dead zone is continuous, so with mesh
dampers that act always the field is continuous with a jump in its first
derivative at contact changes; scipy integrates through them without
restarting (its error control absorbs the loss of smoothness). Implicit methods
get the analytic Jacobian :func:`~gearbif.kernels.gear.gear_jacobian` of the
active contact state.

Contact changes are reported through scipy's event machinery: one callable per
switching function ``h_{2m} = D_m - b_m`` and ``h_{2m+1} = D_m + b_m`` of every
mesh with backlash (``.terminal = False``, ``.direction = 0``), whose roots
scipy locates on its dense output (:func:`scipy_events`). Time is in mesh
cycles ``tau = f_m t``, as in the kernels.
"""

from __future__ import annotations

import numpy as np
from numba import typeof

from ..kernels import gear as gk
from ..kernels.gear import jacobian_of_state, rhs_of_state
from .partial import RawRun
from .result import CONTACT_UNKNOWN


def _fast_entry(dispatcher, *example):
    """The compiled entry point for these argument types (skips numba's per-call type dispatch).

    Typing the ``GearArrays`` named tuple on every call costs ~15 us, more than
    the kernel itself; the entry point only unboxes. Falls back to the dispatcher.
    """
    dispatcher(*example)
    sig = tuple(typeof(a) for a in example)
    cres = dispatcher.overloads.get(sig)
    return cres.entry_point if cres is not None else dispatcher


class GearSystem:
    """scipy-style callables ``fun(t, y)``, ``jac(t, y)`` and event values of one gear run.

    Parameters
    ----------
    model : GearModel
    args : tuple
        ``model.args(f, T)`` (its scratch buffer is used; one system per thread).
    """

    def __init__(self, model, args):
        self.model = model
        self.args = args
        self.n2 = 2 * model.n
        self.nm = model.n_mesh
        self._mode = np.empty(self.nm, dtype=np.int64)
        y = np.zeros(self.n2)
        self._rhs = _fast_entry(rhs_of_state, 0.0, y, args, self._mode, np.empty(self.n2))
        self._jac = _fast_entry(jacobian_of_state, 0.0, y, args, self._mode,
                                np.empty((self.n2, self.n2)))
        self._events = _fast_entry(gk.gear_events, 0.0, y, self._mode, args, np.empty(2 * self.nm))
        self._grad = np.empty(self.n2 + 1)
        self._ev_key = None
        self._ev_val = np.empty(2 * self.nm)
        self.nfev = 0
        self.njev = 0

    def fun(self, t, y):
        """dy/dtau at (t, y)."""
        out = np.empty(self.n2)
        self._rhs(float(t), np.ascontiguousarray(y, dtype=float), self.args, self._mode, out)
        self.nfev += 1
        return out

    def jac(self, t, y):
        """Dense Jacobian df/dy at (t, y)."""
        out = np.empty((self.n2, self.n2))
        self._jac(float(t), np.ascontiguousarray(y, dtype=float), self.args, self._mode, out)
        self.njev += 1
        return out

    def mode(self, t, y) -> np.ndarray:
        """Contact state of every mesh at (t, y)."""
        mode = np.empty(self.nm, dtype=np.int64)
        gk.gear_mode_from_state(float(t), np.ascontiguousarray(y, dtype=float), self.args, mode)
        return mode

    def event_value(self, i, t, y) -> float:
        """Switching function h_i(t, y); all of them are computed once per (t, y)."""
        y = np.ascontiguousarray(y, dtype=float)
        key = (float(t), y.tobytes())
        if key != self._ev_key:
            self._events(float(t), y, self._mode, self.args, self._ev_val)
            self._ev_key = key
        return float(self._ev_val[i])

    def event_rate(self, i, t, y) -> float:
        """dh_i/dtau = grad_z h_i . z' + dh_i/dtau (continuous across the contact change)."""
        y = np.ascontiguousarray(y, dtype=float)
        gk.gear_event_grad(int(i), float(t), y, self._mode, self.args, self._grad)
        n = self.n2 // 2
        return float(self._grad[:n] @ y[n:] + self._grad[self.n2])


def _event_callables(system: GearSystem):
    b = np.asarray(system.model.arrays.b)
    out = []
    for m in range(system.nm):
        if b[m] == 0.0:
            continue          # linear mesh: no switching function
        for i in (2 * m, 2 * m + 1):
            def event(t, y, _i=i):
                return system.event_value(_i, t, y)
            event.terminal = False
            event.direction = 0
            event.event_index = i
            event.mesh = m
            out.append(event)
    return out


def scipy_events(model, args) -> list:
    """Event callables ``h(t, y)`` for :func:`scipy.integrate.solve_ivp`.

    One per switching function of every mesh with backlash:
    ``h_{2m} = D_m - b_m`` (drive-side contact is lost / regained) and
    ``h_{2m+1} = D_m + b_m`` (back-side contact), ``D_m = Delta_m - e_m(tau)``,
    in the kernel's time (mesh cycles) and state ``y = [z, dz/dtau]``.
    Each has ``.terminal = False``, ``.direction = 0``, and carries
    ``.event_index`` (the kernel's event number i) and ``.mesh`` (m).
    """
    return _event_callables(GearSystem(model, args))


def _solve(method, system, t0, t1, y0, rtol, atol, *, events=None, dense=False):
    from scipy.integrate import solve_ivp

    kw = {}
    if method in ("Radau", "BDF", "LSODA"):
        kw["jac"] = system.jac
    return solve_ivp(system.fun, (t0, t1), y0, method=method, rtol=rtol, atol=atol,
                     events=events, dense_output=dense, **kw)


def run_scipy(model, args, y0, P0, P1, tau_out, rtol, atol, method):
    """Integrate with ``solve_ivp`` over the transient [0, P0] and the record [P0, P1].

    Parameters
    ----------
    model : GearModel
    args : tuple
        ``model.args(f, T)``.
    y0 : (2n,) kernel state at tau = 0.
    P0, P1 : int
        Transient and end time [mesh cycles].
    tau_out : (k,) sample times in [P0, P1).
    rtol, atol : float
        scipy tolerances (atol in kernel units, metres and metres per mesh cycle).
    method : str
        A ``solve_ivp`` method (``"Radau"``, ``"LSODA"``, ``"BDF"``, ``"RK45"``, ...).

    Returns
    -------
    RawRun
        ``y_out`` (k, 2n) states at ``tau_out``; ``mode_out`` (k, nm) int64
        contact states there (from the deflections); ``events`` (event_tau,
        event_index, event_sign), the contact changes in [P0, P1],
        time-ordered; ``y_end``, ``mode_end`` the state at P1 (where the
        integration stopped if it failed); ``ok`` and ``message`` ("ok" or
        scipy's failure message); ``tau_reached`` where the integration ended
        (the samples after it are NaN with contact code CONTACT_UNKNOWN);
        ``counters`` the cost counters.
    """
    system = GearSystem(model, args)
    y = np.ascontiguousarray(y0, dtype=float)
    n2 = y.size
    k = np.asarray(tau_out).size
    steps = 0
    tau_out = np.asarray(tau_out, dtype=float)
    if P0 > 0:
        tr = _solve(method, system, 0.0, float(P0), y, rtol, atol)
        steps += tr.t.size - 1
        y = tr.y[:, -1].copy()
        if not tr.success:
            empty_ev = (np.empty(0), np.empty(0, np.int64), np.empty(0, np.int64))
            return RawRun(np.full((k, n2), np.nan), np.full((k, system.nm), CONTACT_UNKNOWN, np.int64),
                          empty_ev, y, system.mode(tr.t[-1], y), False, tr.message, float(tr.t[-1]),
                          _counters(system, steps, 0))
    events = _event_callables(system)
    rec = _solve(method, system, float(P0), float(P1), y, rtol, atol,
                 events=events or None, dense=True)
    steps += rec.t.size - 1
    y_end = rec.y[:, -1].copy()
    if rec.sol is not None and k > 0:
        inside = tau_out <= rec.t[-1]
        y_out = np.full((k, n2), np.nan)
        y_out[inside] = rec.sol(tau_out[inside]).T
    else:
        y_out = np.full((k, n2), np.nan)
    mode_out = np.full((k, system.nm), CONTACT_UNKNOWN, dtype=np.int64)
    for j in range(k):
        if np.all(np.isfinite(y_out[j])):
            mode_out[j] = system.mode(tau_out[j], y_out[j])
    ev_t, ev_i, ev_s = [], [], []
    if events:
        for ev, te, ye in zip(events, rec.t_events, rec.y_events):
            for t, yy in zip(te, ye):
                rate = system.event_rate(ev.event_index, t, yy)
                ev_t.append(float(t))
                ev_i.append(ev.event_index)
                ev_s.append(1 if rate > 0 else -1)
    order = np.argsort(np.asarray(ev_t), kind="stable")
    ev = (np.asarray(ev_t, dtype=float)[order], np.asarray(ev_i, dtype=np.int64)[order],
          np.asarray(ev_s, dtype=np.int64)[order])
    return RawRun(y_out, mode_out, ev, y_end, system.mode(rec.t[-1], y_end), bool(rec.success),
                  "ok" if rec.success else rec.message, float(rec.t[-1]),
                  _counters(system, steps, ev[0].size))


def _counters(system, steps, n_events) -> dict:
    return {"rhs_evaluations": int(system.nfev), "jacobian_evaluations": int(system.njev),
            "steps": int(steps), "events": int(n_events)}
