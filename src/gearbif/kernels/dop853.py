"""Dormand-Prince 8(5,3) pair (DOP853): one step, its error estimate and its dense output.

The tableau, error estimate and dense output of :func:`gearbif.kernels.rk.integrate`
for ``METHOD_DOP853`` (the step itself is :func:`gearbif.kernels.stages.explicit_step`)
(Hairer, Norsett & Wanner, *Solving ODEs I*, II.5 and II.10; Hairer's
``dop853.f``): the explicit 8th-order pair of Dormand & Prince with 12 stages,
the 13th stage f(t + h, y_new) reused as the next step's first (FSAL). The
error is the combined estimator

.. math:: \\mathrm{err} = |h| \\frac{\\|e_5\\|^2}{\\sqrt{N(\\|e_5\\|^2 + 0.01 \\|e_3\\|^2)}},

with the scaled 5th- and 3rd-order error vectors e_5, e_3 (scale
atol + rtol max(|y|, |y_new|); V entries rtol (1 + |V|) with ``var_error``).

The dense output of order 7 costs three extra stages (computed only when a
step needs it: output samples, event location); it is written in the nested
form of :func:`gearbif.kernels.stages.dense_eval` with 8 rows.

The coefficients are scipy's published tables
(``scipy.integrate._ivp.dop853_coefficients``), frozen by numba as constants.
That table module needs only numpy; it is loaded by itself, because importing
the package ``scipy.integrate`` costs about a second at every start.

:func:`step`, :func:`error_norm` and :func:`dense_coeffs` have the signatures of
the pair interface of :func:`gearbif.kernels.rk.integrate` (``pair``, see
:mod:`gearbif.kernels.dp5`).
"""

import importlib.util
import os
import sys

import numpy as np

from .caching import cached_kernel
from .codes import C_NFEV
from .stages import combo, explicit_step, scaled_error_sumsq_pair



def _scipy_tableau():
    """scipy's DOP853 coefficient module, without importing ``scipy.integrate``."""
    name = "scipy.integrate._ivp.dop853_coefficients"
    if name in sys.modules:
        return sys.modules[name]
    scipy_spec = importlib.util.find_spec("scipy")
    path = os.path.join(os.path.dirname(scipy_spec.origin), "integrate", "_ivp",
                        "dop853_coefficients.py")
    if not os.path.isfile(path):                     # another layout: the ordinary import
        from scipy.integrate._ivp import dop853_coefficients
        return dop853_coefficients
    spec = importlib.util.spec_from_file_location("_gearbif_dop853_coefficients", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_dc = _scipy_tableau()
N_STAGES = 12                       # stages of the step; stage 12 = FSAL f(t+h, y_new)
FSAL = 12
N_STAGES_EXTENDED = 16              # + 3 extra stages for the dense output
DENSE_ROWS = 8
ORDER = 8                           # exponent base of the step-size controller
_A = np.ascontiguousarray(_dc.A, dtype=np.float64)          # (16, 16)
_B = np.ascontiguousarray(_dc.B, dtype=np.float64)          # (12,)
_C = np.ascontiguousarray(_dc.C, dtype=np.float64)          # (16,)
_E3 = np.ascontiguousarray(_dc.E3, dtype=np.float64)        # (13,)
_E5 = np.ascontiguousarray(_dc.E5, dtype=np.float64)        # (13,)
_D = np.ascontiguousarray(_dc.D, dtype=np.float64)          # (4, 16)
assert _A.shape == (16, 16) and _D.shape == (4, 16) and _E5.shape == (13,)
assert _B.shape == (FSAL,)          # explicit_step combines len(B) = FSAL stages
_ERR_STAGES = np.flatnonzero((_E5 != 0.0) | (_E3 != 0.0)).astype(np.int64)   # 8 of 13
_E5_NZ = np.ascontiguousarray(_E5[_ERR_STAGES])
_E3_NZ = np.ascontiguousarray(_E3[_ERR_STAGES])


@cached_kernel
def step(method, rhs, jvp, args, t, y, mode, h, K, V, KV, with_var, ytmp, ynew, Vtmp, Vnew,
         counters):
    """One step (:func:`gearbif.kernels.stages.explicit_step` with this tableau)."""
    explicit_step(rhs, jvp, args, t, y, mode, h, K, V, KV, with_var, ytmp, ynew, Vtmp, Vnew,
                  counters, _A, _B, _C)


@cached_kernel
def error_norm(method, h, y, ynew, K, V, Vnew, KV, with_var_error, rtol, atol):
    """The combined 5th/3rd-order error norm of the state (and of V with ``with_var_error``)."""
    s5, s3, count = scaled_error_sumsq_pair(y, ynew, K, V, Vnew, KV, with_var_error, _ERR_STAGES,
                                            _E5_NZ, _E3_NZ, rtol, atol)
    if s5 == 0.0 and s3 == 0.0:
        return 0.0
    return abs(h) * s5 / np.sqrt((s5 + 0.01 * s3) * count)


@cached_kernel
def dense_coeffs(method, rhs, args, mode, t, y, ynew, h, K, ytmp, F, counters):
    """Three extra stages, then the order-7 polynomial: F[0] = y, F[1..7] (dop853.f's rcont)."""
    n = y.shape[0]
    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
        combo(y, h, K, s, _A[s], ytmp)
        rhs(t + _C[s] * h, ytmp, mode, args, K[s])
    counters[C_NFEV] += N_STAGES_EXTENDED - N_STAGES - 1
    for i in range(n):
        dy = ynew[i] - y[i]
        F[0, i] = y[i]
        F[1, i] = dy
        F[2, i] = h * K[0, i] - dy
        F[3, i] = 2.0 * dy - h * (K[FSAL, i] + K[0, i])
        for r in range(4):
            acc = 0.0
            for s in range(N_STAGES_EXTENDED):
                acc += _D[r, s] * K[s, i]
            F[4 + r, i] = h * acc
