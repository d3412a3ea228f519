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

from . import gear_condense as gc
from .arrays import GearArrays  # noqa: F401  (re-exported: the kernels' input)
from .caching import cached_kernel
from .gear_terms import FAST, TWO_PI, _deflection, _harmonics, _series, _series_dt, dead_zone  # noqa: F401


@cached_kernel(fastmath=FAST)
def _rhs_full(t, y, mode, G, par, work, out):
    """Vector field on all model coordinates (y has 2n entries)."""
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


@cached_kernel(fastmath=FAST)
def _jvp_full(t, mode, G, par, work, V, out):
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


@cached_kernel
def _state_scratch(G, work, nh):
    """Views of the condensation scratch (see :mod:`gear_condense`): yf, of, A, r, g."""
    n = G.minv.shape[0]
    nf = G.fast.shape[0]
    o = gc.base_offset(G, nh)
    yf = work[o:o + 2 * n]
    of = work[o + 2 * n:o + 4 * n]
    A = work[o + 4 * n:o + 4 * n + nf * nf]
    r = work[o + 4 * n + nf * nf:o + 4 * n + nf * nf + nf]
    g = work[o + 4 * n + nf * nf + nf:o + 5 * n + nf * nf + nf]
    return yf, of, A, r, g


@cached_kernel
def _reduced_rows(G, full, out):
    """out (2 ns) = the slow rows of a full (2n) vector."""
    n = G.minv.shape[0]
    ns = G.slow.shape[0]
    for i in range(ns):
        out[i] = full[G.slow[i]]
        out[ns + i] = full[n + G.slow[i]]


@cached_kernel
def gear_rhs(t, y, mode, args, out):
    """Vector field dy/dtau of the gear model (see module docstring).

    With condensed coordinates (``G.fast``) the state holds the slow ones
    only; see :mod:`gearbif.kernels.gear_condense`.
    """
    G, par, work = args
    if G.fast.shape[0] == 0:
        _rhs_full(t, y, mode, G, par, work, out)
        return
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    yf, of, A, r, g = _state_scratch(G, work, nh)
    # fresh arrays: views of ``work`` would alias the harmonics and defeat vectorisation
    ye = np.empty(yf.shape[0])
    oe = np.empty(yf.shape[0])
    gc.expand_state(t, y, mode, G, par, work, nh, ye, A, r)
    _rhs_full(t, ye, mode, G, par, work, oe)
    _reduced_rows(G, oe, out)


@cached_kernel
def gear_jvp(t, y, mode, args, V, out):
    """out = J V with J = d(gear_rhs)/dy (exact for the given contact state; see :func:`_jvp_full`)."""
    G, par, work = args
    if G.fast.shape[0] == 0:
        _jvp_full(t, mode, G, par, work, V, out)
        return
    nh = max(G.kc.shape[1], G.ec.shape[1])
    n = G.minv.shape[0]
    ns = G.slow.shape[0]
    nf = G.fast.shape[0]
    ncol = V.shape[1]
    _harmonics(t, work, nh)
    yf, of, A, r, g = _state_scratch(G, work, nh)
    gc.condensed_matrix(G, mode, work, nh, A)
    # fresh arrays: views of ``work`` would alias the harmonics and defeat vectorisation
    X = np.empty((nf, ncol))
    Vf = np.empty((2 * n, ncol))
    Of = np.empty((2 * n, ncol))
    gc.expand_columns(G, mode, work, nh, V, Vf, A, X)
    _jvp_full(t, mode, G, par, work[:gc.base_offset(G, nh)], Vf, Of)
    for i in range(ns):
        a, b, c, d = out[i], Of[G.slow[i]], out[ns + i], Of[n + G.slow[i]]
        for q in range(ncol):
            a[q] = b[q]
            c[q] = d[q]


@cached_kernel
def gear_events(t, y, mode, args, out):
    """h_{2m} = D_m - b_m, h_{2m+1} = D_m + b_m; linear meshes give constant 1."""
    G, par, work = args
    if G.fast.shape[0] == 0:
        _events_full(t, y, mode, G, par, work, out)
        return
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    yf, of, A, r, g = _state_scratch(G, work, nh)
    gc.expand_state(t, y, mode, G, par, work, nh, yf, A, r)
    _events_full(t, yf, mode, G, par, work, out)


@cached_kernel
def gear_event_grad(i, t, y, mode, args, grad):
    """Gradient of event i: dh/dy (2n) and dh/dtau (last entry)."""
    G, par, work = args
    if G.fast.shape[0] == 0:
        _event_grad_full(i, t, mode, G, par, work, grad)
        return
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    yf, of, A, r, g = _state_scratch(G, work, nh)
    gc.condensed_event_grad(i, t, y, mode, G, par, work, nh, yf, A, r, g, grad)


