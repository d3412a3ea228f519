"""Adaptive explicit Runge-Kutta integration with events, modes and variational equations.

One driver, :func:`integrate`, for both pairs of the package; the stepper and
its continuous extension are the only difference (``StepControl.method``:
Dormand-Prince 5(4), :mod:`gearbif.kernels.dp5`, or 8(5,3),
:mod:`gearbif.kernels.dop853`), given as the callables of ``pair``
(:mod:`gearbif.kernels.pairs`). Everything runs inside numba; no Python call
per step. The system is given as jitted callables (dispatchers, or function
pointers: :mod:`gearbif.kernels.caching`)

``rhs(t, y, mode, args, out)``
    the vector field f(t, y; mode) written into ``out``;
``jvp(t, y, mode, args, V, out)``
    the product J(t, y; mode) @ V of the Jacobian df/dy with a matrix V (n, m);
``events(t, y, mode, args, out)``
    the event (switching) functions h_i(t, y; mode);
``event_grad(i, t, y, mode, args, grad)``
    the gradient of h_i: ``grad[:n] = dh_i/dy``, ``grad[n] = dh_i/dt``;
``on_event(i, direction, t, y, mode, args)``
    changes the discrete ``mode`` (int array) when event i fires.

``mode`` is an integer array of discrete states (contact states of the meshes
for the gear model) held fixed within a step, so that every step integrates a
smooth vector field and keeps its order; it changes only at located events.
An event function that is exactly zero at the initial point counts as positive:
the initial mode must agree with that convention.

Events are located inside every accepted step, including crossing pairs that
start and end within one step and leave no sign change at its ends (see
:mod:`gearbif.kernels.events`): the first crossing ends the step, which is
redone exactly to it; every event whose root lies there (within tolerance)
fires at once (simultaneous crossings are the rule for in-phase planets).

Variational equations V' = J V (monodromy matrix, Lyapunov vectors) are carried
along when ``V`` has m > 0 columns, with the saltation matrix applied at every
event where the vector field jumps (unless ``ctrl.continuous_field`` says that
it never does).

Only the first ``len(ctrl.atol)`` entries of the state are under step-size
control and the divergence check; entries beyond them are carried along on the
same steps (a tangent vector appended to the state, whose ``rhs`` computes
f and J v together: :mod:`gearbif.kernels.gear_tangent`). With ``atol`` as long
as the state, as every caller but that one passes it, all entries are.

Step-size control (Hairer, Norsett & Wanner, *Solving ODEs I*, II.4): a PI
controller ``0.9 err^(-0.7/q) err_old^(0.4/q)`` with q the order of the pair
(q = 5, factors clipped to [0.2, 10]; q = 8, to [1/3, 6] as dop853.f), and
``max(fac_min, 0.9 err^(-1/q))`` after a rejection. The state has diverged
when it leaves ``|y_i| <= StepControl.y_bound`` or stops being finite: the
call then ends with ``STATUS_DIVERGED`` at the last state within the bound.
"""

import numpy as np
from numba import njit

from . import dop853, pairs
from .caching import cached_kernel
from .codes import (C_NDIP, C_NEVAL_EVENTS, C_NEVENT, C_NFEV, C_NGRAZE, C_NJVP, C_NREJECT,
                    C_NSTEP, METHOD_CODES, METHOD_DOP853, METHOD_DP5, N_COUNTERS,
                    STATUS_DIVERGED, STATUS_EVENT_OVERFLOW, STATUS_MAX_STEPS, STATUS_NONFINITE,
                    STATUS_OK, STATUS_STEP_TOO_SMALL, STATUS_TERMINAL_EVENT, StepControl,
                    step_control)
from .events import (RATE_EPS, apply_saltation, cubic_min, dip_suspected, event_rates,
                     event_tolerance, first_root, interior_minimum, locate_root, return_root)
from .stages import copy_into, copy_matrix, dense_eval

