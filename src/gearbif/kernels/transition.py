"""The gear state carried across a grid of the mesh period by transition matrices.

Inside one contact state the gear's vector field is affine in the state and
depends on time only through the mesh phase ``tau mod 1``
(:mod:`gearbif.kernels.gear_full`), so over the sub-interval
``[tau_j, tau_{j+1}]`` of a grid of G points per mesh period the exact flow is

.. math:: y(\\tau_{j+1}) = \\Phi_j\\, y(\\tau_j) + p_j ,

the same ``Phi_j`` (state-transition matrix) and ``p_j`` (response from rest)
in every period: one matrix-vector product per sub-interval, whatever the
stiffness of the bearing and ring modes inside it.
:func:`transition_run` takes such steps while every event function (the
contact changes, :func:`gearbif.kernels.gear_full._events_full`) keeps its
sign and the cubic Hermite screen of :func:`gearbif.kernels.events.dip_suspected`
excludes a dip through zero in between. Every other sub-interval (and one
with a sample inside, and the parts of the span off the grid) it integrates
with the integrator it is given (:func:`gearbif.kernels.rk.integrate` as a
function pointer, with located events), then walks on in the contact state
found there. It returns to its caller only to have a table entry computed
(:data:`RUN_NO_TABLE`, :data:`RUN_NEW_STATE`) or when done or failed.
"""

import numpy as np

from .caching import cached_kernel
from .codes import C_NSTEP, STATUS_DIVERGED, STATUS_EVENT_OVERFLOW, STATUS_OK, \
    STATUS_TERMINAL_EVENT, StepControl, internal
from .events import RATE_EPS, dip_suspected
from .gear_full import _events_full
from .stages import copy_into

#: transition_run's returns
RUN_DONE = 0           # reached tau1 (or failed: see the status)
RUN_NEW_STATE = 1      # the contact state has no table: add one (keys) and call again
RUN_NO_TABLE = 2       # entry (state, j mod G) is not built: build it and call again

#: events logged by one integrated sub-interval when the log is full (it ends the run)
_OVERFLOW_SLOT = 1


@cached_kernel(fastmath={"reassoc", "contract", "nsz"})
def _propagate(Phi_j, p_j, y, out):
    """out = Phi_j y + p_j (dense)."""
    n = y.shape[0]
    for i in range(n):
        s = p_j[i]
        for k in range(n):
            s += Phi_j[i, k] * y[k]
        out[i] = s


@cached_kernel
def event_values_and_rates(t, y, mode, args, eps, g, r, ytmp, gtmp):
    """g = the event functions at (t, y); r = their tau-derivatives along the flow.

    The gear's event functions depend on the coordinates and (through a
    transmission error) on tau only, and the first half of the field is the
    velocity half of the state, so the forward difference over ``eps`` along
    ``(dz/dtau, 0)`` is exact up to round-off.
    """
    G, par, work = args
    _events_full(t, y, mode, G, par, work, g)
    n = y.shape[0] // 2
    for k in range(n):
        ytmp[k] = y[k] + eps * y[n + k]
        ytmp[n + k] = y[n + k]
    _events_full(t + eps, ytmp, mode, G, par, work, gtmp)
    for i in range(g.shape[0]):
        r[i] = (gtmp[i] - g[i]) / eps


@internal
def _state_index(keys, n_keys, mode):
    """Row of ``mode`` among keys[:n_keys], -1 when absent."""
    for s in range(n_keys):
        same = True
        for k in range(mode.shape[0]):
            if keys[s, k] != mode[k]:
                same = False
                break
        if same:
            return s
    return -1


@internal
def _screened(g, g_new, r, r_new, h):
    """True when some event function changes sign over the sub-interval or may dip through zero."""
    for i in range(g.shape[0]):
        if (g[i] > 0.0) != (g_new[i] > 0.0) or g_new[i] == 0.0:
            return True
        if dip_suspected(g[i], g_new[i], r[i], r_new[i], h):
            return True
    return False


