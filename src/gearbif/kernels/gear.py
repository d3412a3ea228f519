"""Numba kernels of the planetary gear vector field (flat arrays, no Python objects).

The model arrives as a :data:`GearArrays` named tuple prepared once by
:func:`gearbif.model.gear_model.build_model`; ``args = (G, par, work)`` with
``par = [mesh frequency f_m (Hz), sun torque T (N m)]`` and ``work`` a scratch
buffer of at least ``2 * max(H, He)`` floats owned by the caller (so that the
kernels allocate nothing; one buffer per thread); :func:`gear_jvp` on m columns
also uses ``work[2 max(H, He):]`` when it holds m more floats.

Time is in mesh cycles, tau = f_m t, so the mesh period is 1. The state is
``y = [z, z']`` with ``z = q - q_ref`` (free coordinates, metres, rotations as
arc lengths u = r theta) and ``z' = dz/dtau``. The equations of motion

.. math::
    M \\ddot q + C \\dot q + K_b q + \\sum_m k_m(t)\\, g_m(\\Delta_m - e_m(t))\\, w_m
        + \\sum_{m \\in S} c_m (w_m^T \\dot q)\\, w_m = f(T)

become ``z'' = M^{-1} [f0 + (T - T_ref) f_T - K_b z - f_m C z' - F_mesh] / f_m^2`` with
``Delta_m = Delta_ref,m + w_m^T z``. ``g_m`` is the dead zone of half-width b_m
selected by the contact state ``mode[m]``: +1 drive-side contact
(g = D - b), 0 separated (g = 0), -1 back-side contact (g = D + b). Meshes with
b = 0 are linear (g = D) and raise no events. Each mesh touches at most six
coordinates: ``idx[m, :6]`` with weights ``w[m, :6] = dDelta_m/dq`` (0 for unused).

Events: ``h_{2m} = D_m - b_m`` (contact loss / drive contact) and
``h_{2m+1} = D_m + b_m`` (back-side contact), D_m = Delta_m - e_m(tau).
"""

import numpy as np
from numba import njit

from .arrays import GearArrays  # noqa: F401  (re-exported: the kernels' input)

TWO_PI = 2.0 * np.pi


@njit(cache=True, inline="always")
def _harmonics(t, work, nh):
    """work[h] = cos(2 pi (h+1) tau), work[nh + h] = sin(2 pi (h+1) tau) (angle-addition recurrence)."""
    c1 = np.cos(TWO_PI * t)
    s1 = np.sin(TWO_PI * t)
    c, s = c1, s1
    for h in range(nh):
        work[h] = c
        work[nh + h] = s
        c, s = c * c1 - s * s1, s * c1 + c * s1


@njit(cache=True, inline="always")
def _series(mean, cc, ss, m, work, nh):
    """mean + sum_h cc[m, h] cos(2 pi (h+1) tau) + ss[m, h] sin(2 pi (h+1) tau) (harmonics in work)."""
    val = mean
    for h in range(cc.shape[1]):
        val += cc[m, h] * work[h] + ss[m, h] * work[nh + h]
    return val


@njit(cache=True, inline="always")
def _series_dt(cc, ss, m, work, nh):
    """d/dtau of the series of row m (harmonics in work)."""
    val = 0.0
    for h in range(cc.shape[1]):
        val += TWO_PI * (h + 1.0) * (ss[m, h] * work[h] - cc[m, h] * work[nh + h])
    return val


@njit(cache=True, inline="always")
def _deflection(dref, w, idx, m, z):
    """Delta_m = Delta_ref,m + w_m . z (at most six terms)."""
    d = dref[m]
    for j in range(6):
        d += w[m, j] * z[idx[m, j]]
    return d


@njit(cache=True, inline="always")
def dead_zone(d, b, s):
    """g(D) for the contact state s (b = 0: linear)."""
    if b == 0.0:
        return d
    if s > 0:
        return d - b
    if s < 0:
        return d + b
    return 0.0


# reassociation lets LLVM vectorise the dense products; no NaN/inf assumptions
FAST = {"reassoc", "contract", "nsz"}


