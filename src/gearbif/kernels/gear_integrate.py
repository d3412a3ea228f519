"""Cached entry points: the generic integrator and Lyapunov kernel specialised to the gear.

The callables are referenced as attributes of the ``gear`` module: numba can
then cache these functions (a dispatcher referenced as a same-module global and
passed on as a value is lowered as a dynamic address, which disables caching).
Their cache key includes the hash of every kernel source
(:mod:`gearbif.kernels.caching`), so an edit of the integrator or of the gear
vector field is never hidden by a stale cache.
"""

from . import gear as gk
from . import lyapunov as ly
from . import rk
from .caching import cached_kernel


@cached_kernel
def integrate_gear(args, t0, t1, y0, mode, V, ctrl, t_out, y_out, mode_out, ev_direction,
                   ev_terminal, ev_t, ev_index, ev_sign, counters):
    """:func:`gearbif.kernels.rk.integrate` with the gear callables fixed (compiled and cached once).

    ``args = (GearArrays, par, work)`` (:mod:`gearbif.kernels.gear`); time in mesh
    cycles tau, state ``[z, dz/dtau]``, ``mode`` the contact states; ``ctrl`` a
    :data:`gearbif.kernels.codes.StepControl` (method, tolerances, limits).
    """
    return rk.integrate(gk.gear_rhs, gk.gear_jvp, gk.gear_events, gk.gear_event_grad,
                        gk.gear_on_event, args, t0, t1, y0, mode, V, ctrl, t_out, y_out,
                        mode_out, ev_direction, ev_terminal, ev_t, ev_index, ev_sign, counters)


@cached_kernel
def benettin_qr_gear(args, t0, transient, y0, mode, Q, chunk, n_chunks, n_discard, ctrl,
                     ev_direction, y_end, log_r, history, y_chunks, counters):
    """:func:`gearbif.kernels.lyapunov.benettin_qr` with the gear callables fixed (cached).

    The same integrator and method as a simulation (``ctrl.method``).
    """
    return ly.benettin_qr(gk.gear_rhs, gk.gear_jvp, gk.gear_events, gk.gear_event_grad,
                          gk.gear_on_event, args, t0, transient, y0, mode, Q, chunk, n_chunks,
                          n_discard, ctrl, ev_direction, y_end, log_r, history, y_chunks,
                          counters)
