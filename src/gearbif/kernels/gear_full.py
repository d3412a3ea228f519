"""The gear vector field on all model coordinates (the bodies the public kernels inline).

See :mod:`gearbif.kernels.gear` for the equations and conventions. These take
``(G, par, work)`` unpacked and a state on all n free coordinates; they are
inlined (``inline="always"``) into :mod:`gearbif.kernels.gear` and
:mod:`gearbif.kernels.gear_condense`, whose fastmath flags they take.
"""

import numpy as np

from .caching import cached_kernel
from .gear_terms import _deflection, _harmonics, _series, _series_dt, dead_zone


@cached_kernel(inline="always")
def _rhs_full(t, y, mode, G, par, work, out):
    """Vector field on all model coordinates (y has 2n entries).

    The mesh forces are computed first, into ``work[2 H':2 H' + M]`` (H' = max(H, He),
    M meshes), and added to the accelerations after the dense products, so that
    no store into ``out`` comes between the reads of one mesh and the next: the
    same arithmetic as adding each mesh's force at once, 6 % less time per step
    on the translational paper case. The mesh stiffnesses k_m(tau) are left in
    ``work[2 H' + M:2 H' + 2 M]`` for a Jacobian product at the same time
    (:func:`_jvp_one_vector` with ``stiffness_ready``).
    """
    has_te = G.ec.shape[1] > 0
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    f = par[0]
    n = G.minv.shape[0]
    n_mesh = G.kbar.shape[0]
    inv_f2 = 1.0 / (f * f)
    dT = par[1] - G.t_ref[0]
    mesh_force = work[2 * nh:2 * nh + n_mesh]
    stiffness = work[2 * nh + n_mesh:2 * nh + 2 * n_mesh]
    for m in range(n_mesh):
        k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
        stiffness[m] = k
        d = _deflection(G.dref, G.w, G.idx, m, y)
        if has_te:
            d -= _series(G.ebar[m], G.ec, G.es, m, work, nh)
        fm = k * dead_zone(d, G.b[m], mode[m])
        if G.cswitch[m] != 0.0 and (mode[m] != 0 or G.b[m] == 0.0):
            v = 0.0
            for j in range(6):
                v += G.w[m, j] * y[n + G.idx[m, j]]
            fm += G.cswitch[m] * f * v
        mesh_force[m] = fm
    kb, c = G.kb, G.c
    for i in range(n):
        # K_b and C as dense rows in one loop: it vectorises, where the compressed rows
        # of K_b (a few entries each, reached through their column indices) do not
        sk = 0.0
        sc = 0.0
        for j in range(n):
            sk += kb[i, j] * y[j]
            sc += c[i, j] * y[n + j]
        out[n + i] = G.f0[i] + dT * G.ft[i] - sk - f * sc   # forces, scaled below
    w, idx = G.w, G.idx
    for m in range(n_mesh):
        fm = mesh_force[m]
        for j in range(6):
            out[n + idx[m, j]] -= fm * w[m, j]
    minv = G.minv
    for i in range(n):
        out[i] = y[n + i]
        out[n + i] *= minv[i] * inv_f2


@cached_kernel(inline="always")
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


@cached_kernel(inline="always")
def _jvp_one_vector(t, mode, G, par, work, v, out, stiffness_ready=False):
    """out = J v for one tangent vector v (2n,): :func:`_jvp_full` on scalars.

    The same sums in the order of :func:`_rhs_full`: the many-column path's BLAS
    call and row updates cost more than the whole product here (0.44 against
    0.9 us on the translational paper case). :func:`_jvp_one_column` takes it
    for a one-column V; :mod:`gearbif.kernels.gear_tangent` for a tangent
    vector carried in the state, right after :func:`_rhs_full` at the same time
    (``stiffness_ready``: the harmonics and the mesh stiffnesses are read from
    ``work`` as the field left them, the same values). As there, each mesh's
    coefficient ``k_m w_m^T v_a + c_m f_m w_m^T v_b`` is computed before any
    store into ``out``.
    """
    nh = max(G.kc.shape[1], G.ec.shape[1])
    if not stiffness_ready:
        _harmonics(t, work, nh)
    f = par[0]
    n = G.minv.shape[0]
    n_mesh = G.kbar.shape[0]
    inv_f2 = 1.0 / (f * f)
    coef = work[2 * nh:2 * nh + n_mesh]
    stiffness = work[2 * nh + n_mesh:2 * nh + 2 * n_mesh]
    for m in range(n_mesh):
        if not (mode[m] != 0 or G.b[m] == 0.0):
            continue
        k = stiffness[m] if stiffness_ready else _series(G.kbar[m], G.kc, G.ks, m, work, nh)
        r = 0.0
        for j in range(6):
            r += G.w[m, j] * v[G.idx[m, j]]
        r *= k
        cf = G.cswitch[m] * f
        if cf != 0.0:
            vb = 0.0
            for j in range(6):
                vb += G.w[m, j] * v[n + G.idx[m, j]]
            r += cf * vb
        coef[m] = r
    kb, c = G.kb, G.c
    for i in range(n):
        sk = 0.0
        sc = 0.0
        for j in range(n):      # dense rows, as in _rhs_full
            sk += kb[i, j] * v[j]
            sc += c[i, j] * v[n + j]
        out[n + i] = sk + f * sc
    w, idx = G.w, G.idx
    for m in range(n_mesh):
        if not (mode[m] != 0 or G.b[m] == 0.0):
            continue
        r = coef[m]
        for j in range(6):
            out[n + idx[m, j]] += r * w[m, j]
    minv = G.minv
    for i in range(n):
        out[i] = v[n + i]
        out[n + i] *= -minv[i] * inv_f2


@cached_kernel(inline="always")
def _jvp_one_column(t, mode, G, par, work, V, out):
    """:func:`_jvp_full` for one column (one tangent vector: the Lyapunov verdicts).

    :func:`_jvp_one_vector` on the column (a kernel of its own,
    :func:`gearbif.kernels.gear.jvp_one_full`, so that a command compiles only
    the products it calls).
    """
    _jvp_one_vector(t, mode, G, par, work, V[:, 0], out[:, 0])


@cached_kernel(inline="always")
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


@cached_kernel(inline="always")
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


@cached_kernel(inline="always")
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
