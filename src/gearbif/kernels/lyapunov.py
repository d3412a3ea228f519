"""Benettin / QR kernel for Lyapunov exponents (numba, no Python objects).

After an optional transient (state only), the state ``y`` and ``m`` tangent
vectors (the columns of ``Q``, orthonormal) are integrated together with
:func:`gearbif.kernels.rk.integrate` (the method of ``ctrl``, as a simulation)
over chunks of length ``chunk``:
``y' = f(t, y; mode)``, ``V' = J(t, y; mode) V``, with the same event location,
contact-mode switching and saltation matrices as a simulation (the system's
``rhs``/``jvp``/``events``/``event_grad``/``on_event`` dispatchers are passed
straight through). After every chunk the tangent vectors are re-orthonormalised,

.. math:: V(t_{c+1}) = Q_{c+1} R_{c+1}, \\qquad R_{jj} > 0,

(signs fixed so that the diagonal of R is positive) and the logarithms of the
stretching factors are accumulated,

.. math:: \\lambda_j \\approx \\frac{1}{t_c - t_s} \\sum_{s \\le k \\le c} \\log R^{(k)}_{jj}

(``t_s``: end of the ``n_discard`` frame-alignment chunks). ``log_r[c, j] =
log R^{(c)}_{jj}`` (per-chunk increments, for error estimates) and ``history[c, j]``
(the running estimate after chunk c) are written into preallocated arrays. With
m = n the sum of the increments is ``log |det Phi|``: the integral of tr J plus
the log-determinants of the saltation matrices (the trace identity).

:func:`benettin_qr` takes the integrator and the system's callables as arguments:
it is cached when they are function pointers
(:func:`gearbif.kernels.gear_integrate.benettin_qr_gear`), compiled per process
when they are dispatchers (:mod:`gearbif.kernels.caching`).
"""

import numpy as np

from .caching import cached_kernel
from .codes import C_NFEV, C_NJVP, STATUS_NONFINITE, STATUS_OK
from .stages import copy_into, copy_matrix


@cached_kernel
def benettin_qr(integrate, rhs, jvp, events, event_grad, on_event, args,
                t0, transient, y0, mode, Q, chunk, n_chunks, n_discard, ctrl, ev_direction,
                y_end, log_r, history, y_chunks, counters, pair):
    """Integrate state and tangent vectors over ``n_chunks`` chunks with QR re-orthonormalisation.

    Parameters
    ----------
    integrate : :func:`gearbif.kernels.rk.integrate`, as a dispatcher (compiled
        into this kernel) or as a function pointer for these arguments (called:
        the integrator compiled once serves flows and this kernel).
    rhs, jvp, events, event_grad, on_event, args :
        The system, as for :func:`gearbif.kernels.rk.integrate`.
    t0 : float, start time.
    transient : float >= 0, time integrated first without tangent vectors; chunk c
        then covers [t0 + transient + c chunk, t0 + transient + (c + 1) chunk].
    y0 : (n,) float64 start state (not modified).
    mode : (nmode,) int64 discrete state, updated in place (end mode on return).
    Q : (n, m) float64 orthonormal start tangent vectors; overwritten with the
        final orthonormal frame.
    chunk : float > 0, time between re-orthonormalisations.
    n_chunks : int, number of chunks.
    n_discard : int, the first n_discard chunks only align the frame with the
        Oseledets directions: their increments are recorded in ``log_r`` but the
        running average restarts after them (history row c >= n_discard averages
        chunks n_discard..c; before that it averages 0..c).
    ctrl : StepControl (:mod:`gearbif.kernels.codes`): method, tolerances of the
        state, step limit of the transient and of each chunk, divergence bound;
        ``ctrl.var_error`` includes the tangent vectors in the step-size control
        (more accurate contracting directions at a higher cost).
    ev_direction : (n_ev,) int64 event directions (0 any, +1 rising, -1 falling).
    y_end : (n,) output, state at the end.
    log_r : (n_chunks, m) output, log R_jj of every chunk.
    history : (n_chunks, m) output, running exponent estimates.
    y_chunks : (n_chunks, n) output, the state at the end of every chunk (for a
        forced system with chunk = one forcing period: the stroboscopic samples of
        the same trajectory); a (0, n) array records nothing.
    counters : (N_COUNTERS,) int64 cost counters (accumulated).
    pair : the Runge-Kutta pair, as for :func:`gearbif.kernels.rk.integrate`.

    Returns
    -------
    t_end : float, time reached.
    status : int, an ``rk.STATUS_*`` code (negative: failure).
    n_done : int, number of completed chunks (rows of log_r/history filled);
        -1 when the transient failed.
    """
    n = y0.shape[0]
    m = Q.shape[1]
    nmode = mode.shape[0]
    nev = ev_direction.shape[0]
    t_out = np.empty(0)
    y_out = np.empty((0, n))
    mode_out = np.empty((0, nmode), dtype=np.int64)
    ev_t = np.empty(0)
    ev_i = np.empty(0, dtype=np.int64)
    ev_s = np.empty(0, dtype=np.int64)
    no_term = np.zeros(nev, dtype=np.bool_)
    y = y0.copy()
    V = np.empty((n, m))
    copy_matrix(Q, V)
    V_transient = np.empty((n, 0))
    # chunk -1 is the transient (state only); one call site of the integrator, so that
    # the cached specialisations compile (or inline) it once
    first = -1 if transient > 0.0 else 0
    t = t0
    t_first = t0 + transient if transient > 0.0 else t0
    acc = np.zeros(m)
    t_start = t_first
    for c in range(first, n_chunks):
        if c < 0:
            t1 = t_first
            Vc = V_transient
        else:
            t1 = t_first + (c + 1) * chunk
            Vc = V
        t_end, y_new, status, _ = integrate(
            rhs, jvp, events, event_grad, on_event, args, t, t1, y, mode, Vc, ctrl,
            t_out, y_out, mode_out, ev_direction, no_term, ev_t, ev_i, ev_s, counters, pair)
        copy_into(y_new, y)
        if status < 0:
            copy_into(y, y_end)
            if c < 0:
                return t_end, status, -1
            copy_matrix(V, Q)
            return t_end, status, c
        t = t1
        if c < 0:
            continue
        if y_chunks.shape[0] > 0:
            copy_into(y, y_chunks[c])
        for i in range(n):
            for j in range(m):
                if not np.isfinite(V[i, j]):
                    copy_into(y, y_end)
                    return t, STATUS_NONFINITE, c
        Qn, R = np.linalg.qr(V)
        if c == n_discard and n_discard > 0:
            acc[:] = 0.0
            t_start = t_first + n_discard * chunk
        elapsed = t - t_start
        for j in range(m):
            d = R[j, j]
            if d < 0.0:
                d = -d
                for i in range(n):
                    Qn[i, j] = -Qn[i, j]
            if not (d > 0.0):
                # the tangent vectors became linearly dependent: no finite logarithm
                copy_into(y, y_end)
                copy_matrix(V, Q)
                return t, STATUS_NONFINITE, c
            lr = np.log(d)
            log_r[c, j] = lr
            acc[j] += lr
            history[c, j] = acc[j] / elapsed
        for i in range(n):
            for j in range(m):
                V[i, j] = Qn[i, j]
    copy_into(y, y_end)
    copy_matrix(V, Q)
    return t, STATUS_OK, n_chunks


