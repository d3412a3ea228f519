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
(:func:`gearbif.kernels.noop.no_jvp`), so that a simulation never compiles a
Jacobian product; runs with one tangent vector get the one-column product
(``jvp_one``), runs with more the many-column one, each compiled only when used.
The largest Lyapunov exponent of a full model (one tangent vector, the
verdicts' evidence) carries its vector in the state instead
(:func:`tangent_callables`, :mod:`gearbif.kernels.gear_tangent`): the same
integrator, the same trajectory bit for bit, 0.60-0.68 times the time.
"""

import numpy as np
from numba import typeof, types
from numba.core.typing.typeof import typeof_impl

from . import compile_ahead
from . import gear as gk
from . import noop
from .lyapunov import benettin_qr, benettin_tangent
from .codes import N_COUNTERS, step_control
from .gear_signatures import (INTEGRATE_RETURN, _benettin_types, _probe_values,  # noqa: F401
                              _ready_types, _tangent_kernel_types, _transition_types,
                              integrator_type,
                              pair_signatures, sample_kernel_types, system_signatures)
from .pairs import PAIR_MODULES
from .rk import integrate
from .transition import transition_run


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


class PointerTuple(tuple):
    """A tuple of :class:`FunctionPointer` whose numba type is computed once.

    numba types a plain tuple of first-class functions at every call by unifying
    its members' function types (a warning object built each time): half a
    millisecond per kernel call, as long as a short flow itself.
    """

    __slots__ = ()


_TUPLE_TYPES = {}       # id(PointerTuple) -> (the tuple, its numba type); the tuples are kept


@typeof_impl.register(PointerTuple)
def _typeof_pointer_tuple(val, c):
    hit = _TUPLE_TYPES.get(id(val))
    if hit is None or hit[0] is not val:
        hit = _TUPLE_TYPES[id(val)] = (val, types.BaseTuple.from_types(
            tuple(x.function_type for x in val), tuple))
    return hit[1]


_POINTERS = {}


def _pointers(key, make):
    hit = _POINTERS.get(key)
    if hit is None:
        hit = _POINTERS[key] = make()
    return hit


def gear_callables(args, jvp_columns: int, args_type=None, modal: bool = False):
    """(rhs, jvp, events, event_grad, on_event) of the gear for ``args`` as function pointers.

    Compiled (or loaded from the cache) on first use per argument type and model
    kind (:func:`gearbif.kernels.gear.kernels_for`). The Jacobian product is the
    one for ``jvp_columns`` tangent columns: for 0,
    :func:`gearbif.kernels.noop.no_jvp`; for 1, the one-column product
    (``jvp_one``, a Lyapunov run with one vector); for more, the many-column
    one, or with ``modal`` the product in modal coordinates
    (:func:`gearbif.kernels.gear.jvp_modal_full`; the variational matrix is then
    in those coordinates). ``args_type`` is ``typeof(args)`` when the caller has it.
    """
    args_type = typeof(args) if args_type is None else args_type
    kind = gk.kernels_for(args)
    columns = min(int(jvp_columns), 2)
    modal = _modal_product(kind, columns, modal)

    def make():
        return PointerTuple(FunctionPointer(f, s) for f, s in
                            zip(_gear_system(kind, columns, modal), system_signatures(args_type)))
    return _pointers(("system", args_type, columns, kind is gk.CONDENSED, modal), make)


def _modal_product(kind, columns: int, modal: bool) -> bool:
    """Whether the call takes the modal product (many columns, a kind that has one)."""
    if not modal or columns < 2:
        return False
    if kind.jvp_modal is None:
        raise ValueError("modal Jacobian product: the model condenses coordinates")
    return True


def gear_pair(args, method: int, args_type=None):
    """(step, error_norm, dense_coeffs) of the pair ``method`` (a METHOD_* code) as pointers."""
    args_type = typeof(args) if args_type is None else args_type

    def make():
        mod = PAIR_MODULES[int(method)]
        fns = (mod.step, mod.error_norm, mod.dense_coeffs)
        return PointerTuple(FunctionPointer(f, s) for f, s in zip(fns, pair_signatures(args_type)))
    return _pointers(("pair", args_type, int(method)), make)


_PREPARED = set()


def _system_kernels(fns, args_type):
    """(dispatcher, argument types) of the five callables ``fns`` (rhs, jvp, events, ...)."""
    return [(f, s.args) for f, s in zip(fns, system_signatures(args_type))]


def _gear_system(kind, columns, modal=False):
    """The five gear callables of model kind ``kind`` with the product for ``columns``
    (``modal``: the many-column product in modal coordinates)."""
    jvp = (noop.no_jvp, kind.jvp_one, kind.jvp_modal if modal else kind.jvp)[min(int(columns), 2)]
    return (kind.rhs, jvp, kind.events, kind.event_grad, kind.on_event)


def _tangent_system(kind):
    """The five callables of a flow with one tangent vector in the state (full models)."""
    from . import gear_tangent as gt

    return (gt.rhs_tangent_full, noop.no_jvp, kind.events, kind.event_grad,
            gt.on_event_tangent_full)


def _lyapunov_kernels(kind, args_type, ready, kernel, columns=1):
    """A Lyapunov kernel and the callables it takes, as (dispatcher, argument types).

    ``kernel``: "tangent" (one vector in the state, :func:`benettin_tangent`) or
    "matrix" (:func:`benettin_qr` with the Jacobian product of ``columns`` columns).
    """
    if kernel == "tangent":
        return (_system_kernels(_tangent_system(kind), args_type)
                + [(benettin_tangent, _tangent_kernel_types(ready))])
    return (_system_kernels(_gear_system(kind, columns), args_type)
            + [(benettin_qr, _benettin_types(ready))])


#: What a cold first call compiles while the second process compiles the integrator
#: (:func:`_prepare`) unless :func:`compile_while_waiting` chooses otherwise.
DEFAULT_COLD_EXTRAS = frozenset({"monodromy_product", "lyapunov", "mesh_quantities"})
#: Every name :func:`compile_while_waiting` takes.
COLD_EXTRAS = DEFAULT_COLD_EXTRAS | {"jacobian_product", "lyapunov_spectrum", "event_values",
                                     "transition"}
_COLD_EXTRAS = set(DEFAULT_COLD_EXTRAS)


def compile_while_waiting(*kernels: str) -> None:
    """Choose what a cold start compiles while it waits for the integrator (:func:`_prepare`).

    ``"monodromy_product"`` (the many-column product the monodromies of
    shooting and continuation take: in modal coordinates where the model has
    them, :func:`monodromy_in_modal`), ``"lyapunov"`` (the one-vector Lyapunov
    kernel and its callables: the verdicts' evidence) and ``"mesh_quantities"``
    (the mesh deflections and forces of every simulation's samples) by default;
    ``"jacobian_product"`` the many-column product in the state's coordinates;
    ``"lyapunov_spectrum"`` the kernel of several exponents (with
    ``"jacobian_product"``: ``gearbif lyapunov``); ``"event_values"`` the
    grazing search's (continuation); ``"transition"`` the transition path's loop
    (:func:`gearbif.kernels.transition.transition_run`; its tables need
    ``"jacobian_product"``). A command passes what it calls, so that its
    own cold start is not lengthened by kernels it never calls.
    """
    unknown = set(kernels) - COLD_EXTRAS
    if unknown:
        raise ValueError(f"compile_while_waiting: unknown kernels {sorted(unknown)}")
    _COLD_EXTRAS.clear()
    _COLD_EXTRAS.update(kernels)


def monodromy_in_modal(args) -> bool:
    """True when the monodromies of ``args`` take the modal product: a model without
    condensed coordinates whose arrays carry the basis (:mod:`gearbif.model.variational_basis`)."""
    return gk.kernels_for(args) is gk.FULL and args[0].modal_stiffness.shape[0] > 0


def _cold_kernels(args, args_type, ready, columns, method, lyapunov, modal=False):
    """Every kernel a cold first call compiles, as (dispatcher, argument types), longest
    compile first (:data:`COMPILE_SECONDS`): the call's own callables and pair, and
    :func:`compile_while_waiting`'s choice."""
    kind = gk.kernels_for(args)
    mod = PAIR_MODULES[int(method)]
    jobs = _system_kernels(_gear_system(kind, columns, modal), args_type)
    jobs += list(zip((mod.step, mod.error_norm, mod.dense_coeffs),
                     (s.args for s in pair_signatures(args_type))))
    samples, events = sample_kernel_types(args_type)
    if "mesh_quantities" in _COLD_EXTRAS:
        jobs.append((kind.mesh_quantities, samples))
    if "event_values" in _COLD_EXTRAS:
        jobs.append((kind.event_values, events))
    one_vector = "tangent" if kind is gk.FULL else "matrix"
    if "lyapunov" in _COLD_EXTRAS:
        jobs += _lyapunov_kernels(kind, args_type, ready, one_vector)
    if lyapunov is not None and not ("lyapunov" in _COLD_EXTRAS and lyapunov == one_vector):
        jobs += _lyapunov_kernels(kind, args_type, ready, lyapunov, max(columns, 1))
    if "lyapunov_spectrum" in _COLD_EXTRAS:
        jobs += _lyapunov_kernels(kind, args_type, ready, "matrix", 2)
    if "jacobian_product" in _COLD_EXTRAS:
        jobs.append((kind.jvp, system_signatures(args_type)[1].args))
    if "monodromy_product" in _COLD_EXTRAS:
        product = kind.jvp_modal if monodromy_in_modal(args) else kind.jvp
        jobs.append((product, system_signatures(args_type)[1].args))
    if "transition" in _COLD_EXTRAS and kind is gk.FULL:
        jobs.append((transition_run, _transition_types(ready)))
    unique, seen = [], set()
    for d, t in jobs:
        if (d, t) not in seen:
            seen.add((d, t))
            unique.append((d, t))
    return sorted(unique, key=lambda job: -COMPILE_SECONDS.get(job[0].py_func.__name__, 0.5))


#: Compile seconds of the kernels a cold start compiles, as traced on one core of the
#: 2-core development machine (full translational model). Only the order of
#: :func:`_cold_kernels` depends on them: longest first, so that the second process,
#: which takes jobs from the end once the integrator is done, gets the short ones and
#: both cores finish together (longest-processing-time list scheduling).
COMPILE_SECONDS = {
    "benettin_qr": 2.7, "step": 1.9, "rhs_tangent_full": 1.9, "jvp_full": 1.6,
    "jvp_condensed": 1.6, "rhs_full": 1.1, "rhs_condensed": 1.1, "on_event_tangent_full": 1.1,
    "benettin_tangent": 0.9, "error_norm": 0.9, "jvp_one_full": 0.7, "jvp_one_condensed": 0.7,
    "jvp_modal_full": 0.7,
    "mesh_quantities_full": 0.6, "mesh_quantities_condensed": 0.6, "events_full": 0.5,
    "events_condensed": 0.5, "dense_coeffs": 0.4, "event_grad_full": 0.35,
    "event_grad_condensed": 0.35, "event_values_full": 0.2, "event_values_condensed": 0.2,
    "gear_on_event": 0.1, "no_jvp": 0.08, "transition_run": 2.5,
}


def _prepare(args, jvp_columns, method, arg_values, lyapunov=None, modal=False):
    """The gear callables and pair of a call, the integrator compiled ahead when cold.

    On the first call of a process for these types, the integrator is handed to
    a second process (:mod:`gearbif.kernels.compile_ahead`) while this one
    compiles the callables and the pair. While the second process works, this
    one would wait: it compiles meanwhile what the command calls next
    (:func:`compile_while_waiting`: by default the Jacobian product, the
    one-vector Lyapunov kernel of the model's kind with its callables (the
    tangent in the state for a full model, :func:`benettin_tangent`; the matrix
    path for a condensed one), and the samples' mesh quantities), from the
    integrator's pointer type alone (:func:`integrator_type`); ``lyapunov``
    ("tangent" or "matrix") names the Lyapunov kernel of the call itself,
    compiled then in any case. Once the integrator is done, the second process
    takes kernels from the end of that list whenever it is idle
    (:func:`gearbif.kernels.compile_ahead.compile_shared`), so both cores
    compile until the list is done. The integrator and everything else is then
    loaded from the cache.
    """
    args_type = typeof(args)
    columns = min(int(jvp_columns), 2)
    modal = _modal_product(gk.kernels_for(args), columns, modal)
    key = (args_type, columns, gk.kernels_for(args) is gk.CONDENSED, int(method), modal)
    if key not in _PREPARED:
        ready = _ready_types(args, arg_values)
        ahead = _AHEAD.pop(ready, None) or compile_ahead.start(integrate, ready)
        try:
            if ahead.process is not None:
                compile_ahead.compile_shared(
                    _cold_kernels(args, args_type, ready, columns, method, lyapunov, modal),
                    ahead.helper)
            gear_callables(args, columns, args_type, modal)
            gear_pair(args, method, args_type)
        except BaseException:
            ahead.cancel()
            raise
        ahead.finish()
        _PREPARED.add(key)
    return gear_callables(args, columns, args_type, modal), gear_pair(args, method, args_type)


_AHEAD = {}     # integrator types -> AheadCompilation handed over by integrator_ahead
_AHEAD_TRIED = set()


def integrator_ahead(args, n_state: int, n_mesh: int) -> bool:
    """Hand the integrator for ``args`` to the compile helper now, on a cold start.

    ``n_state`` is the length of the kernel state, ``n_mesh`` the number of
    meshes (only the kinds of the arrays matter). The first gear run of a
    process calls it before it compiles anything else
    (:func:`gearbif.integrate.flow.initial_mode`), so that the longest compile
    starts as early as possible; :func:`_prepare` then takes over the handle.
    Nothing happens when the integrator is compiled or cached here, or already
    handed over; nor, since it costs nothing then, once any integrator is compiled in
    this process (a second model kind takes :func:`_prepare`'s way). True when it
    was handed over now.
    """
    if integrate.overloads:         # every run once one is compiled here: 0.1 us
        return False
    key = (gk.kernels_for(args) is gk.CONDENSED, int(n_state), int(n_mesh))
    if key in _AHEAD_TRIED:
        return False
    _AHEAD_TRIED.add(key)
    if not compile_ahead.enabled():
        return False
    values = _probe_values(np.empty(n_state), np.empty(n_mesh, dtype=np.int64),
                           step_control("dop853", 1.0, 1.0, n_state),
                           np.zeros(2 * n_mesh, dtype=np.int64),
                           np.zeros(N_COUNTERS, dtype=np.int64))
    ready = _ready_types(args, values)
    if ready in _AHEAD or ready in integrate.overloads:
        return False
    ahead = compile_ahead.start(integrate, ready)
    if ahead.process is None:
        return False
    _AHEAD[ready] = ahead
    return True


def integrate_gear(args, t0, t1, y0, mode, V, ctrl, t_out, y_out, mode_out, ev_direction,
                   ev_terminal, ev_t, ev_index, ev_sign, counters, modal=False):
    """:func:`gearbif.kernels.rk.integrate` on the gear callables (compiled and cached once).

    ``args = GearArgs(record, par, work)`` (:meth:`gearbif.model.gear_model.GearModel.args`);
    time in mesh cycles tau, state ``[z, dz/dtau]``, ``mode`` the contact states;
    ``ctrl`` a :data:`gearbif.kernels.codes.StepControl` (method, tolerances, limits).
    ``modal``: V (two or more columns) is in the modal coordinates of
    :mod:`gearbif.model.variational_basis` and takes their product; the caller
    transforms it and sets ``ctrl.continuous_field``.
    """
    values = (t0, t1, y0, mode, V, ctrl, t_out, y_out, mode_out, ev_direction, ev_terminal,
              ev_t, ev_index, ev_sign, counters)
    system, pair = _prepare(args, V.shape[1], ctrl.method, values, modal=modal)
    return integrate(*system, args, *values, pair)


def _integrator_pointer(system, args, values, pair):
    """:func:`gearbif.kernels.rk.integrate` for the gear as a function pointer (compiled once)."""
    arg_types = tuple(typeof(x) for x in (*system, args, *values, pair))

    def make():
        integrate.compile(arg_types)
        return FunctionPointer(integrate, integrate.overloads[arg_types].signature)
    return _pointers(("integrate", arg_types), make)


def tangent_callables(args, args_type=None):
    """(rhs, jvp, events, event_grad, on_event) of the gear with one tangent vector in the state.

    :mod:`gearbif.kernels.gear_tangent` (full models only): the field of
    ``z = [y, v]``, no Jacobian product, the gear's own event functions and
    gradients (they read y alone), the contact change with the saltation of v.
    """
    args_type = typeof(args) if args_type is None else args_type

    def make():
        return PointerTuple(FunctionPointer(f, s) for f, s in
                            zip(_tangent_system(gk.FULL), system_signatures(args_type)))
    return _pointers(("tangent", args_type), make)


def _tangent_in_state(args, Q, ctrl) -> bool:
    """Whether :func:`benettin_qr_gear` carries its tangent vector in the state (see there)."""
    return Q.shape[1] == 1 and not ctrl.var_error and gk.kernels_for(args) is gk.FULL


def benettin_qr_gear(args, t0, transient, y0, mode, Q, chunk, n_chunks, n_discard, ctrl,
                     ev_direction, y_end, log_r, history, y_chunks, counters):
    """:func:`gearbif.kernels.lyapunov.benettin_qr` on the gear callables (cached once).

    The same integrator, compiled once for flows and this kernel, and the same
    method as a simulation (``ctrl.method``). One tangent vector on a full
    model without ``ctrl.var_error`` (the verdicts' λ₁) is carried in the
    state instead (:func:`gearbif.kernels.lyapunov.benettin_tangent`,
    :mod:`gearbif.kernels.gear_tangent`): the same trajectory, bit for bit,
    with the exponents equal to rounding, at 0.60-0.68 times the cost
    (``benchmarks/bench_tangent.py``).
    """
    if _tangent_in_state(args, Q, ctrl):
        return _benettin_tangent_gear(args, t0, transient, y0, mode, Q, chunk, n_chunks,
                                      n_discard, ctrl, ev_direction, y_end, log_r, history,
                                      y_chunks, counters)
    values = _probe_values(y0, mode, ctrl, ev_direction, counters)
    system, pair = _prepare(args, Q.shape[1], ctrl.method, values, lyapunov="matrix")
    integrator = _integrator_pointer(system, args, values, pair)
    return benettin_qr(integrator, *system, args, t0, transient, y0, mode, Q, chunk, n_chunks,
                       n_discard, ctrl, ev_direction, y_end, log_r, history, y_chunks, counters,
                       pair)


def _benettin_tangent_gear(args, t0, transient, y0, mode, Q, chunk, n_chunks, n_discard, ctrl,
                           ev_direction, y_end, log_r, history, y_chunks, counters):
    """:func:`benettin_qr_gear` with the tangent vector in the state (the same outputs)."""
    n = y0.shape[0]
    y = np.ascontiguousarray(y0, dtype=np.float64)
    t = float(t0)
    if transient > 0.0:         # the transient is a plain flow
        values = _probe_values(y, mode, ctrl, ev_direction, counters)
        t_end, y, status, _ = integrate_gear(args, t, t + transient, y, mode, *values[4:])
        if status < 0:
            y_end[:] = y
            return t_end, status, -1
        t += transient
    z = np.empty(2 * n)
    z[:n] = y
    z[n:] = Q[:, 0]
    values = _probe_values(z, mode, ctrl, ev_direction, counters)
    _, pair = _prepare(args, 0, ctrl.method, values, lyapunov="tangent")
    system = tangent_callables(args)
    integrator = _integrator_pointer(system, args, values, pair)
    t_end, status, done = benettin_tangent(integrator, *system, args, t, z, mode, float(chunk),
                                           int(n_chunks), int(n_discard), ctrl, ev_direction,
                                           log_r, history, y_chunks, counters, pair)
    y_end[:] = z[:n]
    if status >= 0 or done > 0:
        Q[:, 0] = z[n:]
    return t_end, status, done


def transition_pointers(args, y, mode, ctrl, ev_direction, counters):
    """(integrator, gear callables, pair) for :func:`transition_run_gear`, prepared once per
    argument types (the lookup alone types every argument: about 0.1 ms)."""
    values = _probe_values(y, mode, ctrl, ev_direction, counters)
    system, pair = _prepare(args, 0, ctrl.method, values)
    return _integrator_pointer(system, args, values, pair), system, pair


def transition_run_gear(pointers, args, tables, y, mode, tau, tau1, grid, t_out, i_out, y_out,
                        mode_out, y_bound, ctrl, ev_direction, every_terminal, ev_log, n_logged,
                        max_events, counters, steps0, stats):
    """:func:`gearbif.kernels.transition.transition_run` with the gear's integrator as a pointer.

    ``pointers`` from :func:`transition_pointers` (the plain flow's integrator,
    compiled once for both, :func:`_prepare`); ``tables = (Phi, p, built, keys,
    n_keys)``; ``ev_log = (ev_t, ev_index, ev_sign)``.
    """
    integrator, system, pair = pointers
    return transition_run(integrator, *system, args, *tables, y, mode, float(tau), float(tau1),
                          int(grid), t_out, int(i_out), y_out, mode_out, float(y_bound), ctrl,
                          ev_direction, every_terminal, *ev_log, int(n_logged), int(max_events),
                          counters, int(steps0), stats, pair)
