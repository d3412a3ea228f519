"""The Jacobian product of the full model in modal coordinates (the monodromy's columns).

With ``V = T W``, ``T = diag(Phi, Phi)`` the mass-normalised modes of
``K_ref = K_b + sum_m kbar_m w_m w_m^T`` (:mod:`gearbif.model.variational_basis`),
the variational equations ``V' = J V`` become ``W' = J_W W`` with

.. math::
    J_W W = \\begin{pmatrix} W_b \\\\ -\\frac{1}{f^2}\\big[\\Omega^2 W_a + f D W_b
          + \\sum_m g_m\\, s_m(\\tau)\\, g_m^T W_a\\big] \\end{pmatrix},
    \\qquad s_m = k_m(\\tau)\\,[m \\in S] - \\bar k_m,

``Omega^2`` and ``D = Phi^T C Phi`` diagonal, ``g_m = Phi^T w_m`` (``G.modal_mesh``
rows), S the meshes in contact (linear meshes always). Per column that is
2 n multiply-adds for the diagonal terms and 2 n per mesh for the rank-one
terms, against the dense damping product (n^2) and the stiffness rows of
:func:`gearbif.kernels.gear_full._jvp_full`: 1.6 against 2.5 us on 36
columns of the translational paper case. The mesh terms' rows
``r_m = s_m g_m^T W_a`` lie in ``work[2 H':]`` (H' = max(H, He); one row of the
columns' length per mesh, :func:`gearbif.kernels.arrays.modal_scratch_size`),
allocated when the buffer is shorter.
"""

import numpy as np

from .caching import cached_kernel
from .gear_terms import _harmonics, _series


@cached_kernel(inline="always")
def _jvp_modal(t, mode, G, par, work, V, out):
    """out = J_W V for V in modal coordinates (module docstring; full models with a modal basis)."""
    nh = max(G.kc.shape[1], G.ec.shape[1])
    _harmonics(t, work, nh)
    f = par[0]
    n = G.modal_stiffness.shape[0]
    ncol = V.shape[1]
    n_mesh = G.kbar.shape[0]
    inv_f2 = 1.0 / (f * f)
    if work.shape[0] >= 2 * nh + n_mesh * ncol:
        rows = work[2 * nh:2 * nh + n_mesh * ncol].reshape((n_mesh, ncol))
    else:
        rows = np.empty((n_mesh, ncol))
    om2, damp = G.modal_stiffness, G.modal_damping
    for i in range(n):
        o = out[i]
        ob = out[n + i]
        va = V[i]
        vb = V[n + i]
        a = -om2[i] * inv_f2
        c = -damp[i] * f * inv_f2
        for q in range(ncol):
            o[q] = vb[q]
            ob[q] = a * va[q] + c * vb[q]
    gm = G.modal_mesh
    for m in range(n_mesh):
        k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
        s = (k if (mode[m] != 0 or G.b[m] == 0.0) else 0.0) - G.kbar[m]
        r = rows[m]
        for q in range(ncol):
            r[q] = 0.0
        g = gm[m]
        for i in range(n):
            gi = g[i]
            va = V[i]
            for q in range(ncol):
                r[q] += gi * va[q]
        sc = -s * inv_f2
        for q in range(ncol):
            r[q] *= sc
        for i in range(n):
            gi = g[i]
            ob = out[n + i]
            for q in range(ncol):
                ob[q] += gi * r[q]
