"""The gear's entry points: the integrator and the Lyapunov kernel on the gear callables.

:func:`integrate_gear` and :func:`benettin_qr_gear` call the generic kernels
(:func:`gearbif.kernels.rk.integrate`, :func:`gearbif.kernels.lyapunov.benettin_qr`)
with the gear's vector field, Jacobian product and event functions passed as
*function pointers* (numba first-class functions, :class:`GearCallable`): each
kernel is compiled once per machine for the gear's argument types and cached
(:mod:`gearbif.kernels.caching`, keyed on every kernel source), and each gear
callable is compiled once, by itself. Inlining the callables instead (numba
dispatcher arguments) made every level of the integrator's call tree compile
and optimise their code again: a cold start of three quarters of a minute
(``benchmarks/bench_cold_start.py``). A call through a pointer costs nanoseconds;
with the gear arrays passed as one record (:mod:`gearbif.kernels.gear_struct`)
the warm integration is as fast as before.

Runs without variational equations get a Jacobian product that does nothing
(:func:`gearbif.kernels.noop.no_jvp`), so that a simulation never compiles
:func:`gearbif.kernels.gear.gear_jvp`.
"""

from numba import typeof, types
from numba.core.typing.typeof import typeof_impl

from . import gear as gk
from . import noop
from .lyapunov import benettin_qr
from .rk import integrate

_f8 = types.float64
_i8 = types.int64
_v = types.float64[::1]
_iv = types.int64[::1]
_m = types.float64[:, ::1]


class GearCallable(types.WrapperAddressProtocol):
    """A compiled gear kernel as a numba first-class function (its C entry point)."""

    def __init__(self, dispatcher, sig):
        cres = dispatcher.overloads.get(sig.args) or dispatcher.get_compile_result(sig)
        self._address = cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name)
        self._sig = sig
        self.function_type = types.FunctionType(sig)

    def __wrapper_address__(self):
        return self._address

    def signature(self):
        return self._sig


@typeof_impl.register(GearCallable)
def _typeof_gear_callable(val, c):
    return val.function_type      # prebuilt: typing a call argument costs a lookup


def callable_signatures(args_type):
    """Signatures of rhs, jvp, events, event_grad, on_event for gear arguments of ``args_type``."""
    return (types.void(_f8, _v, _iv, args_type, _v),
            types.void(_f8, _v, _iv, args_type, _m, _m),
            types.void(_f8, _v, _iv, args_type, _v),
            types.void(_i8, _f8, _v, _iv, args_type, _v),
            types.void(_i8, _i8, _f8, _v, _iv, args_type))


_CALLABLES = {}


def gear_callables(args, with_jvp: bool):
    """(rhs, jvp, events, event_grad, on_event) of the gear for ``args`` as function pointers.

    Compiled (or loaded from the cache) on first use per argument type;
    ``with_jvp=False`` gives :func:`gearbif.kernels.noop.no_jvp` for the Jacobian product.
    """
    args_type = typeof(args)
    key = (args_type, bool(with_jvp))
    hit = _CALLABLES.get(key)
    if hit is None:
        jvp = gk.gear_jvp if with_jvp else noop.no_jvp
        fns = (gk.gear_rhs, jvp, gk.gear_events, gk.gear_event_grad, gk.gear_on_event)
        sigs = callable_signatures(args_type)
        for fn, sig in zip(fns, sigs):
            fn.compile(sig.args)
        hit = _CALLABLES[key] = tuple(GearCallable(fn, sig) for fn, sig in zip(fns, sigs))
    return hit


def integrate_gear(args, t0, t1, y0, mode, V, ctrl, t_out, y_out, mode_out, ev_direction,
                   ev_terminal, ev_t, ev_index, ev_sign, counters):
    """:func:`gearbif.kernels.rk.integrate` on the gear callables (compiled and cached once).

    ``args = (GearArraysStruct, par, work)`` (:meth:`gearbif.model.gear_model.GearModel.args`);
    time in mesh cycles tau, state ``[z, dz/dtau]``, ``mode`` the contact states;
    ``ctrl`` a :data:`gearbif.kernels.codes.StepControl` (method, tolerances, limits).
    """
    return integrate(*gear_callables(args, V.shape[1] > 0), args, t0, t1, y0, mode, V, ctrl,
                     t_out, y_out, mode_out, ev_direction, ev_terminal, ev_t, ev_index, ev_sign,
                     counters)


def benettin_qr_gear(args, t0, transient, y0, mode, Q, chunk, n_chunks, n_discard, ctrl,
                     ev_direction, y_end, log_r, history, y_chunks, counters):
    """:func:`gearbif.kernels.lyapunov.benettin_qr` on the gear callables (cached once).

    The same integrator and method as a simulation (``ctrl.method``).
    """
    return benettin_qr(*gear_callables(args, True), args, t0, transient, y0, mode, Q, chunk,
                       n_chunks, n_discard, ctrl, ev_direction, y_end, log_r, history, y_chunks,
                       counters)
