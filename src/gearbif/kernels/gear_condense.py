"""Quasi-static condensation of stiff coordinates (Guyan reduction inside each contact state).

A condensed model (``G.fast`` non-empty) keeps only the coordinates ``G.slow`` in
the kernel state, ``y = [z_s, z_s']`` (2 ns entries); the condensed coordinates
z_f carry no inertia and no damping. At every evaluation they satisfy the
static balance of their own rows in the current contact state:

.. math::
    A(\\tau)\\, z_f = f_{0,f} + (T - T_{ref}) f_{T,f} - K_{b,fs} z_s
        - \\sum_{m \\in S} k_m(\\tau)\\, w_{m,f}\\, g_m^0,
    \\qquad A(\\tau) = K_{b,ff} + \\sum_{m \\in S} k_m(\\tau)\\, w_{m,f} w_{m,f}^T,

with S the meshes in contact and g_m^0 the dead-zone value of mesh m with
z_f = 0 (g is affine in the deflection inside one contact state, so
g_m = g_m^0 + w_{m,f}^T z_f). Their velocities are taken as zero in the
damping forces. The full-coordinate kernels then run on the expanded state
[z_s, z_f; z_s', 0] and the slow rows are kept. A is symmetric positive
definite when K_{b,ff} is (checked when the model is built) and is factored by
Cholesky (n_f is a handful). The reduced field is continuous across contact
changes (the mesh force vanishes on the switching surface in both states, so
both give the same z_f there).

Derivatives, exact for the reduced field in a fixed contact state:
dz_f/dz_s = -A^{-1} B with B = K_{b,fs} + sum_S k_m w_{m,f} w_{m,s}^T, and
A dz_f/dtau = -sum_S w_{m,f} (k_m' g_m - k_m e_m').

Scratch: ``work[base:]`` after the region of the full kernels
(:func:`gearbif.kernels.arrays.full_scratch_size`), sized by
:func:`gearbif.kernels.arrays.condensation_scratch_size`.
"""

import numpy as np

from .caching import cached_kernel

from . import gear_full as gf
from .gear_terms import FAST, _deflection, _harmonics, _series, _series_dt, dead_zone


@cached_kernel(inline="always")
def base_offset(G, nh):
    """Start of the condensation scratch in ``work`` (``arrays.full_scratch_size``)."""
    return 2 * nh + max(2 * G.slow.shape[0] + 1, 2 * G.kbar.shape[0])


@cached_kernel(inline="always")
def _cholesky(A, nf):
    """In-place lower Cholesky factor of the flat (nf, nf) matrix A (row-major)."""
    for i in range(nf):
        for j in range(i + 1):
            s = A[i * nf + j]
            for p in range(j):
                s -= A[i * nf + p] * A[j * nf + p]
            if i == j:
                A[i * nf + i] = np.sqrt(s) if s > 0.0 else np.nan
            else:
                A[i * nf + j] = s / A[j * nf + j]


@cached_kernel(inline="always")
def _solve_rows(A, nf, X):
    """X <- A^{-1} X for the factored A; X is (nf, ncol), every column at once."""
    for i in range(nf):
        xi = X[i]
        for p in range(i):
            a = A[i * nf + p]
            xp = X[p]
            for q in range(xi.shape[0]):
                xi[q] -= a * xp[q]
        d = 1.0 / A[i * nf + i]
        for q in range(xi.shape[0]):
            xi[q] *= d
    for i in range(nf - 1, -1, -1):
        xi = X[i]
        for p in range(i + 1, nf):
            a = A[p * nf + i]
            xp = X[p]
            for q in range(xi.shape[0]):
                xi[q] -= a * xp[q]
        d = 1.0 / A[i * nf + i]
        for q in range(xi.shape[0]):
            xi[q] *= d


@cached_kernel(inline="always")
def _solve_vector(A, nf, x):
    """x <- A^{-1} x for the factored A."""
    for i in range(nf):
        s = x[i]
        for p in range(i):
            s -= A[i * nf + p] * x[p]
        x[i] = s / A[i * nf + i]
    for i in range(nf - 1, -1, -1):
        s = x[i]
        for p in range(i + 1, nf):
            s -= A[p * nf + i] * x[p]
        x[i] = s / A[i * nf + i]


