"""The Runge-Kutta pair of an integration chosen at run time, and the pairs' constants.

:func:`gearbif.kernels.rk.integrate` takes the pair as three callables of one
interface, ``(step, error_norm, dense_coeffs)`` of :mod:`gearbif.kernels.dp5` or
:mod:`gearbif.kernels.dop853`. Passed as function pointers (the gear's entry
points, :mod:`gearbif.kernels.gear_integrate`), only the pair in use is compiled
and the integrator itself is compiled once for both. :data:`BOTH` is the pair
that branches on the ``method`` code (both pairs compiled in): :func:`step`,
:func:`error_norm` and :func:`dense_coeffs` of this module.
"""

import warnings

from numba.core.errors import NumbaExperimentalFeatureWarning

from . import dop853, dp5
from .codes import METHOD_DOP853, METHOD_DP5, internal

# numba flags first-class functions as experimental whenever it unifies their types
# (unpacking a pair's three functions): a notice printed at every compilation otherwise
warnings.filterwarnings("ignore", message=".*First-class function type feature is experimental",
                        category=NumbaExperimentalFeatureWarning)


@internal
def step(method, rhs, jvp, args, t, y, mode, h, K, V, KV, with_var, ytmp, ynew, Vtmp, Vnew,
         counters):
    """The step of the pair ``method``."""
    if method == METHOD_DP5:
        dp5.step(method, rhs, jvp, args, t, y, mode, h, K, V, KV, with_var, ytmp, ynew, Vtmp,
                 Vnew, counters)
    else:
        dop853.step(method, rhs, jvp, args, t, y, mode, h, K, V, KV, with_var, ytmp, ynew,
                    Vtmp, Vnew, counters)


@internal
def error_norm(method, h, y, ynew, K, V, Vnew, KV, with_var_error, rtol, atol):
    """The error norm of the pair ``method``."""
    if method == METHOD_DP5:
        return dp5.error_norm(method, h, y, ynew, K, V, Vnew, KV, with_var_error, rtol, atol)
    return dop853.error_norm(method, h, y, ynew, K, V, Vnew, KV, with_var_error, rtol, atol)


@internal
def dense_coeffs(method, rhs, args, mode, t, y, ynew, h, K, ytmp, F, counters):
    """The continuous-extension coefficients of the pair ``method``."""
    if method == METHOD_DP5:
        dp5.dense_coeffs(method, rhs, args, mode, t, y, ynew, h, K, ytmp, F, counters)
    else:
        dop853.dense_coeffs(method, rhs, args, mode, t, y, ynew, h, K, ytmp, F, counters)


@internal
def constants(method):
    """(FSAL stage, dense rows, order, smallest and largest step factor) of a METHOD_* code."""
    if method == METHOD_DP5:
        return dp5.FSAL, dp5.DENSE_ROWS, dp5.ORDER, 0.2, 10.0
    return dop853.FSAL, dop853.DENSE_ROWS, dop853.ORDER, 1.0 / 3.0, 6.0


#: the modules whose (step, error_norm, dense_coeffs) form a pair, by METHOD_* code
PAIR_MODULES = {METHOD_DP5: dp5, METHOD_DOP853: dop853}


#: the pair chosen at run time by ``ctrl.method`` (for callers that pass dispatchers)
BOTH = (step, error_norm, dense_coeffs)
