"""Dormand-Prince 5(4) pair: one step, its error estimate and its continuous extension.

The tableau, error estimate and dense output of :func:`gearbif.kernels.rk.integrate`
for ``METHOD_DP5`` (the step itself is :func:`gearbif.kernels.stages.explicit_step`)
(Hairer, Norsett & Wanner, *Solving ODEs I*, II.4-II.6): seven stages with
local extrapolation, the 7th stage f(t + h, y_new) reused as the next step's
first (FSAL), the embedded 4th-order error estimate

.. math:: \\mathrm{err} = \\Big(\\frac1N \\sum_i \\Big(\\frac{h \\sum_s e_s K_{s,i}}
          {atol_i + rtol \\max(|y_i|, |y_{new,i}|)}\\Big)^2\\Big)^{1/2},

and Hairer's 4th-order continuous extension (no extra stage), written in the
nested form of :func:`gearbif.kernels.stages.dense_eval` with 5 rows.

:func:`step`, :func:`error_norm` and :func:`dense_coeffs` have the signatures of
the pair interface of :func:`gearbif.kernels.rk.integrate` (``pair``), shared
with :mod:`gearbif.kernels.dop853` and :mod:`gearbif.kernels.pairs`: the leading
``method`` code is ignored here, the system's callables may be function pointers.
"""

import numpy as np

from .caching import cached_kernel
from .stages import explicit_step, scaled_error_sumsq_pair

N_STAGES = 7          # stage 6 (0-based) is f(t + h, y_new): FSAL
FSAL = 6              # the step is kernels.stages.explicit_step with A, B, C below
DENSE_ROWS = 5
ORDER = 5             # exponent base of the step-size controller

_C = np.array([0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0])
_A = np.zeros((7, 7))
_A[1, 0] = 1.0 / 5.0
_A[2, :2] = (3.0 / 40.0, 9.0 / 40.0)
_A[3, :3] = (44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0)
_A[4, :4] = (19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0)
_A[5, :5] = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0)
_A[6, :6] = (35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0)
_B = _A[6, :6].copy()
assert _B.shape == (FSAL,)          # explicit_step combines len(B) = FSAL stages
_E = np.array([71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
               22.0 / 525.0, -1.0 / 40.0])
_ERR_STAGES = np.flatnonzero(_E != 0.0).astype(np.int64)
_E_NZ = np.ascontiguousarray(_E[_ERR_STAGES])
_NO_SECOND = np.zeros(0)                 # one error vector (scaled_error_sumsq_pair)
_D = np.array([-12715105075.0 / 11282082432.0, 0.0, 87487479700.0 / 32700410799.0,
               -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0,
               -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0])


@cached_kernel
def step(method, rhs, jvp, args, t, y, mode, h, K, V, KV, with_var, ytmp, ynew, Vtmp, Vnew,
         counters):
    """One step (:func:`gearbif.kernels.stages.explicit_step` with this tableau)."""
    explicit_step(rhs, jvp, args, t, y, mode, h, K, V, KV, with_var, ytmp, ynew, Vtmp, Vnew,
                  counters, _A, _B, _C)


@cached_kernel
def error_norm(method, h, y, ynew, K, V, Vnew, KV, with_var_error, rtol, atol):
    """RMS of the scaled local error of the state (and of V with ``with_var_error``)."""
    acc, _, count = scaled_error_sumsq_pair(y, ynew, K, V, Vnew, KV, with_var_error, _ERR_STAGES,
                                            _E_NZ, _NO_SECOND, rtol, atol)
    return abs(h) * np.sqrt(acc / count)


@cached_kernel
def dense_coeffs(method, rhs, args, mode, t, y, ynew, h, K, ytmp, F, counters):
    """Rows 0..4 of the continuous extension (Hairer's rcont1..rcont5); no extra stage."""
    for i in range(y.shape[0]):
        dy = ynew[i] - y[i]
        bspl = h * K[0, i] - dy
        F[0, i] = y[i]
        F[1, i] = dy
        F[2, i] = bspl
        F[3, i] = dy - h * K[FSAL, i] - bspl
        acc = 0.0
        for s in range(N_STAGES):
            acc += _D[s] * K[s, i]
        F[4, i] = h * acc
