"""The gear's entry points: the integrator and the Lyapunov kernel on the gear callables.

:func:`integrate_gear` and :func:`benettin_qr_gear` call the generic kernels
(:func:`gearbif.kernels.rk.integrate`, :func:`gearbif.kernels.lyapunov.benettin_qr`)
with the gear's vector field, Jacobian product and event functions, and the
Runge-Kutta pair of ``ctrl.method``, passed as *function pointers* (numba
first-class functions, :class:`FunctionPointer`). So each kernel is compiled
once per machine for the gear's argument types, for both pairs, and cached
(:mod:`gearbif.kernels.caching`, keyed on every kernel source); each gear
callable and each pair is compiled once, by itself, when first used. Passed as
dispatchers instead, the callables were inlined into every level of the
integrator's call tree, which numba and LLVM then compiled again at each level:
a cold start of three quarters of a minute (``benchmarks/bench_cold_start.py``).
A call through a pointer costs nanoseconds; with the gear arrays passed as one
record (:mod:`gearbif.kernels.gear_struct`) the warm integration is as fast as
before, with bit-identical steps.

Runs without variational equations get a Jacobian product that does nothing
(:func:`gearbif.kernels.noop.no_jvp`), so that a simulation never compiles
:func:`gearbif.kernels.gear.gear_jvp`.
"""

import numpy as np
from numba import typeof, types
from numba.core.typing.typeof import typeof_impl

from . import gear as gk
from . import noop
from .lyapunov import benettin_qr
from .pairs import PAIR_MODULES
from .rk import integrate

_f8 = types.float64
_i8 = types.int64
_b = types.boolean
_v = types.float64[::1]
_iv = types.int64[::1]
_m = types.float64[:, ::1]
_t3 = types.float64[:, :, ::1]


class FunctionPointer(types.WrapperAddressProtocol):
    """A compiled kernel as a numba first-class function: its C entry point and signature."""

    def __init__(self, dispatcher, sig):
        dispatcher.compile(sig.args)           # or loaded from the cache
        cres = dispatcher.overloads[sig.args]
        self._address = cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name)
        self._sig = sig
        self.function_type = types.FunctionType(sig)

    def __wrapper_address__(self):
        return self._address

    def signature(self):
        return self._sig


@typeof_impl.register(FunctionPointer)
def _typeof_function_pointer(val, c):
    return val.function_type      # prebuilt: typing a call argument costs a lookup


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


_POINTERS = {}


def _pointers(key, make):
    hit = _POINTERS.get(key)
    if hit is None:
        hit = _POINTERS[key] = make()
    return hit


def gear_callables(args, with_jvp: bool):
    """(rhs, jvp, events, event_grad, on_event) of the gear for ``args`` as function pointers.

    Compiled (or loaded from the cache) on first use per argument type;
    ``with_jvp=False`` gives :func:`gearbif.kernels.noop.no_jvp` for the Jacobian product.
    """
    args_type = typeof(args)

    def make():
        jvp = gk.gear_jvp if with_jvp else noop.no_jvp
        fns = (gk.gear_rhs, jvp, gk.gear_events, gk.gear_event_grad, gk.gear_on_event)
        return tuple(FunctionPointer(f, s) for f, s in zip(fns, system_signatures(args_type)))
    return _pointers(("system", args_type, bool(with_jvp)), make)


def gear_pair(args, method: int):
    """(step, error_norm, dense_coeffs) of the pair ``method`` (a METHOD_* code) as pointers."""
    args_type = typeof(args)

    def make():
        mod = PAIR_MODULES[int(method)]
        fns = (mod.step, mod.error_norm, mod.dense_coeffs)
        return tuple(FunctionPointer(f, s) for f, s in zip(fns, pair_signatures(args_type)))
    return _pointers(("pair", args_type, int(method)), make)


def integrate_gear(args, t0, t1, y0, mode, V, ctrl, t_out, y_out, mode_out, ev_direction,
                   ev_terminal, ev_t, ev_index, ev_sign, counters):
    """:func:`gearbif.kernels.rk.integrate` on the gear callables (compiled and cached once).

    ``args = GearArgs(record, par, work)`` (:meth:`gearbif.model.gear_model.GearModel.args`);
    time in mesh cycles tau, state ``[z, dz/dtau]``, ``mode`` the contact states;
    ``ctrl`` a :data:`gearbif.kernels.codes.StepControl` (method, tolerances, limits).
    """
    return integrate(*gear_callables(args, V.shape[1] > 0), args, t0, t1, y0, mode, V, ctrl,
                     t_out, y_out, mode_out, ev_direction, ev_terminal, ev_t, ev_index, ev_sign,
                     counters, gear_pair(args, ctrl.method))


def _integrator_pointer(system, args, y0, mode, ctrl, ev_direction, counters, pair):
    """:func:`gearbif.kernels.rk.integrate` for the gear as a function pointer (compiled once).

    Its argument types are those of :func:`integrate_gear`'s calls (the arrays that
    :func:`gearbif.kernels.lyapunov.benettin_qr` allocates are of the same kinds).
    """
    n = y0.shape[0]
    probe = (*system, args, 0.0, 0.0, np.empty(n), mode, np.empty((n, 0)), ctrl, np.empty(0),
             np.empty((0, n)), np.empty((0, mode.shape[0]), dtype=np.int64), ev_direction,
             np.zeros(ev_direction.shape[0], dtype=np.bool_), np.empty(0),
             np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), counters, pair)
    arg_types = tuple(typeof(x) for x in probe)

    def make():
        integrate.compile(arg_types)
        return FunctionPointer(integrate, integrate.overloads[arg_types].signature)
    return _pointers(("integrate", arg_types), make)


def benettin_qr_gear(args, t0, transient, y0, mode, Q, chunk, n_chunks, n_discard, ctrl,
                     ev_direction, y_end, log_r, history, y_chunks, counters):
    """:func:`gearbif.kernels.lyapunov.benettin_qr` on the gear callables (cached once).

    The same integrator, compiled once for flows and this kernel, and the same
    method as a simulation (``ctrl.method``).
    """
    system = gear_callables(args, True)
    pair = gear_pair(args, ctrl.method)
    integrator = _integrator_pointer(system, args, y0, mode, ctrl, ev_direction, counters, pair)
    return benettin_qr(integrator, *system, args, t0, transient, y0, mode, Q, chunk, n_chunks,
                       n_discard, ctrl, ev_direction, y_end, log_r, history, y_chunks, counters,
                       pair)