@cached_kernel(inline="always")
def condensed_matrix(G, mode, work, nh, A):
    """A = K_b,ff + sum_S k_m w_mf w_mf^T, factored (harmonics already in ``work``)."""
    nf = G.fast.shape[0]
    for a in range(nf):
        for c in range(nf):
            A[a * nf + c] = G.kb[G.fast[a], G.fast[c]]
    for m in range(G.kbar.shape[0]):
        if not (mode[m] != 0 or G.b[m] == 0.0):
            continue
        k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
        for j in range(6):
            a = G.fpos[G.idx[m, j]]
            if a < 0 or G.w[m, j] == 0.0:
                continue
            for l in range(6):
                c = G.fpos[G.idx[m, l]]
                if c < 0 or G.w[m, l] == 0.0:
                    continue
                A[a * nf + c] += k * G.w[m, j] * G.w[m, l]
    _cholesky(A, nf)


@cached_kernel(inline="always")
def expand_state(t, y, mode, G, par, work, nh, yf, A, r):
    """yf = [z_s, z_f; z_s', 0] from the reduced state y; A left factored.

    Harmonics must be in ``work`` already (:func:`gear_terms._harmonics`).
    """
    n = G.minv.shape[0]
    ns = G.slow.shape[0]
    nf = G.fast.shape[0]
    has_te = G.ec.shape[1] > 0
    for i in range(2 * n):
        yf[i] = 0.0
    for i in range(ns):
        yf[G.slow[i]] = y[i]
        yf[n + G.slow[i]] = y[ns + i]
    dT = par[1] - G.t_ref[0]
    for a in range(nf):
        fa = G.fast[a]
        s = G.f0[fa] + dT * G.ft[fa]
        for p in range(G.kb_ptr[fa], G.kb_ptr[fa + 1]):
            s -= G.kb_val[p] * yf[G.kb_col[p]]
        r[a] = s
    for m in range(G.kbar.shape[0]):
        if not (mode[m] != 0 or G.b[m] == 0.0):
            continue
        k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
        d = _deflection(G.dref, G.w, G.idx, m, yf)
        if has_te:
            d -= _series(G.ebar[m], G.ec, G.es, m, work, nh)
        g0 = dead_zone(d, G.b[m], mode[m])
        for j in range(6):
            a = G.fpos[G.idx[m, j]]
            if a >= 0:
                r[a] -= k * G.w[m, j] * g0
    condensed_matrix(G, mode, work, nh, A)
    _solve_vector(A, nf, r)
    for a in range(nf):
        yf[G.fast[a]] = r[a]


@cached_kernel(inline="always")
def expand_columns(G, mode, work, nh, V, Vf, A, X):
    """Vf = dyf/dy V: slow rows copied, z_f rows -A^{-1} B V_a, v_f rows 0 (A factored)."""
    n = G.minv.shape[0]
    ns = G.slow.shape[0]
    nf = G.fast.shape[0]
    ncol = V.shape[1]
    for i in range(2 * n):
        o = Vf[i]
        for q in range(ncol):
            o[q] = 0.0
    for i in range(ns):
        a, b, c, d = Vf[G.slow[i]], V[i], Vf[n + G.slow[i]], V[ns + i]
        for q in range(ncol):
            a[q] = b[q]
            c[q] = d[q]
    for a in range(nf):
        fa = G.fast[a]
        xa = X[a]
        for q in range(ncol):
            xa[q] = 0.0
        for p in range(G.kb_ptr[fa], G.kb_ptr[fa + 1]):
            kv = G.kb_val[p]
            va = Vf[G.kb_col[p]]
            for q in range(ncol):
                xa[q] -= kv * va[q]
    for m in range(G.kbar.shape[0]):
        if not (mode[m] != 0 or G.b[m] == 0.0):
            continue
        k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
        for j in range(6):
            a = G.fpos[G.idx[m, j]]
            if a < 0 or G.w[m, j] == 0.0:
                continue
            xa = X[a]
            for l in range(6):
                wl = k * G.w[m, j] * G.w[m, l]
                if wl == 0.0 or G.fpos[G.idx[m, l]] >= 0:
                    continue
                vl = Vf[G.idx[m, l]]
                for q in range(ncol):
                    xa[q] -= wl * vl[q]
    _solve_rows(A, nf, X)
    for a in range(nf):
        o = Vf[G.fast[a]]
        xa = X[a]
        for q in range(ncol):
            o[q] = xa[q]