@njit(cache=True, fastmath=FAST)
def gear_rhs(t, y, mode, args, out):
    """Vector field dy/dtau of the gear model (see module docstring)."""
    G, par, work = args
    has_te = G.ec.shape[1] > 0
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    f = par[0]
    n = G.minv.shape[0]
    inv_f2 = 1.0 / (f * f)
    dT = par[1] - G.t_ref[0]
    for i in range(n):
        sk = 0.0
        for p in range(G.kb_ptr[i], G.kb_ptr[i + 1]):
            sk += G.kb_val[p] * y[G.kb_col[p]]
        sc = 0.0
        for j in range(n):
            sc += G.c[i, j] * y[n + j]
        out[n + i] = G.f0[i] + dT * G.ft[i] - sk - f * sc   # forces, scaled below
    for m in range(G.kbar.shape[0]):
        k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
        d = _deflection(G.dref, G.w, G.idx, m, y)
        if has_te:
            d -= _series(G.ebar[m], G.ec, G.es, m, work, nh)
        fm = k * dead_zone(d, G.b[m], mode[m])
        if G.cswitch[m] != 0.0 and (mode[m] != 0 or G.b[m] == 0.0):
            v = 0.0
            for j in range(6):
                v += G.w[m, j] * y[n + G.idx[m, j]]
            fm += G.cswitch[m] * f * v
        for j in range(6):
            out[n + G.idx[m, j]] -= fm * G.w[m, j]
    for i in range(n):
        out[i] = y[n + i]
        out[n + i] *= G.minv[i] * inv_f2


@njit(cache=True, fastmath=FAST)
def gear_jvp(t, y, mode, args, V, out):
    """out = J V with J = d(gear_rhs)/dy (exact for the given contact state).

    J does not depend on y inside one contact state (the system is affine in
    the state there):

    .. math::
        J V = \\begin{pmatrix} V_b \\\\ -\\frac{M^{-1}}{f_m^2}\\big[K_b V_a + f_m C V_b
              + \\sum_{m \\in S} w_m (k_m(\\tau)\\, w_m^T V_a
              + c_m f_m\\, w_m^T V_b)\\big] \\end{pmatrix},
        \\qquad V = \\begin{pmatrix} V_a \\\\ V_b \\end{pmatrix},

    S the meshes in contact. Every product runs along the rows of V (the
    columns are the contiguous axis), so that many columns vectorise; the
    mesh terms are rank-one row updates. A scratch row of m floats comes from
    ``work[2 max(H, He):]`` when the caller's buffer is long enough
    (:meth:`gearbif.model.gear_model.GearModel.args`), else it is allocated.
    """
    G, par, work = args
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    f = par[0]
    n = G.minv.shape[0]
    ncol = V.shape[1]
    inv_f2 = 1.0 / (f * f)
    if work.shape[0] >= 2 * nh + ncol:
        row = work[2 * nh:2 * nh + ncol]
    else:
        row = np.empty(ncol)
    for i in range(n):
        o = out[i]
        vb = V[n + i]
        for q in range(ncol):
            o[q] = vb[q]
    # forces (without the factor -M^{-1} / f^2) accumulate in out[n:]
    np.dot(G.c, V[n:], out[n:])
    for i in range(n):
        o = out[n + i]
        for q in range(ncol):
            o[q] *= f
        for p in range(G.kb_ptr[i], G.kb_ptr[i + 1]):
            a = G.kb_val[p]
            va = V[G.kb_col[p]]
            for q in range(ncol):
                o[q] += a * va[q]
    for m in range(G.kbar.shape[0]):
        if not (mode[m] != 0 or G.b[m] == 0.0):
            continue
        k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
        cf = G.cswitch[m] * f
        for q in range(ncol):
            row[q] = 0.0
        for j in range(6):
            wk = k * G.w[m, j]
            va = V[G.idx[m, j]]
            for q in range(ncol):
                row[q] += wk * va[q]
            if cf != 0.0:
                wc = cf * G.w[m, j]
                vb = V[n + G.idx[m, j]]
                for q in range(ncol):
                    row[q] += wc * vb[q]
        for j in range(6):
            wj = G.w[m, j]
            o = out[n + G.idx[m, j]]
            for q in range(ncol):
                o[q] += wj * row[q]
    for i in range(n):
        sc = -G.minv[i] * inv_f2
        o = out[n + i]
        for q in range(ncol):
            o[q] *= sc


@njit(cache=True)
def gear_jacobian(t, y, mode, args, out):
    """Dense Jacobian (2n, 2n) of gear_rhs (for tests and small Newton systems)."""
    n2 = y.shape[0]
    eye = np.eye(n2)
    gear_jvp(t, y, mode, args, eye, out)


