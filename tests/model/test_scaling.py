"""The torque scaling law q(T) = s + (T/T0)(q(T0) - s): when it holds, when it fails.

With parametric stiffness excitation only and no back-side contact, the free
rotations s of the sun and the planets (K_b s = 0, w_m . s = b_m) take every
mesh to the edge of its backlash, and what remains is homogeneous of degree one
in (elastic deflection, torque): see :mod:`gearbif.analysis.scaling`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gearbif.analysis.scaling import (
    BACK_CONTACT,
    NO_SHIFT_VECTOR,
    STIFFNESS_DEPENDS_ON_TORQUE,
    TRANSMISSION_ERROR,
    scale_response,
    shift_vector,
    torque_scaling_applies,
)
from gearbif.integrate.simulate import simulate
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model
from gearbif.model.stiffness_table import StiffnessTable

PAPER = "masoumi2015-translational"
T_HIGH, T_LOW = 1130.0, 300.0
# strict absolute tolerance: 1e-2 rtol times the static mesh deflection (1.7e-5 m), so that
# velocities near round-off are integrated to the same relative accuracy as the rest
RUN = dict(transient_periods=0, periods=60, rtol=1e-10, atol=1.7e-17)
"""From the static equilibria (the law holds for the whole trajectory, transient included)."""


@pytest.fixture(scope="module")
def paper_model():
    return build_model(load_case(PAPER))


def paper_with(**mesh_changes):
    case = load_case(PAPER)
    return case.with_(sun_planet=replace(case.sun_planet, **mesh_changes))


def linear_table(case, low_factor=0.9) -> StiffnessTable:
    """Sun-planet stiffness growing linearly from low_factor x paper at 300 N m to the paper's at 1130."""
    m = case.sun_planet
    f = (low_factor, 1.0)
    return StiffnessTable(torques=(T_LOW, T_HIGH), mean=tuple(x * m.mean_stiffness for x in f),
                          cos=tuple(tuple(x * c for c in m.cos) for x in f),
                          sin=tuple(tuple(x * s for s in m.sin) for x in f))


def relative_rms_deviation(model, f_hz) -> float:
    """|RMS(300) / ((300/1130) RMS(1130)) - 1| of sun.u, both from their static equilibria."""
    lam = T_LOW / T_HIGH
    high = simulate(model, f_hz, torque=T_HIGH, **RUN)
    low = simulate(model, f_hz, torque=T_LOW, **RUN)
    assert high.success and low.success
    return abs(low.rms() / (lam * high.rms()) - 1.0)


# --------------------------------------------------------------------------- the verdict
def test_shift_vector_is_the_backlash_rotation(paper_model):
    """u_s = b_s + b_r, u_n = -b_r, nothing else (also for different backlashes)."""
    for b_s, b_r in ((0.3e-3, 0.3e-3), (0.3e-3, 0.1e-3)):
        case = load_case(PAPER)
        case = case.with_(sun_planet=replace(case.sun_planet, half_backlash=b_s),
                          ring_planet=replace(case.ring_planet, half_backlash=b_r))
        lin = build_model(case).lin
        s, residual = shift_vector(lin)
        expected = np.zeros(lin.n)
        expected[lin.dof_names.index("sun.theta")] = b_s + b_r
        for n in (1, 2, 3):
            expected[lin.dof_names.index(f"planet{n}.theta")] = -b_r
        np.testing.assert_allclose(s, expected, rtol=0, atol=1e-12 * b_s)
        assert residual < 1e-12
        assert np.max(np.abs(lin.k_bearing @ s)) < 1e-12 * np.max(np.abs(lin.k_bearing)) * b_s
    verdict = torque_scaling_applies(paper_model)
    assert verdict.applies and verdict.reasons == () and not verdict.response_checked
    assert torque_scaling_applies(load_case("masoumi2015-rotational")).applies


def test_verdict_reports_each_reason():
    assert torque_scaling_applies(paper_with(error_cos=(1e-6,), error_sin=(0.0,))).reasons == (
        TRANSMISSION_ERROR,)
    assert torque_scaling_applies(paper_with(error_mean=1e-6)).reasons == (TRANSMISSION_ERROR,)
    case = load_case(PAPER)
    assert torque_scaling_applies(paper_with(stiffness_table=linear_table(case))).reasons == (
        STIFFNESS_DEPENDS_ON_TORQUE,)
    # a table that is the same at every torque is no torque dependence
    assert torque_scaling_applies(paper_with(stiffness_table=linear_table(case, 1.0))).applies
    # a torsional bearing on the sun: no motion moves the meshes without loading a bearing
    held = case.with_(sun=replace(case.sun, torsional_stiffness=1e4))
    assert torque_scaling_applies(held).reasons == (NO_SHIFT_VECTOR,)
    both = held.with_(sun_planet=replace(held.sun_planet, error_cos=(1e-6,), error_sin=(0.0,)))
    assert set(torque_scaling_applies(both).reasons) == {TRANSMISSION_ERROR, NO_SHIFT_VECTOR}
    # the example built-in: both
    assert set(torque_scaling_applies(load_case("example-load-dependent")).reasons) == {
        TRANSMISSION_ERROR, STIFFNESS_DEPENDS_ON_TORQUE}