@cached_kernel
def condensed_event_grad(i, t, y, mode, G, par, work, nh, yf, A, r, g, grad):
    """Gradient of event i of the reduced field: dh/dy (2 ns) and dh/dtau (last entry)."""
    n = G.minv.shape[0]
    ns = G.slow.shape[0]
    nf = G.fast.shape[0]
    has_te = G.ec.shape[1] > 0
    m = i // 2
    for q in range(grad.shape[0]):
        grad[q] = 0.0
    if G.b[m] == 0.0:
        return
    expand_state(t, y, mode, G, par, work, nh, yf, A, r)
    # u = A^{-1} w_{m,f}
    for a in range(nf):
        r[a] = 0.0
    for j in range(6):
        a = G.fpos[G.idx[m, j]]
        if a >= 0:
            r[a] += G.w[m, j]
    _solve_vector(A, nf, r)
    # g = dD_m/dz (full length): w_m - B^T u
    for q in range(n):
        g[q] = 0.0
    for j in range(6):
        g[G.idx[m, j]] += G.w[m, j]
    for a in range(nf):
        fa = G.fast[a]
        for p in range(G.kb_ptr[fa], G.kb_ptr[fa + 1]):
            g[G.kb_col[p]] -= r[a] * G.kb_val[p]
    dtau = 0.0
    if has_te:
        dtau -= _series_dt(G.ec, G.es, m, work, nh)
    for mm in range(G.kbar.shape[0]):
        if not (mode[mm] != 0 or G.b[mm] == 0.0):
            continue
        uw = 0.0
        for j in range(6):
            a = G.fpos[G.idx[mm, j]]
            if a >= 0:
                uw += r[a] * G.w[mm, j]
        if uw == 0.0:
            continue
        k = _series(G.kbar[mm], G.kc, G.ks, mm, work, nh)
        for j in range(6):
            if G.fpos[G.idx[mm, j]] < 0:
                g[G.idx[mm, j]] -= k * uw * G.w[mm, j]
        dk = _series_dt(G.kc, G.ks, mm, work, nh)
        d = _deflection(G.dref, G.w, G.idx, mm, yf)
        de = 0.0
        if has_te:
            d -= _series(G.ebar[mm], G.ec, G.es, mm, work, nh)
            de = _series_dt(G.ec, G.es, mm, work, nh)
        gm = dead_zone(d, G.b[mm], mode[mm])
        dtau -= uw * (dk * gm - k * de)
    for q in range(ns):
        grad[q] = g[G.slow[q]]
    grad[2 * ns] = dtau



@cached_kernel(inline="always")
def _state_scratch(G, work, nh):
    """Views of the condensation scratch (see :mod:`gear_condense`): yf, of, A, r, g."""
    n = G.minv.shape[0]
    nf = G.fast.shape[0]
    o = base_offset(G, nh)
    yf = work[o:o + 2 * n]
    of = work[o + 2 * n:o + 4 * n]
    A = work[o + 4 * n:o + 4 * n + nf * nf]
    r = work[o + 4 * n + nf * nf:o + 4 * n + nf * nf + nf]
    g = work[o + 4 * n + nf * nf + nf:o + 5 * n + nf * nf + nf]
    return yf, of, A, r, g


@cached_kernel(inline="always")
def _reduced_rows(G, full, out):
    """out (2 ns) = the slow rows of a full (2n) vector."""
    n = G.minv.shape[0]
    ns = G.slow.shape[0]
    for i in range(ns):
        out[i] = full[G.slow[i]]
        out[ns + i] = full[n + G.slow[i]]


