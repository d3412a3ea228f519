"""The gear kernels through function pointers reproduce the same kernels with the callables inlined.

The gear entry points (:mod:`gearbif.kernels.gear_integrate`) pass the vector
field, its Jacobian product, the event functions and the Runge-Kutta pair of the
run as function pointers, and the gear arrays as one record
(:mod:`gearbif.kernels.gear_struct`). The same integrator with the same gear
callables passed as dispatchers and the pair chosen at run time
(``pairs.BOTH``, through :func:`gearbif.integrate.generic.ode_flow`) is the
reference: both are the same algorithm, so every counter (steps, rejections,
evaluations, events) must agree exactly and the states to round-off, for both
pairs, with events and contact loss, with and without the variational matrix.
The Lyapunov kernel through the integrator pointer must match the generic one
on the gear system in the same way.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from numba import typeof

from gearbif import build_model, load_case
from gearbif.analysis.lyapunov import gear_lyapunov, gear_system, lyapunov_spectrum
from gearbif.integrate.flow import default_atol, gear_flow, initial_mode
from gearbif.integrate.generic import ode_flow
from gearbif.kernels import gear as gk
from gearbif.kernels.gear_struct import GearArgs, GearArraysStruct

F_HZ = 8500.0       # translational case: contact loss, events in every period


@pytest.fixture(scope="module")
def model():
    return build_model(load_case("masoumi2015-translational"))


def _both_paths(model, method, periods, V0=None, rtol=1e-8):
    args = model.args(F_HZ)
    y0 = model.equilibrium_state()
    atol = default_atol(model, rtol)
    mode0 = initial_mode(model, args, 0.0, y0)
    pointers = gear_flow(model, args, y0, 0.0, periods, rtol=rtol, atol=atol, mode0=mode0,
                         V0=V0, method=method, max_events=10_000)
    inlined = ode_flow(gk.gear_rhs, args, y0, 0.0, periods, jvp=gk.gear_jvp, V0=V0, rtol=rtol,
                       atol=atol, mode0=mode0, events=gk.gear_events,
                       event_grad=gk.gear_event_grad, on_event=gk.gear_on_event,
                       n_events=2 * model.n_mesh, method=method, max_events=10_000)
    return pointers, inlined


@pytest.mark.slow
@pytest.mark.parametrize("method", ["dop853", "dp5"])
def test_pointer_flow_matches_the_inlined_flow(model, method):
    a, b = _both_paths(model, method, 10.0)
    assert a.ok and b.ok
    assert a.counters[4] > 50                              # contact events were located
    np.testing.assert_array_equal(a.counters, b.counters)
    np.testing.assert_array_equal(a.event_index, b.event_index)
    np.testing.assert_array_equal(a.event_sign, b.event_sign)
    np.testing.assert_allclose(a.event_tau, b.event_t, rtol=1e-13, atol=0)
    scale = np.max(np.abs(b.y_end))
    assert np.max(np.abs(a.y_end - b.y_end)) <= 1e-12 * scale
    np.testing.assert_array_equal(a.mode_end, b.mode_end)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["dop853", "dp5"])
def test_pointer_monodromy_matches_the_inlined_monodromy(model, method):
    n2 = 2 * model.n
    a, b = _both_paths(model, method, 1.0, V0=np.eye(n2))
    assert a.ok and b.ok
    np.testing.assert_array_equal(a.counters, b.counters)
    assert np.max(np.abs(a.V_end - b.V_end)) <= 1e-11 * np.max(np.abs(b.V_end))


@pytest.mark.slow
def test_pointer_lyapunov_matches_the_generic_kernel(model):
    """The Benettin kernel calling the integrator through a pointer, against the inlined one."""
    a = gear_lyapunov(model, F_HZ, m=3, transient_periods=5, periods=10, align_periods=2,
                      rtol=1e-7, method="dop853")
    args = model.args(F_HZ)
    y0 = model.equilibrium_state()
    b = lyapunov_spectrum(gear_system(model), y0, args, m=3, transient=5.0, n_chunks=10,
                          discard_chunks=2, rtol=1e-7, atol=default_atol(model, 1e-7),
                          mode0=initial_mode(model, args, 0.0, y0), time_scale=F_HZ,
                          time_unit="s", method="dop853")
    for key in ("rhs_evaluations", "jacobian_products", "steps", "rejected_steps", "events"):
        assert a.counters[key] == b.counters[key], key
    np.testing.assert_allclose(a.exponents, b.exponents, rtol=1e-9)


def test_the_kernels_record_reads_as_the_named_tuple(model):
    args = model.args(F_HZ)
    assert isinstance(args, GearArgs) and isinstance(args.arrays, GearArraysStruct)
    for name in model.arrays._fields:
        assert getattr(args.arrays, name) is getattr(model.arrays, name)
    assert args.arrays.arrays is model.arrays
    assert model.args(F_HZ).arrays is args.arrays            # one record per arrays
    again = pickle.loads(pickle.dumps(args))
    np.testing.assert_array_equal(again.arrays.kbar, model.arrays.kbar)
    assert typeof(again) == typeof(args)                     # the memoised kernel type