@njit(cache=True)
def gear_events(t, y, mode, args, out):
    """h_{2m} = D_m - b_m, h_{2m+1} = D_m + b_m; linear meshes give constant 1."""
    G, par, work = args
    has_te = G.ec.shape[1] > 0
    nh = max(G.kc.shape[1], G.ec.shape[1])
    if has_te:
        _harmonics(t, work, nh)
    for m in range(G.kbar.shape[0]):
        if G.b[m] == 0.0:
            out[2 * m] = 1.0
            out[2 * m + 1] = 1.0
            continue
        d = _deflection(G.dref, G.w, G.idx, m, y)
        if has_te:
            d -= _series(G.ebar[m], G.ec, G.es, m, work, nh)
        out[2 * m] = d - G.b[m]
        out[2 * m + 1] = d + G.b[m]


@njit(cache=True)
def gear_event_grad(i, t, y, mode, args, grad):
    """Gradient of event i: dh/dy (2n) and dh/dtau (last entry)."""
    G, par, work = args
    has_te = G.ec.shape[1] > 0
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    n = G.minv.shape[0]
    m = i // 2
    grad[:] = 0.0
    if G.b[m] == 0.0:
        return          # a linear mesh has the constant event function 1
    for j in range(6):
        grad[G.idx[m, j]] += G.w[m, j]
    grad[2 * n] = -_series_dt(G.ec, G.es, m, work, nh)


@njit(cache=True)
def gear_on_event(i, direction, t, y, mode, args):
    """Contact-state transitions: h_2m rising 0->+1 / falling +1->0; h_2m+1 rising -1->0 / falling 0->-1."""
    m = i // 2
    if i % 2 == 0:
        mode[m] = 1 if direction > 0 else 0
    else:
        mode[m] = 0 if direction > 0 else -1


@njit(cache=True)
def gear_mode_from_state(t, y, args, mode):
    """Contact state of every mesh from the deflections.

    A zero event function counts as its positive side (the integrator's
    convention): D = b is drive contact, D = -b is separated.
    """
    G, par, work = args
    has_te = G.ec.shape[1] > 0
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    for m in range(G.kbar.shape[0]):
        d = _deflection(G.dref, G.w, G.idx, m, y)
        if has_te:
            d -= _series(G.ebar[m], G.ec, G.es, m, work, nh)
        b = G.b[m]
        if b == 0.0 or d >= b:
            mode[m] = 1
        elif d < -b:
            mode[m] = -1
        else:
            mode[m] = 0


@njit(cache=True)
def gear_mesh_quantities(ts, ys, modes, args, defl, force, stiff):
    """Mesh deflection Delta (without e), elastic force k g(Delta - e) and stiffness at samples."""
    G, par, work = args
    has_te = G.ec.shape[1] > 0
    nh = max(G.kc.shape[1], G.ec.shape[1])
    for p in range(ts.shape[0]):
        t = ts[p]
        _harmonics(t, work, nh)
        for m in range(G.kbar.shape[0]):
            k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
            delta = _deflection(G.dref, G.w, G.idx, m, ys[p])
            e = _series(G.ebar[m], G.ec, G.es, m, work, nh) if has_te else 0.0
            d = delta - e
            defl[p, m] = delta
            force[p, m] = k * dead_zone(d, G.b[m], modes[p, m])
            stiff[p, m] = k


@njit(cache=True)
def gear_event_values(ts, ys, modes, args, out):
    """Event functions (2 nm) at samples: ``out[p] = h(ts[p], ys[p])`` (see :func:`gear_events`)."""
    for p in range(ts.shape[0]):
        gear_events(ts[p], ys[p], modes[p], args, out[p])


@njit(cache=True)
def rhs_of_state(t, y, args, mode, out):
    """gear_rhs with the contact state taken from the deflections at (t, y) (into ``mode``).

    A pure function of (t, y) for integrators without discrete modes (scipy).
    """
    gear_mode_from_state(t, y, args, mode)
    gear_rhs(t, y, mode, args, out)


@njit(cache=True)
def jacobian_of_state(t, y, args, mode, out):
    """Dense Jacobian (2n, 2n) of :func:`rhs_of_state` (contact state from the deflections)."""
    gear_mode_from_state(t, y, args, mode)
    gear_jacobian(t, y, mode, args, out)
