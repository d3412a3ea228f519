"""The numba types of the gear kernels' calls, computed from signatures alone.

A cold start compiles the integrator in a second process
(:mod:`gearbif.kernels.compile_ahead`) before any of the gear callables it
takes as function pointers exists (:mod:`gearbif.kernels.gear_integrate`):
it needs the very argument types numba would derive from the call. They are
computed here from the callables' signatures and the kinds of the arrays the
callers pass; ``tests/kernels/test_compile_ahead.py`` checks them against the
specialisations the calls compile.
"""

import numpy as np
from numba import typeof, types
from numba.core.typing.typeof import Purpose

_f8 = types.float64
_i8 = types.int64
_b = types.boolean
_v = types.float64[::1]
_iv = types.int64[::1]
_m = types.float64[:, ::1]
_m_i = types.int64[:, ::1]
_t3 = types.float64[:, :, ::1]


def system_signatures(args_type):
    """Signatures of rhs, jvp, events, event_grad, on_event for gear arguments of ``args_type``."""
    return (types.void(_f8, _v, _iv, args_type, _v),
            types.void(_f8, _v, _iv, args_type, _m, _m),
            types.void(_f8, _v, _iv, args_type, _v),
            types.void(_i8, _f8, _v, _iv, args_type, _v),
            types.void(_i8, _i8, _f8, _v, _iv, args_type))


def pair_signatures(args_type):
    """Signatures of a pair's step, error_norm and dense_coeffs (:mod:`gearbif.kernels.pairs`)."""
    rhs_t, jvp_t = (types.FunctionType(s) for s in system_signatures(args_type)[:2])
    return (types.void(_i8, rhs_t, jvp_t, args_type, _f8, _v, _iv, _f8, _m, _m, _t3, _b, _v,
                       _v, _m, _m, _iv),
            _f8(_i8, _f8, _v, _v, _m, _m, _m, _t3, _b, _f8, _v),
            types.void(_i8, rhs_t, args_type, _iv, _f8, _v, _v, _f8, _m, _v, _m, _iv))


def _ready_types(args, arg_values):
    """numba types of a call of the integrator: the gear callables, ``arg_values``, the pair.

    What numba's dispatcher computes for the call once the pointers exist
    (:func:`gearbif.kernels.gear_integrate._typeof_function_pointer`), computed from the signatures alone, so
    that :mod:`gearbif.kernels.compile_ahead` can start before they are compiled.
    """
    args_type = typeof(args)
    system = tuple(types.FunctionType(s) for s in system_signatures(args_type))
    pair = types.BaseTuple.from_types(
        tuple(types.FunctionType(s) for s in pair_signatures(args_type)), tuple)
    values = tuple(typeof(x, Purpose.argument) for x in arg_values)
    return system + (args_type,) + values + (pair,)


#: The integrator's return type, ``(t_end, y_end, status, n_events)``: with it the type of
#: the integrator as a function pointer is known before it is compiled
#: (:func:`gearbif.kernels.gear_integrate._prepare`).
INTEGRATE_RETURN = types.Tuple((_f8, _v, _i8, _i8))


def integrator_type(ready_types):
    """numba type of the integrator as a function pointer for the argument types ``ready_types``."""
    return types.FunctionType(INTEGRATE_RETURN(*ready_types))


def _benettin_types(ready_types):
    """Argument types of :func:`gearbif.kernels.gear_integrate.benettin_qr_gear`'s kernel call, from the integrator's.

    The integrator as a pointer (:func:`integrator_type`), the gear callables and
    args, the kernel's own arguments as its callers pass them (Python floats and
    ints, contiguous arrays; ``ctrl`` of the integrator's type), the pair.
    """
    # ready_types: the five callables, args, then t0, t1, y0, mode, V, ctrl, ... and the pair
    ctrl = ready_types[6 + 5]
    own = (_f8, _f8, _v, _iv, _m, _f8, _i8, _i8, ctrl, _iv, _v, _m, _m, _m, _iv)
    return (integrator_type(ready_types),) + ready_types[:6] + own + ready_types[-1:]


def _tangent_kernel_types(ready_types):
    """Argument types of :func:`gearbif.kernels.lyapunov.benettin_tangent`'s call, from the integrator's (as
    :func:`_benettin_types`; the tangent callables have the gear callables' types)."""
    ctrl = ready_types[6 + 5]
    own = (_f8, _v, _iv, _f8, _i8, _i8, ctrl, _iv, _m, _m, _m, _iv)
    return (integrator_type(ready_types),) + ready_types[:6] + own + ready_types[-1:]


def _transition_types(ready_types):
    """Argument types of :func:`gearbif.kernels.transition.transition_run`'s call, from the
    integrator's (as :func:`_tangent_kernel_types`)."""
    ctrl = ready_types[6 + 5]
    _b1 = types.boolean[::1]
    _b2 = types.boolean[:, ::1]
    _t4 = types.float64[:, :, :, ::1]
    own = (_t4, _t3, _b2, _m_i, _i8, _v, _iv, _f8, _f8, _i8, _v, _i8, _m, _m_i, _f8, ctrl,
           _iv, _b1, _v, _iv, _iv, _i8, _i8, _iv, _i8, _iv)
    return (integrator_type(ready_types),) + ready_types[:6] + own + ready_types[-1:]


def sample_kernel_types(args_type):
    """Argument types of ``mesh_quantities`` and ``event_values`` (:mod:`gearbif.kernels.gear`)
    as :func:`gearbif.integrate.simulate.mesh_quantities` and the grazing search call them."""
    return ((_v, _m, _m_i, args_type, _m, _m, _m), (_v, _m, _m_i, args_type, _m))


def _probe_values(y0, mode, ctrl, ev_direction, counters):
    """Arguments of the kinds :func:`gearbif.kernels.gear_integrate.integrate_gear` passes (after ``args``, before the pair).

    :func:`gearbif.kernels.lyapunov.benettin_qr` calls the integrator with arrays of
    the same kinds, so one compiled integrator serves flows and the Lyapunov kernel.
    """
    n = y0.shape[0]
    return (0.0, 0.0, np.empty(n), mode, np.empty((n, 0)), ctrl, np.empty(0), np.empty((0, n)),
            np.empty((0, mode.shape[0]), dtype=np.int64), ev_direction,
            np.zeros(ev_direction.shape[0], dtype=np.bool_), np.empty(0),
            np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), counters)
