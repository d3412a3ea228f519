"""The integrator for user systems, compiled once for all of them (first-class functions).

:func:`integrate_user` is :func:`gearbif.kernels.rk.integrate` with the
system's callables passed as numba *first-class function values* of the fixed
signatures below instead of being inlined: the kernel is compiled once per
machine (cached, keyed on the kernel sources by :mod:`gearbif.kernels.caching`)
and every user system only compiles its own small functions, declared with
these signatures (the generated modules of :mod:`gearbif.systems`). A call
through a function pointer costs a few nanoseconds more than an inlined one.

``args`` is the float64 parameter array p of the system.
"""

from numba import typeof, types

from . import pairs, rk
from .caching import cached_kernel
from .codes import step_control

__all__ = ["integrate_user", "RHS_SIG", "JVP_SIG", "EVENTS_SIG", "EVENT_GRAD_SIG",
           "ON_EVENT_SIG", "RESET_SIG", "RESET_JAC_SIG", "integrator", "argument_types"]

_f8 = types.float64
_i8 = types.int64
_v = types.float64[::1]
_m = types.float64[:, ::1]
_iv = types.int64[::1]

#: ``rhs(t, y, mode, p, out)``
RHS_SIG = types.void(_f8, _v, _iv, _v, _v)
#: ``jvp(t, y, mode, p, V, out)``
JVP_SIG = types.void(_f8, _v, _iv, _v, _m, _m)
#: ``events(t, y, mode, p, out)``
EVENTS_SIG = types.void(_f8, _v, _iv, _v, _v)
#: ``event_grad(i, t, y, mode, p, grad)``
EVENT_GRAD_SIG = types.void(_i8, _f8, _v, _iv, _v, _v)
#: ``on_event(i, direction, t, y, mode, p)``
ON_EVENT_SIG = types.void(_i8, _i8, _f8, _v, _iv, _v)
#: ``reset(i, t, y, p, out)`` (called by the Python driver at an impact)
RESET_SIG = types.void(_i8, _f8, _v, _v, _v)
#: ``reset_jacobian(i, t, y, p, out)`` with out (n, n)
RESET_JAC_SIG = types.void(_i8, _f8, _v, _v, _m)

_FN = types.FunctionType


@cached_kernel
def integrate_user(rhs, jvp, events, event_grad, on_event, args, t0, t1, y0, mode, V, ctrl,
                   t_out, y_out, mode_out, ev_direction, ev_terminal, ev_t, ev_index, ev_sign,
                   counters):
    """:func:`gearbif.kernels.rk.integrate` with function-pointer callables (one compilation)."""
    return rk.integrate(rhs, jvp, events, event_grad, on_event, args, t0, t1, y0, mode, V, ctrl,
                        t_out, y_out, mode_out, ev_direction, ev_terminal, ev_t, ev_index,
                        ev_sign, counters, (pairs.step, pairs.error_norm, pairs.dense_coeffs))


def argument_types():
    """The one signature of :func:`integrate_user` (function types, then the arrays)."""
    ctrl = typeof(step_control("dp5", 1e-10, 1e-12, 1))
    bv = types.bool_[::1]
    im = types.int64[:, ::1]
    return (_FN(RHS_SIG), _FN(JVP_SIG), _FN(EVENTS_SIG), _FN(EVENT_GRAD_SIG), _FN(ON_EVENT_SIG),
            _v, _f8, _f8, _v, _iv, _m, ctrl, _v, _m, im, _iv, bv, _v, _iv, _iv, _iv)


def integrator():
    """:func:`integrate_user` compiled (or loaded from the cache) for its one signature.

    Further compilation is disabled: a dispatcher passed as a callable is
    converted to its first-class function value instead of specialising the
    kernel for it.
    """
    if not integrate_user.overloads:
        integrate_user.compile(argument_types())
        integrate_user.disable_compile()
    return integrate_user
