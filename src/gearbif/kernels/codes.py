"""Codes shared by the integrator kernels: status, counters, methods, step control.

Nothing here is compiled; the module holds the integer codes that the numba
kernels return or read, the :class:`StepControl` record that carries the
step-size settings into them, and :data:`internal`, the decorator of helpers
that only other kernels call.
"""

from collections import namedtuple

import numpy as np
from numba import njit

# Helpers that only other kernels call (never Python) are not cached by themselves
# (their callers' caches hold their code) and skip the CPython and cfunc wrappers:
# each wrapper is compiled and code-generated again at every level of the call tree
# that links it, seconds of a cold start for nothing. Kernels that take callables
# are cached for function pointers only (kernels.caching).
internal = njit(cache=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)

# status codes (negative: failure)
STATUS_OK = 0
STATUS_TERMINAL_EVENT = 1
STATUS_MAX_STEPS = -1
STATUS_STEP_TOO_SMALL = -2
STATUS_EVENT_OVERFLOW = -3
STATUS_NONFINITE = -4
STATUS_DIVERGED = -5

# counters layout (int64 array of N_COUNTERS, accumulated by every kernel call)
C_NFEV = 0            # right-hand-side evaluations
C_NJVP = 1            # Jacobian-matrix products (one per stage, any number of columns)
C_NSTEP = 2           # accepted steps
C_NREJECT = 3         # rejected steps
C_NEVENT = 4          # events fired (mode changes, terminal events)
C_NEVAL_EVENTS = 5    # evaluations of the event functions
C_NDIP = 6            # crossing pairs found inside one step (an event function dipped through 0)
C_NGRAZE = 7          # interior minima within tolerance of 0 without a crossing (grazing)
N_COUNTERS = 8

# explicit Runge-Kutta pairs (StepControl.method)
METHOD_DP5 = 0        # Dormand-Prince 5(4), order-4 continuous extension (kernels.dp5)
METHOD_DOP853 = 1     # Dormand-Prince 8(5,3), order-7 dense output (kernels.dop853)
METHOD_CODES = {"dp5": METHOD_DP5, "dop853": METHOD_DOP853}

#: Step-size settings of one integration, read by the kernels by field name.
#:
#: method : int64, a ``METHOD_*`` code.
#: rtol : float64, relative tolerance of the local error (RMS norm).
#: atol : (n,) float64, absolute tolerances.
#: h0 : float64, initial step (<= 0: automatic, Hairer II.4).
#: hmax : float64, largest step (<= 0: the whole span).
#: max_steps : int64, accepted steps allowed in the call.
#: y_bound : float64, the state has diverged once some |y_i| exceeds it
#:     (``inf``: only non-finite states count as divergence).
#: var_error : bool, include the variational matrix in the error norm
#:     (scale rtol (1 + |V|), as CVODES' errconS).
#: continuous_field : bool, the vector field is continuous across every event in
#:     exact arithmetic, so the saltation matrix is the identity and is not
#:     applied (it would otherwise be formed from the rounding-level jump of the
#:     computed field, in the coordinates of the state). The variational matrix
#:     may then be carried in other fixed coordinates than the state's
#:     (:mod:`gearbif.model.variational_basis`).
StepControl = namedtuple("StepControl", ["method", "rtol", "atol", "h0", "hmax", "max_steps",
                                         "y_bound", "var_error", "continuous_field"])


def step_control(method, rtol, atol, n, *, h0=0.0, hmax=0.0, max_steps=100_000_000,
                 y_bound=np.inf, var_error=False, continuous_field=False) -> StepControl:
    """A :data:`StepControl` with the exact numba types (one compiled signature).

    ``method`` is a name (``"dp5"``, ``"dop853"``) or a code; ``atol`` a scalar
    or an (n,) array.
    """
    code = METHOD_CODES[method] if isinstance(method, str) else int(method)
    atol_vec = np.ascontiguousarray(np.broadcast_to(np.asarray(atol, dtype=np.float64), (n,)))
    return StepControl(np.int64(code), float(rtol), atol_vec.copy(), float(h0), float(hmax),
                       np.int64(max_steps), float(y_bound), bool(var_error),
                       bool(continuous_field))