def test_verdict_sees_back_contact_in_a_response(paper_model):
    result = simulate(paper_model, 3400.0, transient_periods=0, periods=2, rtol=1e-8)
    assert torque_scaling_applies(paper_model, result).applies
    contact = result.contact.copy()
    contact[5, 2] = -1
    verdict = torque_scaling_applies(paper_model, replace(result, contact=contact))
    assert verdict.reasons == (BACK_CONTACT,) and verdict.response_checked
    scaled = scale_response(paper_model, replace(result, contact=contact), 500.0)
    assert not scaled.valid and scaled.result is None


# --------------------------------------------------------------------------- the law holds
# The law is exact for the equations of motion; two computed runs (300 and 1130 N m) differ from it
# by (a) their integration errors and (b) the accuracy of the static equilibria they start from.
# (a) is measured in the test against the same runs at rtol/100 (REF): the reference's own error is
#     a small part of that (deviation of the law in v on the paper case at 3400 Hz: 1.1e-9 at rtol
#     1e-10, 8.6e-11 at 1e-11, 3.7e-12 at 1e-12), hence the factor MARGIN_INTEGRATION = 2.
# (b) is D0, the law's deviation of the start states (1.4e-12 of the elastic deflection), which the
#     motion carries along: at rtol 1e-13, where (a) is gone, the deviation of q, v, the RMS, the
#     mesh forces and the event times was at most 3.7 D0 (1500 and 3400 Hz); MARGIN_START = 10.
# Tolerance = MARGIN_INTEGRATION * (a) + MARGIN_START * D0, and it must itself be small
# (TOLERANCE_CEILING) for the check to mean anything.
REF = dict(RUN, rtol=RUN["rtol"] / 100, atol=RUN["atol"] / 100)
MARGIN_INTEGRATION, MARGIN_START = 2.0, 10.0
TOLERANCE_CEILING = 1e-8


def _event_times(result) -> np.ndarray:
    return np.array([e.time for e in result.events])


def law_deviation(low, high, shift) -> dict:
    """Deviation of low = s + lam (high - s) per quantity, relative to its scale (events: mesh periods)."""
    lam = low.torque / high.torque
    elastic = lam * (high.q - shift)
    scale_q, scale_v = np.max(np.abs(elastic)), np.max(np.abs(lam * high.v))
    out = {"q": np.max(np.abs(low.q - shift - elastic)) / scale_q,
           "v": np.max(np.abs(low.v - lam * high.v)) / scale_v,
           "rms": abs(low.rms() / (lam * high.rms()) - 1.0),
           "force": np.max(np.abs(low.mesh_force - lam * high.mesh_force)) / np.max(np.abs(low.mesh_force)),
           "start": np.max(np.abs(low.q[0] - shift - elastic[0])) / scale_q}
    if low.events:
        out["events"] = np.max(np.abs(_event_times(low) - _event_times(high))) * high.mesh_frequency_hz
    return out


def integration_error(run, ref) -> dict:
    """|run - ref| per quantity, relative to the same scales as :func:`law_deviation`."""
    assert [(e.mesh, e.before, e.after) for e in run.events] == [(e.mesh, e.before, e.after) for e in ref.events]
    out = {"q": np.max(np.abs(run.q - ref.q)), "v": np.max(np.abs(run.v - ref.v)),
           "rms": abs(run.rms() / ref.rms() - 1.0),
           "force": np.max(np.abs(run.mesh_force - ref.mesh_force))}
    if run.events:
        out["events"] = np.max(np.abs(_event_times(run) - _event_times(ref))) * run.mesh_frequency_hz
    return out


