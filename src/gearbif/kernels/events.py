"""Event location inside one step: sign changes, crossing pairs, grazing, saltation.

An event function :math:`h_i(t, y)` can reach zero inside an accepted step in
two ways:

* it changes sign between the ends of the step: the first root on the dense
  output is located (the step is sampled at :data:`N_SAMPLES` points so that
  an earlier root than the one a bracketing solver would find is not missed);
* it comes back to the side it started on but *dips* through zero in between
  (a brief contact loss inside one step). The ends of the step carry the values
  and the time derivatives :math:`\\dot h = \\nabla h \\cdot f + \\partial_t h`, so
  the cubic Hermite interpolant of h over the step costs nothing more. Where its
  interior minimum comes within the step's own variation of zero (a margin
  far above the interpolation error of a resolved step), the dense output is
  searched for the minimum: below zero it is a *crossing pair*, whose first
  crossing (or the first admitted by the event's direction) fires and ends the
  step; at or above zero but within the state tolerance projected on
  :math:`\\nabla h` it is *grazing within tolerance*, counted (``C_NGRAZE``) and
  not an event.

Time derivatives of the event functions come from one extra evaluation of all
of them along the vector field, :math:`\\dot h \\approx [h(t + \\epsilon, y +
\\epsilon f) - h(t, y)] / \\epsilon` with :math:`\\epsilon = 10^{-3}` of the step
(exact up to round-off for event functions linear in t and y, as the gear's;
the screen needs only a rough slope).

At an event where the vector field jumps, variational matrices are mapped by the
saltation matrix

.. math:: S = I + \\frac{(f^+ - f^-)\\, \\nabla h^T}{\\nabla h \\cdot f^- + \\partial_t h}.
"""

import numpy as np
from numba import njit

from .codes import C_NEVAL_EVENTS, internal
from .stages import dense_eval

N_SAMPLES = 8          # dense-output samples per step when a root or a minimum is searched
RATE_EPS = 1e-3        # finite-difference step of the event rates, in units of the step
_GOLD = 0.3819660112501051


@internal
def event_rates(events, args, mode, t, y, f, dt, ytmp, g, gtmp, rates, counters):
    """rates[i] = dh_i/dt at (t, y) along f, by a forward difference over dt (all events at once)."""
    n = y.shape[0]
    for k in range(n):
        ytmp[k] = y[k] + dt * f[k]
    events(t + dt, ytmp, mode, args, gtmp)
    counters[C_NEVAL_EVENTS] += 1
    for i in range(g.shape[0]):
        rates[i] = (gtmp[i] - g[i]) / dt


@njit(cache=True)
def cubic_min(a, c, da, dc):
    """Smallest interior local minimum of the cubic Hermite H(0)=a, H(1)=c, H'(0)=da, H'(1)=dc.

    Returns (theta, value), theta = -1.0 when H has no interior local minimum.
    """
    B = 3.0 * (c - a) - 2.0 * da - dc
    C = 2.0 * (a - c) + da + dc
    # H'(theta) = da + 2 B theta + 3 C theta^2, H'' = 2 B + 6 C theta
    best_t = -1.0
    best_v = np.inf
    qa = 3.0 * C
    qb = 2.0 * B
    qc = da
    if qa == 0.0:
        if qb != 0.0:
            r = -qc / qb
            if 0.0 < r < 1.0 and qb > 0.0:
                best_t = r
    else:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            sq = np.sqrt(disc)
            for r in ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)):
                if 0.0 < r < 1.0 and 2.0 * B + 6.0 * C * r > 0.0:
                    v = a + r * (da + r * (B + r * C))
                    if v < best_v:
                        best_t, best_v = r, v
    if best_t >= 0.0 and best_v == np.inf:
        best_v = a + best_t * (da + best_t * (B + best_t * C))
    return best_t, best_v


@njit(cache=True)
def dip_suspected(g0, g1, r0, r1, h):
    """True when event function values g0, g1 (same sign) and rates r0, r1 over a step h allow a dip.

    In units where the start value is positive, the cubic Hermite interpolant
    has an interior local minimum no higher than the step's variation
    ``|h r0| + |h r1| + |g1 - g0|``.
    """
    s = 1.0 if g0 > 0.0 else -1.0
    a = s * g0
    c = s * g1
    da = s * r0 * h
    dc = s * r1 * h
    variation = abs(da) + abs(dc) + abs(c - a)
    # H >= min(a, c) - 4/27 (|da| + |dc|) on [0, 1] (the Hermite basis): far from zero
    # against the variation, the interior minimum cannot reach it (the common case)
    if min(a, c) > 2.0 * variation:
        return False
    th, v = cubic_min(a, c, da, dc)
    if th < 0.0:
        return False
    return v <= variation