@cached_kernel(fastmath=FAST, inline="always")
def rhs_condensed(t, y, mode, G, par, work, out):
    """The reduced vector field (2 ns) on the state of the slow coordinates."""
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    yf, of, A, r, g = _state_scratch(G, work, nh)
    # fresh arrays: views of ``work`` would alias the harmonics and defeat vectorisation
    ye = np.empty(yf.shape[0])
    oe = np.empty(yf.shape[0])
    expand_state(t, y, mode, G, par, work, nh, ye, A, r)
    gf._rhs_full(t, ye, mode, G, par, work, oe)
    _reduced_rows(G, oe, out)


@cached_kernel(fastmath=FAST, inline="always")
def _expanded_columns(t, mode, G, par, work, V):
    """(Vf, Of, nh): the columns V (2 ns rows) expanded to all coordinates, and room for J Vf."""
    nh = max(G.kc.shape[1], G.ec.shape[1])
    n = G.minv.shape[0]
    nf = G.fast.shape[0]
    ncol = V.shape[1]
    _harmonics(t, work, nh)
    yf, of, A, r, g = _state_scratch(G, work, nh)
    condensed_matrix(G, mode, work, nh, A)
    # fresh arrays: views of ``work`` would alias the harmonics and defeat vectorisation
    X = np.empty((nf, ncol))
    Vf = np.empty((2 * n, ncol))
    Of = np.empty((2 * n, ncol))
    expand_columns(G, mode, work, nh, V, Vf, A, X)
    return Vf, Of, nh


@cached_kernel(inline="always")
def _slow_rows(G, Of, out):
    """out = the slow coordinates' rows of Of (positions, then velocities)."""
    n = G.minv.shape[0]
    ns = G.slow.shape[0]
    for i in range(ns):
        a, b, c, d = out[i], Of[G.slow[i]], out[ns + i], Of[n + G.slow[i]]
        for q in range(out.shape[1]):
            a[q] = b[q]
            c[q] = d[q]


@cached_kernel(fastmath=FAST, inline="always")
def jvp_condensed(t, mode, G, par, work, V, out):
    """out = J V of the reduced field (V: 2 ns rows)."""
    Vf, Of, nh = _expanded_columns(t, mode, G, par, work, V)
    gf._jvp_full(t, mode, G, par, work[:base_offset(G, nh)], Vf, Of)
    _slow_rows(G, Of, out)


@cached_kernel(fastmath=FAST, inline="always")
def jvp_one_condensed(t, mode, G, par, work, V, out):
    """:func:`jvp_condensed` for one column (:func:`gearbif.kernels.gear_full._jvp_one_column`)."""
    Vf, Of, nh = _expanded_columns(t, mode, G, par, work, V)
    gf._jvp_one_column(t, mode, G, par, work[:base_offset(G, nh)], Vf, Of)
    _slow_rows(G, Of, out)


@cached_kernel(inline="always")
def events_condensed(t, y, mode, G, par, work, out):
    """Event functions of the reduced state (deflections with z_f solved)."""
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    yf, of, A, r, g = _state_scratch(G, work, nh)
    ye = np.empty(yf.shape[0])
    expand_state(t, y, mode, G, par, work, nh, ye, A, r)
    gf._events_full(t, ye, mode, G, par, work, out)


@cached_kernel
def event_grad_condensed(i, t, y, mode, G, par, work, grad):
    """Gradient of event i of the reduced state."""
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    yf, of, A, r, g = _state_scratch(G, work, nh)
    condensed_event_grad(i, t, y, mode, G, par, work, nh, yf, A, r, g, grad)


@cached_kernel
def mode_condensed(t, y, G, par, work, mode):
    """Contact state of a reduced state: iterated to consistency (see :func:`gear.gear_mode_from_state`)."""
    nh = max(G.kc.shape[1], G.ec.shape[1])
    nm = G.kbar.shape[0]
    guess = np.ones(nm, dtype=np.int64)
    for it in range(4 * nm + 1):
        _harmonics(t, work, nh)
        yf, of, A, r, g = _state_scratch(G, work, nh)
        expand_state(t, y, guess, G, par, work, nh, yf, A, r)
        gf._mode_full(t, yf, G, par, work, mode)
        same = True
        for m in range(nm):
            if mode[m] != guess[m]:
                same = False
            guess[m] = mode[m]
        if same:
            return
