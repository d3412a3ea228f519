"""Numba kernels of the planetary gear vector field (flat arrays, no Python objects).

The model arrives as a :data:`GearArrays` named tuple prepared once by
:func:`gearbif.model.gear_model.build_model`; ``args = (G, par, work)`` with
``par = [mesh frequency f_m (Hz), sun torque T (N m)]`` and ``work`` a scratch
buffer owned by the caller (so that the kernels allocate nothing; one buffer per
thread) of at least :func:`gearbif.kernels.arrays.full_scratch_size` floats: the
harmonics in ``work[:2 max(H, He)]``, then the field's mesh forces and
stiffnesses, or a Jacobian product's scratch row (:func:`gear_jvp` on m columns
uses it when it holds m floats), plus the condensation's scratch for a condensed
model (:meth:`gearbif.model.gear_model.GearModel.args` sizes it).

Time is in mesh cycles, tau = f_m t, so the mesh period is 1. The state is
``y = [z, z']`` with ``z = q - q_ref`` (free coordinates, metres, rotations as
arc lengths u = r theta) and ``z' = dz/dtau``. The equations of motion

.. math::
    M \\ddot q + C \\dot q + K_b q + \\sum_m k_m(t)\\, g_m(\\Delta_m - e_m(t))\\, w_m
        + \\sum_{m \\in S} c_m (w_m^T \\dot q)\\, w_m = f(T)

become ``z'' = M^{-1} [f0 + (T - T_ref) f_T - K_b z - f_m C z' - F_mesh] / f_m^2`` with
``Delta_m = Delta_ref,m + w_m^T z``. ``g_m`` is the dead zone of half-width b_m
selected by the contact state ``mode[m]``: +1 drive-side contact
(g = D - b), 0 separated (g = 0), -1 back-side contact (g = D + b). Meshes with
b = 0 are linear (g = D) and raise no events. Each mesh touches at most six
coordinates: ``idx[m, :6]`` with weights ``w[m, :6] = dDelta_m/dq`` (0 for unused).

Events: ``h_{2m} = D_m - b_m`` (contact loss / drive contact) and
``h_{2m+1} = D_m + b_m`` (back-side contact), D_m = Delta_m - e_m(tau).
"""

from collections import namedtuple

import numpy as np

from . import gear_condense as gc
from . import gear_full as gf
from . import gear_modal as gm
from .arrays import GearArrays  # noqa: F401  (re-exported: the kernels' input)
from .caching import cached_kernel
from .gear_terms import FAST, TWO_PI, _deflection, _harmonics, _series, _series_dt, dead_zone  # noqa: F401


# The kernels of one kind of model: "_full" on all coordinates, "_condensed" with
# coordinates condensed quasi-statically. A command compiles only the kind of its
# model (``kernels_for``); the ``gear_*`` kernels further below choose between the
# two at run time and compile both (generic callers, scipy).

@cached_kernel(fastmath=FAST)
def rhs_full(t, y, mode, args, out):
    """:func:`gear_rhs` of a model without condensed coordinates."""
    G, par, work = args
    gf._rhs_full(t, y, mode, G, par, work, out)


@cached_kernel(fastmath=FAST)
def rhs_condensed(t, y, mode, args, out):
    """:func:`gear_rhs` of a model with condensed coordinates."""
    G, par, work = args
    gc.rhs_condensed(t, y, mode, G, par, work, out)


@cached_kernel(fastmath=FAST)
def jvp_full(t, y, mode, args, V, out):
    """:func:`gear_jvp` of a model without condensed coordinates."""
    G, par, work = args
    gf._jvp_full(t, mode, G, par, work, V, out)


@cached_kernel(fastmath=FAST)
def jvp_condensed(t, y, mode, args, V, out):
    """:func:`gear_jvp` of a model with condensed coordinates."""
    G, par, work = args
    gc.jvp_condensed(t, mode, G, par, work, V, out)


@cached_kernel(fastmath=FAST)
def jvp_modal_full(t, y, mode, args, V, out):
    """J V in the modal coordinates of the variational equations (:mod:`gearbif.kernels.gear_modal`).

    For a model without condensed coordinates whose arrays carry the modal
    basis (``G.modal_stiffness`` not empty); V and out are in modal coordinates.
    """
    G, par, work = args
    gm._jvp_modal(t, mode, G, par, work, V, out)


@cached_kernel(fastmath=FAST)
def jvp_one_full(t, y, mode, args, V, out):
    """:func:`gear_jvp` for one column (V: (2n, 1)) of a model without condensed coordinates."""
    G, par, work = args
    gf._jvp_one_column(t, mode, G, par, work, V, out)


@cached_kernel(fastmath=FAST)
def jvp_one_condensed(t, y, mode, args, V, out):
    """:func:`gear_jvp` for one column of a model with condensed coordinates."""
    G, par, work = args
    gc.jvp_one_condensed(t, mode, G, par, work, V, out)