__all__ = ["integrate", "StepControl", "step_control", "N_COUNTERS", "METHOD_CODES",
           "METHOD_DP5", "METHOD_DOP853", "STATUS_OK", "STATUS_TERMINAL_EVENT",
           "STATUS_MAX_STEPS", "STATUS_STEP_TOO_SMALL", "STATUS_EVENT_OVERFLOW",
           "STATUS_NONFINITE", "STATUS_DIVERGED", "C_NFEV", "C_NJVP", "C_NSTEP", "C_NREJECT",
           "C_NEVENT", "C_NEVAL_EVENTS", "C_NDIP", "C_NGRAZE"]

MAX_STAGES = dop853.N_STAGES_EXTENDED
MAX_DENSE_ROWS = dop853.DENSE_ROWS


@njit(cache=True)
def _escaped(y, bound, n):
    """True when one of the first n entries is not finite or exceeds the bound in magnitude."""
    for i in range(n):
        a = abs(y[i])
        if not (a <= bound):
            return True
    return False


@cached_kernel
def integrate(rhs, jvp, events, event_grad, on_event, args, t0, t1, y0, mode, V, ctrl,
              t_out, y_out, mode_out, ev_direction, ev_terminal, ev_t, ev_index, ev_sign,
              counters, pair):
    """Integrate from t0 to t1 (t1 > t0) with events, output samples and modes.

    Parameters
    ----------
    rhs, jvp, events, event_grad, on_event, args :
        The system (module docstring).
    y0 : (n,) float64 initial state (not modified).
    mode : (nmode,) int64 discrete state; updated in place.
    V : (n, m) float64 variational matrix, propagated in place (m may be 0).
    ctrl : StepControl
        Method, tolerances, step limits, divergence bound (:mod:`gearbif.kernels.codes`).
    t_out : (k,) sorted sample times in [t0, t1]; y_out (k, n), mode_out (k, nmode)
        filled by dense output up to the time reached.
    ev_direction : (n_ev,) int64, 0 any, +1 rising, -1 falling crossings count.
    ev_terminal : (n_ev,) bool; integration stops at a terminal event.
    ev_t, ev_index, ev_sign : preallocated event log (time, event, +-1 direction);
        capacity 0 logs nothing (no overflow status).
    counters : (N_COUNTERS,) int64 cost counters (accumulated).
    pair : ``(step, error_norm, dense_coeffs)`` of the Runge-Kutta pair ``ctrl.method``
        (:mod:`gearbif.kernels.pairs`): :data:`gearbif.kernels.pairs.BOTH` (the choice
        made at run time) or one pair's functions, e.g. as function pointers.

    Returns
    -------
    t_end, y_end (n,), status (int), n_events_logged (int)
        Samples with ``t_out <= t_end`` are filled.
    """
    step, error_norm, dense_coeffs = pair
    method = ctrl.method
    rtol = ctrl.rtol
    atol = ctrl.atol
    y_bound = ctrl.y_bound
    n = y0.shape[0]
    n_ctl = ctrl.atol.shape[0]      # the leading entries under step-size control
    m = V.shape[1]
    with_var = m > 0
    with_var_error = with_var and ctrl.var_error
    nev = ev_direction.shape[0]
    fsal, rows, order, fac_min, fac_max = pairs.constants(method)
    alpha = 0.7 / order
    beta = 0.4 / order
    y = y0.copy()
    K = np.empty((MAX_STAGES, n))
    KV = np.empty((fsal + 1, n, m))
    ytmp = np.empty(n)
    ynew = np.empty(n)
    Vtmp = np.empty((n, m))
    Vnew = np.empty((n, m))
    F = np.empty((MAX_DENSE_ROWS, n))
    g_old = np.empty(nev)
    g_new = np.empty(nev)
    gtmp = np.empty(nev)
    r_old = np.empty(nev)
    r_new = np.empty(nev)
    theta_ev = np.empty(nev)
    theta_graze = np.empty(nev)
    sign_ev = np.zeros(nev, dtype=np.int64)
    dip_ev = np.zeros(nev, dtype=np.bool_)
    fire = np.zeros(nev, dtype=np.bool_)
    grazed = np.zeros(nev, dtype=np.bool_)    # a dip judged grazing: not searched again
    fired_last = np.zeros(nev, dtype=np.bool_)  # fired at the start of the current step
    immediate = np.zeros(nev, dtype=np.bool_)   # returns at once: the firing was within tolerance
    fm = np.empty(n)
    fp = np.empty(n)
    grad = np.empty(n + 1)
    mode_old = mode.copy()
    n_out = t_out.shape[0]
    i_out = 0
    while i_out < n_out and t_out[i_out] < t0:
        i_out += 1
    n_log = 0
    max_log = ev_t.shape[0]
    status = STATUS_OK
    t = t0
    if _escaped(y, y_bound, n_ctl):
        return t, y, STATUS_DIVERGED, 0

    rhs(t, y, mode, args, K[0])
    counters[C_NFEV] += 1
    if with_var:
        jvp(t, y, mode, args, V, KV[0])
        counters[C_NJVP] += 1
    if nev > 0:
        events(t, y, mode, args, g_old)
        counters[C_NEVAL_EVENTS] += 1
        for i in range(nev):
            if g_old[i] == 0.0:
                g_old[i] = 1e-300
    while i_out < n_out and t_out[i_out] <= t0:
        copy_into(y, y_out[i_out])
        copy_into(mode, mode_out[i_out])
        i_out += 1

    span = t1 - t0
    hmax = ctrl.hmax if ctrl.hmax > 0.0 else span
    h = ctrl.h0
    if h <= 0.0:
        # automatic initial step (Hairer II.4)
        d0 = 0.0
        d1 = 0.0
        for i in range(n_ctl):
            sc = atol[i] + rtol * abs(y[i])
            d0 += (y[i] / sc) ** 2
            d1 += (K[0, i] / sc) ** 2
        d0 = np.sqrt(d0 / n_ctl)
        d1 = np.sqrt(d1 / n_ctl)
        if d0 < 1e-5 or d1 < 1e-5 or not np.isfinite(d1):
            h = 1e-6 * span
        else:
            h = 0.01 * d0 / d1
        h = min(h, hmax, span)
    err_old = 1e-4
    rejected_last = False
    eps_t = 1e-14 * max(abs(t0), abs(t1), 1.0)
    ttol = 1e-12 * max(abs(t1), 1.0)
    nsteps = 0
    if nev > 0:
        event_rates(events, args, mode, t, y, K[0], RATE_EPS * h, ytmp, g_old, gtmp, r_old,
                    counters)

    while t < t1 - eps_t:
        if nsteps >= ctrl.max_steps:
            status = STATUS_MAX_STEPS
            break
        if h < eps_t * 10.0:
            status = STATUS_STEP_TOO_SMALL
            break
        last = False
        if t + h >= t1 - eps_t:
            h = t1 - t
            last = True
        step(method, rhs, jvp, args, t, y, mode, h, K, V, KV, with_var, ytmp, ynew, Vtmp,
              Vnew, counters)
        err = error_norm(method, h, y, ynew, K, V, Vnew, KV, with_var_error, rtol, atol)
        if not np.isfinite(err):
            # non-finite stages: shrink hard, give up if hopeless
            h *= 0.1
            counters[C_NREJECT] += 1
            rejected_last = True
            if h < eps_t * 10.0:
                status = STATUS_NONFINITE
                break
            continue
        if err > 1.0:
            h *= max(fac_min, 0.9 * err ** (-1.0 / order))
            counters[C_NREJECT] += 1
            rejected_last = True
            continue
        if _escaped(ynew, y_bound, n_ctl):
            status = STATUS_DIVERGED
            break
        nsteps += 1
        counters[C_NSTEP] += 1
        # accepted: look for events in (t, t + h]
        fired = -1
        have_dense = False
        theta_min = 2.0
        if nev > 0:
            events(t + h, ynew, mode, args, g_new)
            counters[C_NEVAL_EVENTS] += 1
            event_rates(events, args, mode, t + h, ynew, K[fsal], RATE_EPS * h, ytmp, g_new,
                        gtmp, r_new, counters)
            for i in range(nev):
                theta_ev[i] = 2.0
                theta_graze[i] = 2.0
                dip_ev[i] = False
                immediate[i] = False
                if (g_old[i] > 0.0) != (g_new[i] > 0.0):
                    grazed[i] = False
                    rising = g_new[i] > g_old[i]
                    d = ev_direction[i]
                    if d != 0 and ((d > 0) != rising):
                        continue
                    if not have_dense:
                        dense_coeffs(method, rhs, args, mode, t, y, ynew, h, K, ytmp, F, counters)
                        have_dense = True
                    if fired_last[i]:
                        # back across right after firing: the return crossing, located beyond
                        # the deepest point on the fired side (not at a round-off root at 0)
                        theta_ev[i] = return_root(events, args, mode, F, rows, t, h, i, g_old[i],
                                                  g_new[i], r_old[i], r_new[i], ytmp, gtmp, ttol,
                                                  counters)
                        immediate[i] = theta_ev[i] == 0.0
                    else:
                        theta_ev[i] = first_root(events, args, mode, F, rows, t, h, i, g_old[i],
                                                 g_new[i], ytmp, gtmp, ttol, counters)
                    sign_ev[i] = 1 if rising else -1
                elif grazed[i] and (g_new[i] > 0.0) == (r_new[i] > 0.0):
                    grazed[i] = False          # moving away from zero again: the graze is over
                elif not grazed[i] and dip_suspected(g_old[i], g_new[i], r_old[i], r_new[i], h):
                    if not have_dense:
                        dense_coeffs(method, rhs, args, mode, t, y, ynew, h, K, ytmp, F, counters)
                        have_dense = True
                    sgn = 1.0 if g_old[i] > 0.0 else -1.0
                    guess, _ = cubic_min(sgn * g_old[i], sgn * g_new[i], sgn * r_old[i] * h,
                                         sgn * r_new[i] * h)
                    th_lo, v_lo = interior_minimum(events, args, mode, F, rows, t, h, i, sgn,
                                                   g_old[i], g_new[i], guess, ytmp, gtmp,
                                                   counters)
                    if th_lo < 0.0:
                        continue
                    if v_lo < 0.0:
                        # a crossing pair: fire its first crossing admitted by the direction
                        first = -1 if sgn > 0.0 else 1
                        d = ev_direction[i]
                        if d == 0 or d == first:
                            theta_ev[i] = locate_root(events, args, mode, F, rows, t, h, i, 0.0,
                                                      th_lo, g_old[i], sgn * v_lo, ytmp, gtmp,
                                                      ttol, counters)
                            sign_ev[i] = first
                        else:
                            theta_ev[i] = locate_root(events, args, mode, F, rows, t, h, i,
                                                      th_lo, 1.0, sgn * v_lo, g_new[i], ytmp,
                                                      gtmp, ttol, counters)
                            sign_ev[i] = -first
                        dip_ev[i] = True
                    else:
                        dense_eval(F, rows, th_lo, ytmp)
                        tol = event_tolerance(event_grad, args, mode, i, t + th_lo * h, ytmp,
                                              rtol, atol, grad)
                        if v_lo <= tol:
                            theta_graze[i] = th_lo
                if theta_ev[i] < theta_min:
                    theta_min = theta_ev[i]
                    fired = i
            for i in range(nev):
                if theta_graze[i] < theta_min:
                    counters[C_NGRAZE] += 1
            if fired >= 0:
                # redo the step exactly to the first event
                h_ev = max(theta_min * h, eps_t)
                step(method, rhs, jvp, args, t, y, mode, h_ev, K, V, KV, with_var, ytmp, ynew,
                      Vtmp, Vnew, counters)
                have_dense = False
                h_taken = h_ev
            else:
                h_taken = h
        else:
            h_taken = h
        t_new = t + h_taken
        if last and fired < 0:
            t_new = t1
        # dense output samples in (t, t_new]
        if i_out < n_out and t_out[i_out] <= t_new:
            if not have_dense:
                dense_coeffs(method, rhs, args, mode, t, y, ynew, h_taken, K, ytmp, F, counters)
            while i_out < n_out and t_out[i_out] <= t_new:
                th = min((t_out[i_out] - t) / h_taken, 1.0)
                dense_eval(F, rows, th, ytmp)
                copy_into(ytmp, y_out[i_out])
                copy_into(mode, mode_out[i_out])
                i_out += 1
        # advance
        t = t_new
        copy_into(ynew, y)
        copy_into(K[fsal], K[0])
        if with_var:
            copy_matrix(Vnew, V)
            copy_matrix(KV[fsal], KV[0])
        if nev > 0:
            if fired >= 0:
                events(t, y, mode, args, g_new)
                counters[C_NEVAL_EVENTS] += 1
                t_simul = theta_min * h + 4.0 * ttol
                for i in range(nev):
                    fire[i] = theta_ev[i] * h <= t_simul
                # events whose root lies in this step and whose value here is within the
                # state tolerance of zero fire as well (symmetric meshes cross together up
                # to round-off, which can exceed the time tolerance at a tangential crossing)
                for i in range(nev):
                    if not fire[i] and theta_ev[i] <= 1.0:
                        tol = event_tolerance(event_grad, args, mode, i, t, y, rtol, atol, grad)
                        fire[i] = abs(g_new[i]) <= tol
                terminal = False
                for i in range(nev):
                    if not fire[i]:
                        if (g_old[i] > 0.0) != (g_new[i] > 0.0):
                            # crossed without being located (round-off): keep the sign consistent
                            g_new[i] = g_old[i]
                        continue
                    rising = sign_ev[i] > 0
                    if immediate[i]:
                        grazed[i] = True           # fired and back within tolerance: a graze
                        counters[C_NGRAZE] += 1
                    if with_var:
                        copy_into(mode, mode_old)
                    on_event(i, 1 if rising else -1, t, y, mode, args)
                    g_new[i] = 1e-300 + abs(g_new[i]) if rising else -1e-300 - abs(g_new[i])
                    if n_log < max_log:
                        ev_t[n_log] = t
                        ev_index[n_log] = i
                        ev_sign[n_log] = 1 if rising else -1
                        n_log += 1
                    elif max_log > 0:
                        status = STATUS_EVENT_OVERFLOW
                    counters[C_NEVENT] += 1
                    if dip_ev[i]:
                        counters[C_NDIP] += 1
                    if ev_terminal[i]:
                        terminal = True
                    if with_var and not ctrl.continuous_field:
                        changed = False
                        for q in range(mode.shape[0]):
                            if mode[q] != mode_old[q]:
                                changed = True
                        if changed:
                            apply_saltation(rhs, event_grad, args, i, t, y, mode_old, mode, V,
                                            fm, fp, grad, Vtmp)
                # the vector field may have changed: fresh f (FSAL broken)
                rhs(t, y, mode, args, K[0])
                counters[C_NFEV] += 1
                if with_var:
                    jvp(t, y, mode, args, V, KV[0])
                    counters[C_NJVP] += 1
                copy_into(g_new, g_old)
                copy_into(fire, fired_last)
                event_rates(events, args, mode, t, y, K[0], RATE_EPS * h_taken, ytmp, g_old,
                            gtmp, r_old, counters)
                if status == STATUS_EVENT_OVERFLOW:
                    break
                if terminal:
                    status = STATUS_TERMINAL_EVENT
                    break
            else:
                copy_into(g_new, g_old)
                copy_into(r_new, r_old)
                fired_last[:] = False
        # step-size update (PI controller)
        errc = max(err, 1e-10)
        fac = min(fac_max, max(fac_min, 0.9 * errc ** (-alpha) * err_old ** beta))
        if rejected_last:
            fac = min(fac, 1.0)
        err_old = errc
        rejected_last = False
        if fired < 0:
            h = min(h * fac, hmax)
        else:
            h = min(max(h, h_taken) * min(fac, 1.0), hmax)
    # any remaining samples at t1 (round-off)
    while status >= 0 and i_out < n_out and t_out[i_out] <= t1 + eps_t:
        copy_into(y, y_out[i_out])
        copy_into(mode, mode_out[i_out])
        i_out += 1
    return t, y, status, n_log