@cached_kernel
def benettin_tangent(integrate, rhs, jvp, events, event_grad, on_event, args,
                     t0, z, mode, chunk, n_chunks, n_discard, ctrl, ev_direction,
                     log_r, history, y_chunks, counters, pair):
    """:func:`benettin_qr` for one tangent vector carried in the state, ``z = [y, v]``.

    The system is that of :mod:`gearbif.kernels.gear_tangent`: ``rhs`` gives
    ``[f(t, y), J(t, y) v]``, ``on_event`` applies the saltation matrix to v,
    and ``ctrl.atol`` covers y alone (the step is controlled on y, as in a
    plain flow; ``jvp`` is never called). After every chunk v is normalised,
    ``log_r[c, 0] = log |v|`` and ``history`` as in :func:`benettin_qr`
    (no transient: the caller integrates it as a plain flow). ``z`` (2n_y,)
    holds the start and, on return, the end state and the last unit tangent
    vector; ``y_chunks[c]`` the state after chunk c. Every evaluation of ``rhs``
    is also counted as a Jacobian product (``C_NJVP``).

    Returns ``(t_end, status, n_done)`` as :func:`benettin_qr`.
    """
    n = z.shape[0] // 2
    nmode = mode.shape[0]
    nev = ev_direction.shape[0]
    t_out = np.empty(0)
    z_out = np.empty((0, 2 * n))
    mode_out = np.empty((0, nmode), dtype=np.int64)
    ev_t = np.empty(0)
    ev_i = np.empty(0, dtype=np.int64)
    ev_s = np.empty(0, dtype=np.int64)
    no_term = np.zeros(nev, dtype=np.bool_)
    no_var = np.empty((2 * n, 0))
    t = t0
    acc = 0.0
    t_start = t0
    for c in range(n_chunks):
        t1 = t0 + (c + 1) * chunk
        fev = counters[C_NFEV]
        t_end, z_new, status, _ = integrate(
            rhs, jvp, events, event_grad, on_event, args, t, t1, z, mode, no_var, ctrl,
            t_out, z_out, mode_out, ev_direction, no_term, ev_t, ev_i, ev_s, counters, pair)
        counters[C_NJVP] += counters[C_NFEV] - fev
        copy_into(z_new, z)
        if status < 0:
            return t_end, status, c
        t = t1
        if y_chunks.shape[0] > 0:
            for i in range(n):
                y_chunks[c, i] = z[i]
        norm = 0.0
        for i in range(n, 2 * n):
            norm += z[i] * z[i]
        norm = np.sqrt(norm)
        if not (norm > 0.0 and np.isfinite(norm)):
            # a tangent vector that vanished or overflowed: no finite logarithm
            return t, STATUS_NONFINITE, c
        if c == n_discard and n_discard > 0:
            acc = 0.0
            t_start = t0 + n_discard * chunk
        lr = np.log(norm)
        log_r[c, 0] = lr
        acc += lr
        history[c, 0] = acc / (t - t_start)
        for i in range(n, 2 * n):
            z[i] /= norm
    return t, STATUS_OK, n_chunks