@cached_kernel
def gear_mode_from_state(t, y, args, mode):
    """Contact state of every mesh from the deflections.

    A zero event function counts as its positive side (the integrator's
    convention): D = b is drive contact, D = -b is separated. With condensed
    coordinates the deflections depend on the contact state through z_f: the
    state is iterated to a consistent one from all meshes in drive contact
    (at most 4 nm + 1 rounds; the last one is kept).
    """
    G, par, work = args
    if G.fast.shape[0] == 0:
        _mode_full(t, y, G, par, work, mode)
        return
    nh = max(G.kc.shape[1], G.ec.shape[1])
    nm = G.kbar.shape[0]
    guess = np.ones(nm, dtype=np.int64)
    for it in range(4 * nm + 1):
        _harmonics(t, work, nh)
        yf, of, A, r, g = _state_scratch(G, work, nh)
        gc.expand_state(t, y, guess, G, par, work, nh, yf, A, r)
        _mode_full(t, yf, G, par, work, mode)
        same = True
        for m in range(nm):
            if mode[m] != guess[m]:
                same = False
            guess[m] = mode[m]
        if same:
            return


@cached_kernel
def gear_jacobian(t, y, mode, args, out):
    """Dense Jacobian (2n, 2n) of gear_rhs (for tests and small Newton systems)."""
    n2 = y.shape[0]
    eye = np.eye(n2)
    gear_jvp(t, y, mode, args, eye, out)


@cached_kernel
def _events_full(t, y, mode, G, par, work, out):
    """h_{2m} = D_m - b_m, h_{2m+1} = D_m + b_m; linear meshes give constant 1."""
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


@cached_kernel
def _event_grad_full(i, t, mode, G, par, work, grad):
    """Gradient of event i: dh/dy (2n) and dh/dtau (last entry)."""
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


@cached_kernel
def gear_on_event(i, direction, t, y, mode, args):
    """Contact-state transitions: h_2m rising 0->+1 / falling +1->0; h_2m+1 rising -1->0 / falling 0->-1."""
    m = i // 2
    if i % 2 == 0:
        mode[m] = 1 if direction > 0 else 0
    else:
        mode[m] = 0 if direction > 0 else -1


@cached_kernel
def _mode_full(t, y, G, par, work, mode):
    """Contact state of every mesh from the deflections of all coordinates (y has 2n entries)."""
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


@cached_kernel
def gear_mesh_quantities(ts, ys, modes, args, defl, force, stiff):
    """Mesh deflection Delta (without e), elastic force k g(Delta - e) and stiffness at samples."""
    G, par, work = args
    has_te = G.ec.shape[1] > 0
    nh = max(G.kc.shape[1], G.ec.shape[1])
    for p in range(ts.shape[0]):
        t = ts[p]
        _harmonics(t, work, nh)
        y = ys[p]
        if G.fast.shape[0] > 0:
            yf, of, A, r, g = _state_scratch(G, work, nh)
            gc.expand_state(t, ys[p], modes[p], G, par, work, nh, yf, A, r)
            y = yf
        for m in range(G.kbar.shape[0]):
            k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
            delta = _deflection(G.dref, G.w, G.idx, m, y)
            e = _series(G.ebar[m], G.ec, G.es, m, work, nh) if has_te else 0.0
            d = delta - e
            defl[p, m] = delta
            force[p, m] = k * dead_zone(d, G.b[m], modes[p, m])
            stiff[p, m] = k


@cached_kernel
def gear_event_values(ts, ys, modes, args, out):
    """Event functions (2 nm) at samples: ``out[p] = h(ts[p], ys[p])`` (see :func:`gear_events`)."""
    for p in range(ts.shape[0]):
        gear_events(ts[p], ys[p], modes[p], args, out[p])


@cached_kernel
def rhs_of_state(t, y, args, mode, out):
    """gear_rhs with the contact state taken from the deflections at (t, y) (into ``mode``).

    A pure function of (t, y) for integrators without discrete modes (scipy).
    """
    gear_mode_from_state(t, y, args, mode)
    gear_rhs(t, y, mode, args, out)


@cached_kernel
def jacobian_of_state(t, y, args, mode, out):
    """Dense Jacobian (2n, 2n) of :func:`rhs_of_state` (contact state from the deflections)."""
    gear_mode_from_state(t, y, args, mode)
    gear_jacobian(t, y, mode, args, out)
