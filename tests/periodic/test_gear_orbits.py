"""Shooting and Floquet multipliers on the gear model (paper cases).

(a) linear meshes (b = 0): multipliers against an independently integrated
monodromy (numpy Jacobian from the model matrices, scipy DOP853 at rtol 1e-12);
(b) rotational case at a frequency where the orbit loses contact: quadratic
Newton, monodromy = finite differences of the flow map, Liouville's formula,
stability labels against direct simulation, grazing margins;
(c) full translational case: Liouville's formula det M = exp(int tr J).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from gearbif import build_model, load_case, simulate
from gearbif.integrate.flow import gear_flow
from gearbif.kernels import gear as gk
from gearbif.model.case import CaseError
from gearbif.periodic import (GearFlowMap, ShootingOptions, find_periodic_orbit, floquet,
                              gear_periodic_orbit, grazing_margins, orbit_samples)

F_LOSS = 1800.0        # rotational case: ring-planet contact loss once per mesh period
                       # (rot_model, rot_orbit at F_LOSS: conftest.py)


def numpy_jacobian(model, f):
    """J(tau) of the linear (b = 0) gear model built from the model matrices, not the kernel."""
    A = model.arrays
    n = model.n
    W = model.lin.w
    minv = 1.0 / model.lin.mass
    C = model.damping + (W.T * model.damping_switch) @ W

    def jac(tau):
        h = np.arange(1, A.kc.shape[1] + 1)
        k = A.kbar + A.kc @ np.cos(2 * np.pi * h * tau) + A.ks @ np.sin(2 * np.pi * h * tau)
        K = model.lin.k_bearing + (W.T * k) @ W
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        J[n:, :n] = -(minv[:, None] * K) / f ** 2
        J[n:, n:] = -(minv[:, None] * C) / f
        return J

    return jac


def liouville_log_det(model, f, k, event_tau=(), event_index=(), event_sign=(), mode0=None):
    """int_0^k tr J dtau: -k tr(M^-1 C)/f minus the switched mesh dampers while in contact.

    (det S = 1 at contact events: the jump of the field is in the accelerations,
    orthogonal to the gradient of the event function, which has position entries only.)
    """
    minv = 1.0 / model.lin.mass
    W = model.lin.w
    total = -k * np.sum(minv * np.diag(model.damping)) / f
    cs = model.damping_switch
    for m in np.flatnonzero(cs):
        # contact time of mesh m: replay the contact state (kernel gear_on_event rules)
        mode, t, tc = int(mode0[m]), 0.0, 0.0
        for tau, i, sgn in zip(event_tau, event_index, event_sign):
            if i // 2 != m:
                continue
            if mode != 0:
                tc += tau - t
            t = tau
            mode = (1 if sgn > 0 else 0) if i % 2 == 0 else (0 if sgn > 0 else -1)
        if mode != 0:
            tc += k - t
        total -= cs[m] * np.sum(minv * W[m] ** 2) / f * tc
    return total


def fd_monodromy(fm, x, p, rel=1e-5):
    scale = np.abs(x).max()
    cols = []
    for j in range(x.size):
        h = rel * max(abs(x[j]), 0.1 * scale)
        e = np.zeros_like(x)
        e[j] = h
        cols.append((fm(x + e, p)[0] - fm(x - e, p)[0]) / (2 * h))
    return np.column_stack(cols)


# ---------------------------------------------------------------- (a) linear meshes

def test_linear_gear_multipliers_match_independent_monodromy():
    case = load_case("masoumi2015-rotational")
    case = case.with_(sun_planet=dataclasses.replace(case.sun_planet, half_backlash=0.0),
                      ring_planet=dataclasses.replace(case.ring_planet, half_backlash=0.0))
    model = build_model(case)
    f = 2300.0
    orbit = gear_periodic_orbit(model, f, transient_periods=0)
    assert orbit.converged and orbit.iterations <= 2          # linear: F is affine
    assert all(v["separations"] == 0 for v in orbit.contact_signature.values())
    jac = numpy_jacobian(model, f)
    args = model.args(f)
    Jk = np.empty((2 * model.n, 2 * model.n))
    for tau in (0.0, 0.37, 0.81):
        gk.gear_jacobian(tau, orbit.x0, np.ones(model.n_mesh, np.int64), args, Jk)
        np.testing.assert_allclose(Jk, jac(tau), rtol=1e-12, atol=1e-12 * np.abs(Jk).max())
    n2 = 2 * model.n
    sol = solve_ivp(lambda t, v: (jac(t) @ v.reshape(n2, n2)).ravel(), (0.0, 1.0),
                    np.eye(n2).ravel(), method="DOP853", rtol=1e-12, atol=1e-14)
    assert sol.success
    M_ref = sol.y[:, -1].reshape(n2, n2)
    mu_ref, _ = floquet(M_ref)
    np.testing.assert_allclose(orbit.multipliers, mu_ref, rtol=0, atol=1e-8)
    np.testing.assert_allclose(orbit.monodromy, M_ref, rtol=0, atol=1e-8 * np.abs(M_ref).max())
    assert orbit.stable == bool(np.all(np.abs(mu_ref) < 1))


# ---------------------------------------------------------------- (b) rotational, contact loss

def test_rotational_orbit_loses_contact_and_newton_is_quadratic(rot_model, rot_orbit):
    o = gear_periodic_orbit(rot_model, F_LOSS, transient_periods=20,
                            options=ShootingOptions(relaxation_periods=20, jacobian="newton"))
    assert o.converged, o.status
    assert o.period_k == 1 and o.period == pytest.approx(1 / F_LOSS, rel=1e-15)
    assert o.parameters == {"mesh_frequency": F_LOSS, "torque": rot_model.case.sun_torque}
    sig = o.contact_signature
    for n in (1, 2, 3):
        assert sig[f"ring-planet{n}"]["separations"] == 1 and sig[f"ring-planet{n}"]["drive_contacts"] == 1
        assert sig[f"sun-planet{n}"]["separations"] == 0
        assert sig[f"ring-planet{n}"]["back_contacts"] == 0
    r = np.array(o.residual_history)
    assert r.size >= 4 and r[-1] <= 1e-9 * np.linalg.norm(o.x0)
    # quadratic: the error exponent roughly doubles per step above the noise floor
    e = r / np.linalg.norm(o.x0)
    big = e[e > 1e-13]
    orders = np.log(big[2:]) / np.log(big[1:-1])
    assert big.size >= 3 and np.all(orders > 1.5), e
    # Newton from a shorter transient lands on the same orbit
    o2 = gear_periodic_orbit(rot_model, F_LOSS, transient_periods=200)
    assert np.linalg.norm(o2.x0 - o.x0) <= 1e-8 * np.linalg.norm(o.x0)


@pytest.mark.parametrize("jacobian", ["broyden", "chord"])
def test_reused_monodromy_reaches_the_newton_orbit_and_multipliers(rot_model, rot_orbit, jacobian):
    """Broyden (the default, ``rot_orbit``) and chord iterates integrate plain periods; the
    orbit is Newton's to the tolerance and its multipliers come from a fresh monodromy."""
    newton = gear_periodic_orbit(rot_model, F_LOSS, transient_periods=20,
                                 options=ShootingOptions(relaxation_periods=20, jacobian="newton"))
    o = rot_orbit if jacobian == "broyden" else gear_periodic_orbit(
        rot_model, F_LOSS, transient_periods=20,
        options=ShootingOptions(relaxation_periods=20, jacobian=jacobian))
    assert o.converged and newton.converged
    # both within tol = 1e-9 |x| of the fixed point; M - I is well conditioned here
    scale = np.linalg.norm(newton.x0)
    assert np.linalg.norm(o.x0 - newton.x0) <= 1e-8 * scale
    assert o.residual_norm <= 1e-9 * scale
    # the multipliers are the monodromy's at the returned state: the same integration
    _, M, _ = GearFlowMap(rot_model, 1, rtol=1e-10)(o.x0, F_LOSS, with_monodromy=True)
    np.testing.assert_array_equal(o.monodromy, M)
    np.testing.assert_allclose(o.multipliers, newton.multipliers, rtol=0, atol=1e-7)
    # cost: every iterate and line-search trial is a plain period; monodromies only at the
    # start, at refreshes and at the converged point
    c = o.counters
    assert c["monodromy_evaluations"] == 2 + c["jacobian_refreshes"]
    assert c["flow_evaluations"] > c["monodromy_evaluations"]
    assert newton.counters["monodromy_evaluations"] == newton.counters["flow_evaluations"]


