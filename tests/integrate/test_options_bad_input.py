"""Bad simulation options and initial states: refused with the limit, and the limits measured.

The limits themselves are justified by measurements made here: a run at the
smallest tolerance finishes, the output memory estimate matches what
``simulate`` allocates, and the steps per mesh period grow like f_fast / f_m.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from gearbif.analysis.lyapunov import gear_lyapunov
from gearbif.bifurcation.fold_curve import FoldCurveOptions
from gearbif.bifurcation.orbit_branch import OrbitContinuationOptions
from gearbif.integrate.result import (MAX_OUTPUT_BYTES, MAX_RECORDED_SAMPLES, SimulationOptions,
                                      output_bytes_per_sample)
from gearbif.integrate.simulate import simulate
from gearbif.model.case import CaseError
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model
from gearbif.model.limits import RTOL_MIN, describe_bytes
from gearbif.periodic import GearFlowMap
from gearbif.periodic.gear_orbits import gear_periodic_orbit

BELOW = ("below what double precision can deliver, got 1e-20 (allowed 2.2e-14 <= rtol < 1; "
         "the lower limit is 100 machine epsilons)")


@pytest.fixture(scope="module")
def rot():
    return build_model(load_case("masoumi2015-rotational"))


def message_of(call, *args, **kwargs) -> str:
    with pytest.raises(CaseError) as info:
        call(*args, **kwargs)
    assert "\n" not in str(info.value)
    return str(info.value)


def test_options_refuse_rtol_below_double_precision():
    assert message_of(SimulationOptions, rtol=1e-20) == f"options.rtol: {BELOW}"
    for bad in (0.0, -1e-8, 1.0, float("nan"), True, "1e-8"):
        assert "options.rtol: must be a relative tolerance, got" in message_of(
            SimulationOptions, rtol=bad)
    assert SimulationOptions(rtol=RTOL_MIN).rtol == RTOL_MIN == 100 * np.finfo(float).eps


@pytest.mark.parametrize("method", ["dop853", "dp5"])
def test_options_at_the_smallest_rtol_finish(rot, method):
    """rtol = 100 eps is computable: two mesh periods in a bounded number of steps."""
    res = simulate(rot, 1800.0, transient_periods=0, periods=2, samples_per_period=10,
                   rtol=RTOL_MIN, method=method, max_steps=200_000)
    assert res.status == "ok"
    assert res.counters["steps"] < 100_000


def test_every_tolerance_option_refuses_rtol_below_the_limit(rot):
    assert message_of(GearFlowMap, rot, rtol=1e-20) == f"rtol: {BELOW}"
    assert message_of(OrbitContinuationOptions, rtol=1e-20) == f"options.rtol: {BELOW}"
    assert message_of(FoldCurveOptions, rtol=1e-20) == f"options.rtol: {BELOW}"
    assert message_of(gear_lyapunov, rot, 1800.0, rtol=1e-20) == f"lyapunov.rtol: {BELOW}"
    assert message_of(gear_periodic_orbit, rot, 1800.0, rtol=1e-20) == f"rtol: {BELOW}"
    assert message_of(gear_periodic_orbit, rot, 1800.0,
                      transient_rtol=1e-20) == f"transient_rtol: {BELOW}"


def test_options_bound_the_recorded_samples():
    least = describe_bytes(10**11 * output_bytes_per_sample(1, 2))
    assert message_of(SimulationOptions, periods=10**9) == (
        f"options.periods x options.samples_per_period: too many recorded samples, got "
        f"1000000000 x 100 = 1e+11 (allowed at most 1e+07; the output arrays would need at "
        f"least {least})")
    assert "got 50 x 1000000000 = 5e+10" in message_of(SimulationOptions,
                                                        samples_per_period=10**9)
    at_limit = SimulationOptions(periods=MAX_RECORDED_SAMPLES // 100)   # nothing allocated
    assert at_limit.periods * at_limit.samples_per_period == MAX_RECORDED_SAMPLES
    assert message_of(SimulationOptions, max_events=10**12).startswith(
        "options.max_events: too large, got 1000000000000 (allowed at most 1e+07; the event "
        "log is allocated up front, 24 TB here)")


def test_options_output_memory_estimate_matches_what_simulate_allocates(rot):
    opts = SimulationOptions(transient_periods=0, periods=500, samples_per_period=100)
    simulate(rot, 1800.0, transient_periods=0, periods=1, samples_per_period=10)   # compiled
    tracemalloc.start()
    try:
        simulate(rot, 1800.0, options=opts)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = opts.output_bytes(rot.n, rot.n_mesh)
    assert estimate == 500 * 100 * (16 + 32 * rot.n + 33 * rot.n_mesh) + 24 * opts.max_events
    assert 0.75 * estimate <= peak <= 1.1 * estimate


def test_options_refuse_output_beyond_the_memory_budget():
    opts = SimulationOptions(periods=90_000)        # 9e6 samples: under the sample bound
    opts.check_output_memory(4, 6)                  # 3.1 GB for the rotational model
    need = opts.output_bytes(18, 6)
    assert need > MAX_OUTPUT_BYTES
    assert message_of(opts.check_output_memory, 18, 6) == (
        f"options.periods x options.samples_per_period: the output arrays would need "
        f"{describe_bytes(need)}, got 90000 x 100 samples of 18 coordinates and 6 meshes "
        f"(allowed at most 4.29 GB; record fewer periods or samples)")


def test_steps_per_mesh_period_grow_like_the_fastest_rate_over_the_mesh_frequency(rot):
    """The measurement behind the mesh frequency window (f_fast / 1e4 <= f_m)."""
    per_period = {}
    for ratio in (100.0, 1000.0):
        res = simulate(rot, rot.fastest_rate_hz / ratio, transient_periods=0, periods=1,
                       samples_per_period=10)
        assert res.status == "ok"
        per_period[ratio] = res.counters["steps"]
        assert 1.0 <= per_period[ratio] / ratio <= 10.0
    assert 5.0 <= per_period[1000.0] / per_period[100.0] <= 20.0


def test_simulate_refuses_an_initial_state_beyond_the_model(rot):
    length, speed = rot.state_limits()
    q, v = rot.equilibrium.q.copy(), np.zeros(rot.n)
    q[0] = 1e300
    assert message_of(simulate, rot, 1800.0, initial_state=(q, v)).startswith(
        f"initial_state.q[sun.theta]: too large, got 1e+300 m (allowed |q| <= {length:.4g} m")
    v[1] = 1e300
    assert message_of(simulate, rot, 1800.0, initial_state=(rot.equilibrium.q, v)).startswith(
        f"initial_state.v[planet1.theta]: too large, got 1e+300 m/s (allowed |v| <= "
        f"{speed:.4g} m/s")


def test_periodic_orbit_refuses_an_initial_state_beyond_the_model(rot):
    huge = np.full(2 * rot.n, 1e300)
    assert message_of(gear_periodic_orbit, rot, 1800.0, initial=huge).startswith(
        "initial.q[sun.theta]: too large, got 1e+300 m")
    q = rot.equilibrium.q.copy()
    q[3] = -1.0
    assert message_of(gear_periodic_orbit, rot, 1800.0, initial=(q, np.zeros(rot.n))).startswith(
        "initial.q[planet3.theta]: too large, got -1 m")