def law_tolerances(low, high, low_ref, high_ref, shift) -> dict:
    """MARGIN_INTEGRATION x (measured integration error of both runs) + MARGIN_START x D0."""
    lam = low.torque / high.torque
    e_low, e_high = integration_error(low, low_ref), integration_error(high, high_ref)
    scale_q = np.max(np.abs(lam * (high.q - shift)))
    scale_v = np.max(np.abs(lam * high.v))
    scale_f = np.max(np.abs(low.mesh_force))
    err = {"q": (e_low["q"] + lam * e_high["q"]) / scale_q,
           "v": (e_low["v"] + lam * e_high["v"]) / scale_v,
           "rms": e_low["rms"] + e_high["rms"],
           "force": (e_low["force"] + lam * e_high["force"]) / scale_f}
    if low.events:
        err["events"] = e_low["events"] + e_high["events"]
    d0 = law_deviation(low, high, shift)["start"]
    return {k: MARGIN_INTEGRATION * v + MARGIN_START * d0 for k, v in err.items()}


@pytest.mark.slow
@pytest.mark.parametrize("f_hz, contact_loss", [(1500.0, False), (2100.0, True), (3400.0, False)])
def test_scaling_law_holds_on_the_paper_case(paper_model, f_hz, contact_loss):
    """300 and 1130 N m from their static equilibria: states, RMS, forces and events scale by 300/1130
    to within the measured integration error (module comment above)."""
    lam = T_LOW / T_HIGH
    high = simulate(paper_model, f_hz, torque=T_HIGH, **RUN)
    low = simulate(paper_model, f_hz, torque=T_LOW, **RUN)
    assert high.success and low.success
    assert bool(np.any(high.contact == 0)) == contact_loss
    assert not np.any(high.contact == -1)
    verdict = torque_scaling_applies(paper_model, high)
    assert verdict.applies
    s = verdict.shift
    high_ref = simulate(paper_model, f_hz, torque=T_HIGH, **REF)
    low_ref = simulate(paper_model, f_hz, torque=T_LOW, **REF)
    tol = law_tolerances(low, high, low_ref, high_ref, s)
    assert max(tol.values()) < TOLERANCE_CEILING, tol
    dev = law_deviation(low, high, s)
    for key in tol:
        assert dev[key] <= tol[key], (key, dev[key], tol[key])
    np.testing.assert_array_equal(low.contact, high.contact)
    assert [(e.mesh, e.before, e.after) for e in low.events] == \
        [(e.mesh, e.before, e.after) for e in high.events]
    assert ("events" in tol) == contact_loss
    # scale_response gives the same (both directions): lam x high, exactly, compared with low
    down = scale_response(paper_model, high, T_LOW)
    assert down.valid and down.factor == lam and down.result.torque == T_LOW
    assert abs(down.rms / low.rms() - 1.0) <= tol["rms"]
    scaled = law_deviation(low, down.result, s)  # down is at T_LOW: a factor of one
    assert scaled["q"] <= tol["q"] and scaled["v"] <= tol["v"] and scaled["force"] <= tol["force"]
    assert down.result.counters["scaled_from_torque"] == T_HIGH
    up = scale_response(paper_model, low, T_HIGH)
    assert up.valid and abs(up.rms / high.rms() - 1.0) <= tol["rms"]
    if contact_loss:
        # no back contact while the scaled separation stays below 2b: the threshold is sharp
        b = 0.3e-3
        d_min = float(np.min(high.mesh_deflection))
        t_star = T_HIGH * 2 * b / (b - d_min)
        assert scale_response(paper_model, high, 0.999 * t_star).valid
        beyond = scale_response(paper_model, high, 1.001 * t_star)
        assert not beyond.valid and beyond.back_contact_margin < 0
        assert beyond.reasons == (BACK_CONTACT + " at the scaled torque",)


# --------------------------------------------------------------------------- ... and fails
@pytest.mark.slow
def test_scaling_law_fails_with_transmission_error():
    model = build_model(paper_with(error_cos=(1e-6,), error_sin=(0.0,)))
    assert relative_rms_deviation(model, 3400.0) > 1e-3
    high = simulate(model, 3400.0, torque=T_HIGH, transient_periods=0, periods=2, rtol=1e-8)
    scaled = scale_response(model, high, T_LOW)
    assert not scaled.valid and TRANSMISSION_ERROR in scaled.reasons


@pytest.mark.slow
def test_scaling_law_fails_with_load_dependent_stiffness():
    model = build_model(paper_with(stiffness_table=linear_table(load_case(PAPER))))
    assert relative_rms_deviation(model, 3400.0) > 1e-3


@pytest.mark.slow
def test_example_case_is_not_a_scaled_copy():
    model = build_model(load_case("example-load-dependent"))
    rms = {T: simulate(model, 3400.0, torque=T, **RUN).rms() for T in (500.0, 1130.0)}
    assert abs(rms[500.0] / rms[1130.0] / (500.0 / 1130.0) - 1.0) > 1e-2