def test_rotational_monodromy_matches_finite_differences_and_liouville(rot_model, rot_orbit):
    o = rot_orbit
    fm = GearFlowMap(rot_model, 1, rtol=1e-12)
    _, M, info = fm(o.x0, F_LOSS, with_monodromy=True)
    M_fd = fd_monodromy(fm, o.x0, F_LOSS)
    assert np.abs(M_fd - M).max() <= 1e-6 * np.abs(M).max()
    assert np.abs(o.monodromy - M).max() <= 1e-7 * np.abs(M).max()   # rtol 1e-10 vs 1e-12
    # Liouville (tr J = -tr(M^-1 C)/f, det S = 1): to the integration accuracy
    expected = liouville_log_det(rot_model, F_LOSS, 1)
    log_det = np.linalg.slogdet(o.monodromy)
    assert log_det.sign > 0 and log_det.logabsdet == pytest.approx(expected, abs=1e-8)
    assert np.linalg.slogdet(M).logabsdet == pytest.approx(expected, abs=1e-10)    # rtol 1e-12


def test_switched_mesh_damping_saltation(rot_model):
    """Mesh dampers acting only in contact: the field jumps at every separation.

    The saltation matrices make the monodromy agree with finite differences and
    Liouville's formula count the dampers only over the contact intervals.
    """
    case = load_case("masoumi2015-rotational")
    case = case.with_(damping=dataclasses.replace(case.damping, mesh_damping="contact"),
                      ring_planet=dataclasses.replace(case.ring_planet, damping=800.0))
    model = build_model(case)
    assert np.all(model.damping_switch[3:] == 800.0)
    o = gear_periodic_orbit(model, F_LOSS, transient_periods=50)
    assert o.converged and o.contact_signature["ring-planet1"]["separations"] == 1
    fm = GearFlowMap(model, 1, rtol=1e-12)
    _, M, info = fm(o.x0, F_LOSS, with_monodromy=True)
    assert np.abs(fd_monodromy(fm, o.x0, F_LOSS) - M).max() <= 1e-6 * np.abs(M).max()
    expected = liouville_log_det(model, F_LOSS, 1, info.event_time, info.event_index,
                                 info.event_sign, info.mode_start)
    assert np.linalg.slogdet(M).logabsdet == pytest.approx(expected, abs=1e-8)
    # without the contact intervals the formula would be off by far more than that
    assert abs(expected - liouville_log_det(model, F_LOSS, 1, mode0=np.ones(6))) > 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("f, stable", [(F_LOSS, True), (8750.0, False)])