@internal
def _event_at(events, args, mode, F, rows, t, h, theta, i, ytmp, gtmp, counters):
    dense_eval(F, rows, theta, ytmp)
    events(t + theta * h, ytmp, mode, args, gtmp)
    counters[C_NEVAL_EVENTS] += 1
    return gtmp[i]


@internal
def locate_root(events, args, mode, F, rows, t, h, i, a, b, fa, fb, ytmp, gtmp, ttol, counters):
    """Root of event i on the dense output in the bracket theta in [a, b] (fa fb < 0).

    Illinois (modified regula falsi) steps, with a bisection whenever two steps in
    a row failed to halve the bracket (a bracket end at a zero of the function,
    e.g. just after an event, makes regula falsi crawl). Returns the end of the
    final bracket on the side of b (the root is passed there).
    """
    side = 0
    width = b - a
    stall = 0
    for _ in range(200):
        if (b - a) * h <= ttol:
            break
        c = 0.5 * (a + b)
        if stall < 2:
            s = (a * fb - b * fa) / (fb - fa)
            if a < s < b:
                c = s
        else:
            stall = 0
        fc = _event_at(events, args, mode, F, rows, t, h, c, i, ytmp, gtmp, counters)
        if fc == 0.0:
            return c
        if (fc > 0.0) == (fb > 0.0):
            b, fb = c, fc
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a, fa = c, fc
            if side == -1:
                fb *= 0.5
            side = -1
        if b - a > 0.5 * width:
            stall += 1
        else:
            stall = 0
        width = b - a
    return b


@internal
def first_root(events, args, mode, F, rows, t, h, i, g_lo, g_hi, ytmp, gtmp, ttol, counters):
    """First root in (0, 1] of event i that changes sign over the step (g_lo g_hi < 0).

    The dense output is sampled at ``N_SAMPLES`` points; the first sampled
    bracket with a sign change is refined by :func:`locate_root`.
    """
    a = 0.0
    fa = g_lo
    for j in range(1, N_SAMPLES):
        th = j / N_SAMPLES
        fj = _event_at(events, args, mode, F, rows, t, h, th, i, ytmp, gtmp, counters)
        if (fj > 0.0) != (fa > 0.0):
            return locate_root(events, args, mode, F, rows, t, h, i, a, th, fa, fj,
                               ytmp, gtmp, ttol, counters)
        a, fa = th, fj
    return locate_root(events, args, mode, F, rows, t, h, i, a, 1.0, fa, g_hi,
                       ytmp, gtmp, ttol, counters)


@internal
def interior_minimum(events, args, mode, F, rows, t, h, i, sgn, g_lo, g_hi, theta_guess,
                     ytmp, gtmp, counters):
    """Interior minimum of sgn * h_i over the step on the dense output.

    Samples at ``N_SAMPLES`` points and at ``theta_guess`` (the Hermite
    estimate), then golden-section search in the bracket around the smallest
    sample. Returns (theta, sgn * h_i(theta)); theta = -1.0 when the minimum
    lies at an end of the step (no interior minimum).
    """
    ts = np.empty(N_SAMPLES + 2)
    vs = np.empty(N_SAMPLES + 2)
    ts[0] = 0.0
    vs[0] = sgn * g_lo
    k = 1
    inserted = not (0.0 < theta_guess < 1.0)
    for j in range(1, N_SAMPLES):
        th = j / N_SAMPLES
        if not inserted and theta_guess < th:
            ts[k] = theta_guess
            vs[k] = sgn * _event_at(events, args, mode, F, rows, t, h, theta_guess, i,
                                    ytmp, gtmp, counters)
            k += 1
            inserted = True
        ts[k] = th
        vs[k] = sgn * _event_at(events, args, mode, F, rows, t, h, th, i, ytmp, gtmp, counters)
        k += 1
    if not inserted:
        ts[k] = theta_guess
        vs[k] = sgn * _event_at(events, args, mode, F, rows, t, h, theta_guess, i,
                                ytmp, gtmp, counters)
        k += 1
    ts[k] = 1.0
    vs[k] = sgn * g_hi
    k += 1
    jmin = 0
    for j in range(1, k):
        if vs[j] < vs[jmin]:
            jmin = j
    if jmin == 0 or jmin == k - 1:
        return -1.0, vs[jmin]
    lo = ts[jmin - 1]
    hi = ts[jmin + 1]
    # golden-section search for the minimum in [lo, hi] (unimodal there)
    x1 = lo + _GOLD * (hi - lo)
    x2 = hi - _GOLD * (hi - lo)
    f1 = sgn * _event_at(events, args, mode, F, rows, t, h, x1, i, ytmp, gtmp, counters)
    f2 = sgn * _event_at(events, args, mode, F, rows, t, h, x2, i, ytmp, gtmp, counters)
    for _ in range(40):
        if hi - lo < 1e-9:
            break
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = lo + _GOLD * (hi - lo)
            f1 = sgn * _event_at(events, args, mode, F, rows, t, h, x1, i, ytmp, gtmp, counters)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = hi - _GOLD * (hi - lo)
            f2 = sgn * _event_at(events, args, mode, F, rows, t, h, x2, i, ytmp, gtmp, counters)
    tb, vb = (x1, f1) if f1 < f2 else (x2, f2)
    if vs[jmin] < vb:
        tb, vb = ts[jmin], vs[jmin]
    return tb, vb