@cached_kernel
def transition_run(integrate, rhs, jvp, events, event_grad, on_event, args,
                   Phi, p, built, keys, n_keys, y, mode, tau, tau1, grid,
                   t_out, i_out, y_out, mode_out, y_bound,
                   ctrl, ev_direction, every_terminal, ev_t, ev_index, ev_sign, n_logged,
                   max_events, counters, steps0, stats, pair):
    """Advance (tau, y, mode) to tau1 on the tables, integrating where they cannot be used.

    Parameters
    ----------
    integrate, rhs, ..., on_event, args, pair : the integrator as a function
        pointer and the gear callables it takes (as
        :func:`gearbif.kernels.lyapunov.benettin_tangent`).
    Phi, p, built : (S, G, n2, n2), (S, G, n2), (S, G) tables of the contact
        states ``keys[:n_keys]`` (S, n_mesh); entry (s, j mod G) is used once
        ``built[s, j mod G]``.
    y, mode : state and contact state at ``tau``, advanced in place.
    tau, tau1 : the span (mesh cycles); grid: points per mesh period.
    t_out, y_out, mode_out : samples (sorted); i_out the first not yet filled.
    y_bound : largest |y_i| that is not a divergence.
    ctrl : the integrator's settings (its h0 is replaced by the last integrated
        sub-interval's mean step; max_steps bounds its steps since ``steps0``).
    ev_direction : the integrator's event directions; every_terminal: all events
        terminal (the setting once the log is full: the next event ends the run).
    ev_t, ev_index, ev_sign : the event log (capacity max_events, at least 1),
        filled up to n_logged; max_events 0 logs nothing.
    stats : (2,) int64, accumulated: grid steps, integrated sub-intervals.

    Returns
    -------
    tau, i_out, n_logged, reason, status, h_last
        ``reason`` a ``RUN_*`` code; ``status`` the integrator's (negative: the
        run failed at tau); ``h_last`` the last integrated sub-interval's mean
        step (the caller passes it back as ``ctrl.h0``).
    """
    n2 = y.shape[0]
    nev = 2 * mode.shape[0]
    h = 1.0 / grid
    eps = RATE_EPS * h
    ynew = np.empty(n2)
    ytmp = np.empty(n2)
    gtmp = np.empty(nev)
    g = np.empty(nev)
    r = np.empty(nev)
    g_new = np.empty(nev)
    r_new = np.empty(nev)
    no_v = np.empty((n2, 0))
    no_term = np.zeros(nev, dtype=np.bool_)
    n_out = t_out.shape[0]
    h_last = ctrl.h0
    j_end = int(np.floor(tau1 * grid + 1e-9))
    while True:
        j = int(np.ceil(tau * grid - 1e-9))
        on_grid = abs(tau * grid - j) <= 1e-9
        if not on_grid or j > j_end:
            # off the grid: to the next grid point (or to tau1 when it comes first)
            t_b = min(j * h, tau1) if j <= j_end else tau1
            last = t_b >= tau1 - 1e-12
        elif j == j_end:
            # samples at the last grid point, then what is left of the span
            while i_out < n_out and t_out[i_out] * grid <= j + 1e-9:
                copy_into(y, y_out[i_out])
                copy_into(mode, mode_out[i_out])
                i_out += 1
            if tau1 <= j * h + 1e-12:
                return tau1, i_out, n_logged, RUN_DONE, STATUS_OK, h_last
            t_b = tau1
            last = True
        else:
            s = _state_index(keys, n_keys, mode)
            if s < 0:
                return tau, i_out, n_logged, RUN_NEW_STATE, STATUS_OK, h_last
            event_values_and_rates(tau, y, mode, args, eps, g, r, ytmp, gtmp)
            stop = False
            while j < j_end:
                while i_out < n_out and t_out[i_out] * grid <= j + 1e-9:
                    copy_into(y, y_out[i_out])
                    copy_into(mode, mode_out[i_out])
                    i_out += 1
                if i_out < n_out and t_out[i_out] * grid < j + 1 - 1e-9:
                    break                       # a sample inside: integrate this one
                jj = j % grid
                if not built[s, jj]:
                    return j * h, i_out, n_logged, RUN_NO_TABLE, STATUS_OK, h_last
                _propagate(Phi[s, jj], p[s, jj], y, ynew)
                event_values_and_rates((j + 1) * h, ynew, mode, args, eps, g_new, r_new, ytmp,
                                       gtmp)
                if _screened(g, g_new, r, r_new, h):
                    break
                for k in range(n2):
                    if not (abs(ynew[k]) <= y_bound):
                        stop = True
                if stop:
                    return j * h, i_out, n_logged, RUN_DONE, STATUS_DIVERGED, h_last
                copy_into(ynew, y)
                copy_into(g_new, g)
                copy_into(r_new, r)
                j += 1
                stats[0] += 1
            tau = j * h
            if j >= j_end:
                continue                        # the last grid point's samples and the tail
            t_b = (j + 1) * h
            last = False
        # integrate [tau, t_b] with located events
        k1 = i_out
        if last:
            while k1 < n_out and t_out[k1] <= t_b + 1e-12:
                k1 += 1
        else:
            while k1 < n_out and t_out[k1] < t_b - 1e-9 * h:
                k1 += 1
        left = ctrl.max_steps - (counters[C_NSTEP] - steps0)
        run_ctrl = StepControl(ctrl.method, ctrl.rtol, ctrl.atol, h_last, ctrl.hmax,
                               max(left, 0), ctrl.y_bound, ctrl.var_error,
                               ctrl.continuous_field)
        full = 0 < max_events <= n_logged
        a = 0 if full else n_logged
        b = _OVERFLOW_SLOT if full else max_events
        before = counters[C_NSTEP]
        t_end, y_end, st, n_log = integrate(
            rhs, jvp, events, event_grad, on_event, args, tau, t_b, y, mode, no_v, run_ctrl,
            t_out[i_out:k1], y_out[i_out:k1], mode_out[i_out:k1], ev_direction,
            every_terminal if full else no_term,
            ev_t[a:b], ev_index[a:b], ev_sign[a:b], counters, pair)
        if full and st == STATUS_TERMINAL_EVENT:
            st = STATUS_EVENT_OVERFLOW
            n_log = 0
        stats[1] += 1
        h_last = (t_end - tau) / max(counters[C_NSTEP] - before, 1)
        n_logged += n_log
        copy_into(y_end, y)
        if st < 0:
            return t_end, i_out, n_logged, RUN_DONE, st, h_last
        i_out = k1
        tau = t_b
        if last:
            return tau1, i_out, n_logged, RUN_DONE, STATUS_OK, h_last