def test_stability_label_agrees_with_direct_simulation(rot_model, f, stable):
    """Perturb along the leading Floquet vector and simulate: shrinks iff stable."""
    o = gear_periodic_orbit(rot_model, f)
    assert o.converged and o.stable == stable
    v = o.floquet_vectors[:, 0].real
    v /= np.linalg.norm(v)
    d0 = 1e-4 * np.linalg.norm(o.x0)
    q0, v0 = o.to_si(rot_model)
    qp, vp = rot_model.from_kernel_state(o.x0 + d0 * v, f)
    periods = 30
    sim = simulate(rot_model, f, initial_state=(qp, vp), transient_periods=0, periods=periods,
                   samples_per_period=1, rtol=1e-10)
    assert sim.success
    final = rot_model.to_kernel_state(sim.final_q, sim.final_v, f)
    ratio = np.linalg.norm(final - o.x0) / d0
    assert (ratio < 1) == stable
    # linear regime: the growth/decay is about |mu_0|^periods (within the transient of the
    # other components)
    assert abs(math.log(ratio) / periods - math.log(abs(o.multipliers[0]))) < 0.05
    # and simulate agrees the unperturbed orbit is periodic (its SI start state)
    sim0 = simulate(rot_model, f, initial_state=(q0, v0), transient_periods=0, periods=1,
                    samples_per_period=50, rtol=1e-10)
    back = rot_model.to_kernel_state(sim0.final_q, sim0.final_v, f)
    assert np.linalg.norm(back - o.x0) <= 1e-7 * np.linalg.norm(o.x0)
    if f == F_LOSS:
        assert any(ev.mesh_name.startswith("ring") and ev.after == "separated" for ev in sim0.events)


@pytest.mark.slow
def test_period_two_orbit_beyond_the_flip(rot_model):
    """At 8750 Hz the period-one orbit has a real multiplier < -1 (flip): a stable
    period-two orbit exists, with sun-planet contact loss once per two mesh periods."""
    f = 8750.0
    o1 = gear_periodic_orbit(rot_model, f)
    assert o1.converged and not o1.stable
    assert abs(o1.multipliers[0].imag) < 1e-12 and o1.multipliers[0].real < -1
    o2 = gear_periodic_orbit(rot_model, f, period=2, transient_periods=400)
    assert o2.converged and o2.stable and o2.period_k == 2
    assert o2.period == pytest.approx(2 / f, rel=1e-15)
    assert o2.contact_signature["sun-planet1"]["separations"] == 1
    # a genuine period-two orbit: one mesh period does not close it
    x1, _, _ = GearFlowMap(rot_model, 1)(o2.x0, f)
    assert np.linalg.norm(x1 - o2.x0) > 0.1 * np.linalg.norm(o2.x0)
    # the two mesh periods differ: the teeth separate in only one of them
    s = orbit_samples(rot_model, o2, 50)
    assert s.t.size == 100
    assert [bool(np.any(s.contact[:50, 0] == 0)), bool(np.any(s.contact[50:, 0] == 0))].count(True) == 1