@internal
def return_root(events, args, mode, F, rows, t, h, i, g_lo, g_hi, r_lo, r_hi, ytmp, gtmp, ttol,
                counters):
    """Root of the return crossing of an event that fired at the start of the step.

    ``g_lo`` carries the side the event fired to (its sign), ``g_hi`` the value
    at the end, back on the other side; ``r_lo``, ``r_hi`` the rates at the ends.
    The dense output is searched for the deepest point on the fired side, from
    the cubic Hermite estimate and samples: from there to the end lies the
    return crossing. When the trajectory never really left zero towards the
    fired side (the firing was within round-off or the local error of the
    root), the return is immediate: returns 0.0.
    """
    post = 1.0 if g_lo > 0.0 else -1.0
    guess, _ = cubic_min(-post * g_lo, -post * g_hi, -post * r_lo * h, -post * r_hi * h)
    th, v = interior_minimum(events, args, mode, F, rows, t, h, i, -post, g_lo, g_hi, guess,
                             ytmp, gtmp, counters)
    if th < 0.0 or v >= 0.0:
        return 0.0
    return locate_root(events, args, mode, F, rows, t, h, i, th, 1.0, -v * post, g_hi, ytmp, gtmp,
                       ttol, counters)


@internal
def event_tolerance(event_grad, args, mode, i, t, y, rtol, atol, grad):
    """Uncertainty of h_i implied by the state tolerances: sum_k |dh_i/dy_k| (atol_k + rtol |y_k|).

    Over the entries under step-size control (the first ``len(atol)``).
    """
    n = atol.shape[0]
    event_grad(i, t, y, mode, args, grad)
    tol = 0.0
    for k in range(n):
        tol += abs(grad[k]) * (atol[k] + rtol * abs(y[k]))
    return tol


@internal
def field_jumps(fm, fp):
    """True when the vector field differs across an event (fm before, fp after it)."""
    for k in range(fm.shape[0]):
        if fp[k] != fm[k]:
            return True
    return False


@internal
def saltation_update(fm, fp, grad, V, Vtmp):
    """V <- S V with the saltation matrix of an event where the field jumps from fm to fp.

    .. math:: S = I + \\frac{(f^+ - f^-)\\, \\nabla_y h^T}{\\partial_t h + \\nabla_y h \\cdot f^-},

    ``grad = [dh/dy, dh/dt]`` of the event function; no-op when the denominator
    is zero (a tangential crossing).
    """
    n = fm.shape[0]
    den = grad[n]
    for k in range(n):
        den += grad[k] * fm[k]
    if den == 0.0:
        return
    m = V.shape[1]
    for j in range(m):
        s = 0.0
        for k in range(n):
            s += grad[k] * V[k, j]
        s /= den
        for k in range(n):
            Vtmp[k, j] = V[k, j] + (fp[k] - fm[k]) * s
    for k in range(n):
        for j in range(m):
            V[k, j] = Vtmp[k, j]


@internal
def apply_saltation(rhs, event_grad, args, i, t, y, mode_old, mode_new, V, fm, fp, grad, Vtmp):
    """V <- S V with the saltation matrix of event i (:func:`saltation_update`); no-op for a continuous field."""
    rhs(t, y, mode_old, args, fm)
    rhs(t, y, mode_new, args, fp)
    if not field_jumps(fm, fp):
        return
    event_grad(i, t, y, mode_new, args, grad)
    saltation_update(fm, fp, grad, V, Vtmp)