@cached_kernel
def events_full(t, y, mode, args, out):
    """:func:`gear_events` of a model without condensed coordinates."""
    G, par, work = args
    gf._events_full(t, y, mode, G, par, work, out)


@cached_kernel
def events_condensed(t, y, mode, args, out):
    """:func:`gear_events` of a model with condensed coordinates."""
    G, par, work = args
    gc.events_condensed(t, y, mode, G, par, work, out)


@cached_kernel
def event_grad_full(i, t, y, mode, args, grad):
    """:func:`gear_event_grad` of a model without condensed coordinates."""
    G, par, work = args
    gf._event_grad_full(i, t, mode, G, par, work, grad)


@cached_kernel
def event_grad_condensed(i, t, y, mode, args, grad):
    """:func:`gear_event_grad` of a model with condensed coordinates."""
    G, par, work = args
    gc.event_grad_condensed(i, t, y, mode, G, par, work, grad)


@cached_kernel
def mode_from_state_full(t, y, args, mode):
    """:func:`gear_mode_from_state` of a model without condensed coordinates."""
    G, par, work = args
    gf._mode_full(t, y, G, par, work, mode)


@cached_kernel
def mode_from_state_condensed(t, y, args, mode):
    """:func:`gear_mode_from_state` of a model with condensed coordinates."""
    G, par, work = args
    gc.mode_condensed(t, y, G, par, work, mode)


@cached_kernel(inline="always")
def _mesh_row(t, y, modes_p, G, work, nh, defl_p, force_p, stiff_p):
    """Mesh deflections, elastic forces and stiffnesses at one sample (y on all coordinates)."""
    has_te = G.ec.shape[1] > 0
    for m in range(G.kbar.shape[0]):
        k = _series(G.kbar[m], G.kc, G.ks, m, work, nh)
        delta = _deflection(G.dref, G.w, G.idx, m, y)
        e = _series(G.ebar[m], G.ec, G.es, m, work, nh) if has_te else 0.0
        defl_p[m] = delta
        force_p[m] = k * dead_zone(delta - e, G.b[m], modes_p[m])
        stiff_p[m] = k


@cached_kernel
def mesh_quantities_full(ts, ys, modes, args, defl, force, stiff):
    """:func:`gear_mesh_quantities` of a model without condensed coordinates."""
    G, par, work = args
    nh = max(G.kc.shape[1], G.ec.shape[1])
    for p in range(ts.shape[0]):
        _harmonics(ts[p], work, nh)
        _mesh_row(ts[p], ys[p], modes[p], G, work, nh, defl[p], force[p], stiff[p])


@cached_kernel
def mesh_quantities_condensed(ts, ys, modes, args, defl, force, stiff):
    """:func:`gear_mesh_quantities` of a model with condensed coordinates."""
    G, par, work = args
    nh = max(G.kc.shape[1], G.ec.shape[1])
    for p in range(ts.shape[0]):
        _harmonics(ts[p], work, nh)
        yf, of, A, r, g = gc._state_scratch(G, work, nh)
        gc.expand_state(ts[p], ys[p], modes[p], G, par, work, nh, yf, A, r)
        _mesh_row(ts[p], yf, modes[p], G, work, nh, defl[p], force[p], stiff[p])


@cached_kernel
def event_values_full(ts, ys, modes, args, out):
    """:func:`gear_event_values` of a model without condensed coordinates."""
    for p in range(ts.shape[0]):
        events_full(ts[p], ys[p], modes[p], args, out[p])


@cached_kernel
def event_values_condensed(ts, ys, modes, args, out):
    """:func:`gear_event_values` of a model with condensed coordinates."""
    for p in range(ts.shape[0]):
        events_condensed(ts[p], ys[p], modes[p], args, out[p])


@cached_kernel
def gear_rhs(t, y, mode, args, out):
    """Vector field dy/dtau of the gear model (see module docstring).

    With condensed coordinates (``G.fast``) the state holds the slow ones
    only; see :mod:`gearbif.kernels.gear_condense`.
    """
    if args[0].fast.shape[0] > 0:
        rhs_condensed(t, y, mode, args, out)
    else:
        rhs_full(t, y, mode, args, out)


@cached_kernel
def gear_jvp(t, y, mode, args, V, out):
    """out = J V with J = d(gear_rhs)/dy (exact for the given contact state; see :func:`gear_full._jvp_full`).

    One column takes the one-column product (``jvp_one_*``), as the integrator's
    callables do (:func:`gearbif.kernels.gear_integrate.gear_callables`), so that
    both give the same numbers.
    """
    one = V.shape[1] == 1
    if args[0].fast.shape[0] > 0:
        if one:
            jvp_one_condensed(t, y, mode, args, V, out)
        else:
            jvp_condensed(t, y, mode, args, V, out)
    elif one:
        jvp_one_full(t, y, mode, args, V, out)
    else:
        jvp_full(t, y, mode, args, V, out)