def test_orbit_samples_and_grazing_margins(rot_model, rot_orbit):
    o = rot_orbit
    s = orbit_samples(rot_model, o, 100)
    assert s.status == "ok" and s.q.shape == (100, rot_model.n)
    assert s.t[1] == pytest.approx(1 / (100 * F_LOSS))
    q0, v0 = o.to_si(rot_model)
    np.testing.assert_allclose(s.q[0], q0, rtol=1e-14)
    assert s.rms("sun.u") > 0 and s.peak_to_peak("sun.u") > 2 * s.rms("sun.u")
    # contact state along the orbit: ring-planet meshes separated part of the time
    assert 0 < np.mean(s.contact[:, 3] == 0) < 1 and np.all(s.contact[:, :3] == 1)
    g = grazing_margins(rot_model, o)
    b = rot_model.case.ring_planet.half_backlash
    assert g.status == "ok"
    for m, name in enumerate(g.mesh_names):
        sep = o.contact_signature[name]["separations"] > 0
        assert (g.loss[m] < 0) == sep and g.back[m] > 0
    # accuracy of the refined minima against Brent on independent point integrations
    args = rot_model.args(F_LOSS)
    out = np.empty(2 * rot_model.n_mesh)

    def h(tau, j):
        fr = gear_flow(rot_model, args, o.x0, 0.0, tau, rtol=1e-12, atol=1e-20)
        gk.gear_events(tau, fr.y_end, fr.mode_end, args, out)
        return out[j]

    for m in (0, 3):
        t0 = g.loss_tau[m]
        res = minimize_scalar(h, bounds=(t0 - 0.01, t0 + 0.01), args=(2 * m,), method="bounded",
                              options={"xatol": 1e-9})
        assert abs(res.fun - g.loss[m]) <= 1e-9 * b, (res.fun, g.loss[m])
    tf = g.test_functions()
    assert tf.shape == (12,) and np.all(np.sign(tf[:6]) == np.sign(g.loss))


# ---------------------------------------------------------------- (c) translational case

@pytest.mark.slow
def test_translational_orbit_liouville():
    model = build_model(load_case("masoumi2015-translational"))
    f = 8500.0
    o = gear_periodic_orbit(model, f)
    assert o.converged, o.status
    assert sum(v["separations"] for v in o.contact_signature.values()) > 0
    assert o.monodromy.shape == (36, 36)
    expected = liouville_log_det(model, f, 1)
    log_det = np.linalg.slogdet(o.monodromy)
    # the 36 multipliers span exp(-10) in product: the strongly damped fast modes
    # (up to 183 kHz) carry an error ~ rtol in log det
    assert log_det.sign > 0 and log_det.logabsdet == pytest.approx(expected, rel=1e-6)
    assert np.sum(np.log(np.abs(o.multipliers))) == pytest.approx(expected, rel=1e-6)
    _, M, _ = GearFlowMap(model, 1, rtol=1e-12)(o.x0, f, with_monodromy=True)
    assert np.linalg.slogdet(M).logabsdet == pytest.approx(expected, rel=1e-8)
    # the leading (stability-deciding) multipliers are converged far better
    mu12, _ = floquet(M)
    np.testing.assert_allclose(o.multipliers[:4], mu12[:4], rtol=0, atol=1e-9)


# ---------------------------------------------------------------- API errors

def test_gear_flowmap_torque_parameter_and_errors(rot_model, rot_orbit):
    with pytest.raises(CaseError, match="fixed.mesh_frequency"):
        GearFlowMap(rot_model, 1, parameter="torque")
    with pytest.raises(CaseError, match="parameter"):
        GearFlowMap(rot_model, 1, parameter="speed")
    with pytest.raises(CaseError, match="period"):
        GearFlowMap(rot_model, 0)
    with pytest.raises(CaseError, match="initial"):
        gear_periodic_orbit(rot_model, F_LOSS, initial=np.zeros(3))
    # the same orbit as a zero of F(x, T) at fixed f: Newton from it converges at once
    fm = GearFlowMap(rot_model, 1, parameter="torque", fixed={"mesh_frequency": F_LOSS})
    T = rot_model.case.sun_torque
    o = find_periodic_orbit(fm, rot_orbit.x0, T)
    assert o.converged and o.iterations == 0 and o.parameter == "torque"
    np.testing.assert_allclose(o.multipliers, rot_orbit.multipliers, atol=1e-12)
    # started from a previous orbit at another frequency (converted through SI)
    o3 = gear_periodic_orbit(rot_model, F_LOSS + 10.0, initial=rot_orbit,
                             options=ShootingOptions(max_iter=15))
    assert o3.converged and o3.iterations >= 1
