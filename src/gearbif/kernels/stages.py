"""Stage arithmetic of explicit Runge-Kutta pairs (numba, allocation-free).

Both pairs of the package (:mod:`gearbif.kernels.dp5`, :mod:`gearbif.kernels.dop853`)
store their stage derivatives as rows of one array ``K[s, :]`` (and ``KV[s, :, :]``
for the variational matrix) and write their continuous extensions in the same
nested form

.. math::
    y(t + \\theta h) = F_0 + \\theta\\,(F_1 + (1-\\theta)\\,(F_2 + \\theta\\,(F_3
        + (1-\\theta)\\,(F_4 + \\dots)))),

so that one evaluator serves both (5 rows for DP5, 8 for DOP853). One explicit
step and one scaled error sum serve both as well, given the pair's tableau.
"""

from numba import njit

from .codes import C_NFEV, C_NJVP, internal

# reassociation lets LLVM vectorise the sums over stages (no NaN/inf assumptions)
FAST = {"reassoc", "contract", "nsz"}


@njit(cache=True)
def combo(y, h, K, s, a, out):
    """out = y + h sum_{j<s} a[j] K[j]."""
    n = y.shape[0]
    for i in range(n):
        out[i] = 0.0
    for j in range(s):
        c = a[j]
        if c != 0.0:
            for i in range(n):
                out[i] += c * K[j, i]
    for i in range(n):
        out[i] = y[i] + h * out[i]


@njit(cache=True, fastmath=FAST)
def combo_mat(V, h, KV, s, a, out):
    """out = V + sum_{j<s} (h a[j]) KV[j], two stages per pass over the flat arrays.

    The matrices are C-contiguous (the variational matrix and its stages), so
    they are read as flat vectors; pairing the stages halves the passes over
    ``out``, which bound the cost for many columns.
    """
    nm = V.shape[0] * V.shape[1]
    v = V.reshape(nm)
    o = out.reshape(nm)
    kv = KV.reshape(KV.shape[0], nm)
    for i in range(nm):
        o[i] = v[i]
    j = 0
    while j < s:
        c1 = h * a[j]
        if c1 == 0.0:
            j += 1
            continue
        j2 = j + 1
        while j2 < s and a[j2] == 0.0:
            j2 += 1
        r1 = kv[j]
        if j2 < s:
            c2 = h * a[j2]
            r2 = kv[j2]
            for i in range(nm):
                o[i] += c1 * r1[i] + c2 * r2[i]
        else:
            for i in range(nm):
                o[i] += c1 * r1[i]
        j = j2 + 1


@njit(cache=True)
def copy_into(src, dst):
    """dst[:] = src for 1-D arrays of equal length (no shape-checked slice assignment).

    An array-to-slice assignment compiles numba's shape-mismatch error path
    (string formatting), seconds of compile time per kernel for a copy.
    """
    for i in range(src.shape[0]):
        dst[i] = src[i]


@njit(cache=True)
def copy_matrix(src, dst):
    """dst[:, :] = src for 2-D arrays of equal shape (as :func:`copy_into`)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@njit(cache=True)
def dense_eval(F, rows, theta, out):
    """The continuous extension with ``rows`` coefficient rows of F at theta in [0, 1]."""
    th1 = 1.0 - theta
    for i in range(F.shape[1]):
        p = F[rows - 1, i]
        for r in range(rows - 2, 0, -1):
            p = F[r, i] + (th1 if r % 2 == 1 else theta) * p
        out[i] = F[0, i] + theta * p


@internal
def explicit_step(rhs, jvp, args, t, y, mode, h, K, V, KV, with_var, ytmp, ynew, Vtmp, Vnew,
                  counters, A, B, C):
    """One step of the explicit pair (A, B, C) from (t, y) with K[0] = f(t, y).

    With fsal = len(B) stages combined into the new state, fills K[1..fsal]
    (K[fsal] = f(t + h, y_new), first-same-as-last), ``ynew`` and, with the
    variational matrix (``with_var``), KV[1..fsal] and ``Vnew``.
    """
    fsal = B.shape[0]
    for s in range(1, fsal):
        combo(y, h, K, s, A[s], ytmp)
        ts = t + C[s] * h
        if with_var:
            combo_mat(V, h, KV, s, A[s], Vtmp)
            jvp(ts, ytmp, mode, args, Vtmp, KV[s])
        rhs(ts, ytmp, mode, args, K[s])
    combo(y, h, K, fsal, B, ynew)
    if with_var:
        combo_mat(V, h, KV, fsal, B, Vnew)
        jvp(t + h, ynew, mode, args, Vnew, KV[fsal])
        counters[C_NJVP] += fsal
    rhs(t + h, ynew, mode, args, K[fsal])
    counters[C_NFEV] += fsal


@njit(cache=True)
def scaled_error_sumsq_pair(y, ynew, K, V, Vnew, KV, with_var_error, stages, E, E2, rtol, atol):
    """(sums of squares for E and for E2, count) of two error vectors sum_s E[s] K[s], scaled entrywise.

    ``E[j]`` and ``E2[j]`` are the weights of stage ``stages[j]`` (the stages where
    either is nonzero: for finite stages, skipping a zero weight leaves the sum
    the same bit for bit). State entries are scaled by atol_i + rtol max(|y_i|,
    |y_new,i|), entries of the variational matrix (with ``with_var_error``) by
    rtol (1 + max(|V|, |V_new|)), as CVODES' errconS. The factor h is left to
    the caller. Only the first ``len(atol)`` state entries count
    (:func:`gearbif.kernels.rk.integrate`). Both vectors in one pass: one read
    of the stages and one scale per entry (DOP853's 5th- and 3rd-order
    estimates); an empty ``E2`` gives the first sum alone (DP5's one vector),
    the second then 0.
    """
    n = atol.shape[0]
    ns = stages.shape[0]
    pair = E2.shape[0] > 0
    acc = 0.0
    acc2 = 0.0
    for i in range(n):
        e = 0.0
        e2 = 0.0
        for j in range(ns):
            k = K[stages[j], i]
            e += E[j] * k
            if pair:
                e2 += E2[j] * k
        sc = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
        acc += (e / sc) ** 2
        if pair:
            acc2 += (e2 / sc) ** 2
    count = n
    if with_var_error:
        m = V.shape[1]
        for i in range(V.shape[0]):
            for q in range(m):
                e = 0.0
                e2 = 0.0
                for j in range(ns):
                    k = KV[stages[j], i, q]
                    e += E[j] * k
                    if pair:
                        e2 += E2[j] * k
                sc = rtol * (1.0 + max(abs(V[i, q]), abs(Vnew[i, q])))
                acc += (e / sc) ** 2
                if pair:
                    acc2 += (e2 / sc) ** 2
        count += V.shape[0] * m
    return acc, acc2, count