@cached_kernel
def gear_events(t, y, mode, args, out):
    """h_{2m} = D_m - b_m, h_{2m+1} = D_m + b_m; linear meshes give constant 1."""
    if args[0].fast.shape[0] > 0:
        events_condensed(t, y, mode, args, out)
    else:
        events_full(t, y, mode, args, out)


@cached_kernel
def gear_event_grad(i, t, y, mode, args, grad):
    """Gradient of event i: dh/dy (2n) and dh/dtau (last entry)."""
    if args[0].fast.shape[0] > 0:
        event_grad_condensed(i, t, y, mode, args, grad)
    else:
        event_grad_full(i, t, y, mode, args, grad)


@cached_kernel
def gear_mode_from_state(t, y, args, mode):
    """Contact state of every mesh from the deflections.

    A zero event function counts as its positive side (the integrator's
    convention): D = b is drive contact, D = -b is separated. With condensed
    coordinates the deflections depend on the contact state through z_f: the
    state is iterated to a consistent one from all meshes in drive contact
    (at most 4 nm + 1 rounds; the last one is kept).
    """
    if args[0].fast.shape[0] > 0:
        mode_from_state_condensed(t, y, args, mode)
    else:
        mode_from_state_full(t, y, args, mode)


@cached_kernel
def gear_jacobian(t, y, mode, args, out):
    """Dense Jacobian (2n, 2n) of gear_rhs (for tests and small Newton systems)."""
    n2 = y.shape[0]
    eye = np.eye(n2)
    gear_jvp(t, y, mode, args, eye, out)


@cached_kernel
def gear_on_event(i, direction, t, y, mode, args):
    """Contact-state transitions: h_2m rising 0->+1 / falling +1->0; h_2m+1 rising -1->0 / falling 0->-1."""
    m = i // 2
    if i % 2 == 0:
        mode[m] = 1 if direction > 0 else 0
    else:
        mode[m] = 0 if direction > 0 else -1


@cached_kernel
def gear_mesh_quantities(ts, ys, modes, args, defl, force, stiff):
    """Mesh deflection Delta (without e), elastic force k g(Delta - e) and stiffness at samples."""
    if args[0].fast.shape[0] > 0:
        mesh_quantities_condensed(ts, ys, modes, args, defl, force, stiff)
    else:
        mesh_quantities_full(ts, ys, modes, args, defl, force, stiff)


@cached_kernel
def gear_event_values(ts, ys, modes, args, out):
    """Event functions (2 nm) at samples: ``out[p] = h(ts[p], ys[p])`` (see :func:`gear_events`)."""
    if args[0].fast.shape[0] > 0:
        event_values_condensed(ts, ys, modes, args, out)
    else:
        event_values_full(ts, ys, modes, args, out)


@cached_kernel
def rhs_of_state(t, y, args, mode, out):
    """gear_rhs with the contact state taken from the deflections at (t, y) (into ``mode``).

    A pure function of (t, y) for integrators without discrete modes (scipy).
    """
    gear_mode_from_state(t, y, args, mode)
    gear_rhs(t, y, mode, args, out)


@cached_kernel
def jacobian_of_state(t, y, args, mode, out):
    """Dense Jacobian (2n, 2n) of :func:`rhs_of_state` (contact state from the deflections)."""
    gear_mode_from_state(t, y, args, mode)
    gear_jacobian(t, y, mode, args, out)


#: The kernels of one kind of model, as :func:`kernels_for` returns them; ``jvp`` takes
#: any number of columns, ``jvp_one`` exactly one (a tangent vector: faster, and a
#: kernel of its own so that a command compiles only the product it calls);
#: ``jvp_modal`` any number of columns in modal coordinates (None: no such basis).
GearKernels = namedtuple("GearKernels", ["rhs", "jvp", "events", "event_grad", "on_event",
                                         "mode_from_state", "mesh_quantities", "event_values",
                                         "jvp_one", "jvp_modal"])

FULL = GearKernels(rhs_full, jvp_full, events_full, event_grad_full, gear_on_event,
                   mode_from_state_full, mesh_quantities_full, event_values_full, jvp_one_full,
                   jvp_modal_full)
CONDENSED = GearKernels(rhs_condensed, jvp_condensed, events_condensed, event_grad_condensed,
                        gear_on_event, mode_from_state_condensed, mesh_quantities_condensed,
                        event_values_condensed, jvp_one_condensed, None)


def kernels_for(args) -> GearKernels:
    """The kernels of the model kind of ``args`` (:data:`CONDENSED` when it condenses coordinates).

    Each kind's kernels compile only the code of that kind, so a command on the
    full model never compiles the condensation (nor the reverse).
    """
    return CONDENSED if args[0].fast.shape[0] > 0 else FULL
