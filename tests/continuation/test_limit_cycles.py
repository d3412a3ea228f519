"""Limit cycles of autonomous systems, Hopf points and branch switching, against known values.

* Hopf normal form (``FOCUS`` of ``autonomous_systems.py`` with p1 = p2 = mu): cycles r^2 = -mu / s of period exactly 2 pi,
  non-trivial multiplier exp(2 s r^2 2 pi) = exp(-4 pi mu) (supercritical, s = -1).
* Van der Pol x'' - mu (1 - x^2) x' + x = 0: T(1) = 6.663286859323130 (high-precision value,
  e.g. Strogatz, *Nonlinear Dynamics and Chaos*, Ex. 7.6 and the literature cited there);
  small mu, T = 2 pi (1 + mu^2 / 16 - 5 mu^4 / 3072 + O(mu^6)) (Poincare-Lindstedt);
  large mu, Dorodnitsyn's T = (3 - 2 ln 2) mu + 3 a mu^(-1/3) - (2/3) ln(mu) / mu + O(1 / mu)
  with a = 2.338107410459767 the first zero of -Ai.
* Brusselator: Hopf at b = 1 + a^2 with omega = a.
* Twisted bundle: a period doubling and a Neimark-Sacker point of the unit circle cycle
  at known parameters with known multipliers.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from autonomous_systems import BRUSSELATOR, FOCUS, TWISTED
from gearbif.continuation import ContinuationOptions
from gearbif.continuation.cycles import continue_limit_cycle
from gearbif.continuation.equilibria import continue_equilibria, hopf_test
from gearbif.continuation.hopf import continue_from_hopf, cycle_from_hopf
from gearbif.model.case import CaseError
from gearbif.periodic.autonomous import AutonomousFlow
from gearbif.periodic.limit_cycle import LimitCycleOptions, find_limit_cycle
from gearbif.systems import System

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("van_der_pol_example",
                                               ROOT / "examples" / "van_der_pol.py")
vdp_example = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(vdp_example)       # the example's system (van der Pol)

T_VDP_1 = 6.663286859323130
AIRY_ZERO = 2.338107410459767


def _flow(system, parameter, values=None, parameters_at=None):
    return AutonomousFlow(system, parameter, values, parameters_at=parameters_at, rtol=1e-11,
                          atol=1e-13)


@pytest.fixture(scope="module")
def vdp():
    return _flow(vdp_example.VAN_DER_POL, "mu")


@pytest.fixture(scope="module")
def vdp_cycle(vdp):
    return find_limit_cycle(vdp, np.array([2.0, 0.0]), 6.5, 1.0)


def test_van_der_pol_period_at_mu_1(vdp_cycle):
    c = vdp_cycle
    assert c.converged and c.stable
    assert abs(c.period - T_VDP_1) < 1e-9                       # measured 4.5e-12
    assert abs(c.trivial_multiplier - 1.0) < 1e-9
    assert c.multipliers.shape == (1,) and 0 < c.multipliers[0].real < 1e-2
    # Liouville: det M = exp(int_0^T mu (1 - x^2) dt), here by the samples (trapezoid rule)
    x = c.samples[:, 0]
    dt = c.period / (len(x) - 1)
    integral = dt * (np.sum(1 - x ** 2) - 0.5 * (2 - x[0] ** 2 - x[-1] ** 2))
    assert abs(np.log(np.linalg.det(c.monodromy)) - integral) < 1e-3 * abs(integral)


def test_van_der_pol_small_mu_expansion(vdp, vdp_cycle):
    br = continue_limit_cycle(vdp, vdp_cycle, p_min=0.1, p_max=1.0,
                              options=ContinuationOptions(ds=0.1, ds_max=0.3, direction=-1,
                                                          newton_tol=1e-9))
    assert br.status == "bound" and br.p[-1] == pytest.approx(0.1)
    mu = br.p
    lindstedt = 2 * np.pi * (1 + mu ** 2 / 16 - 5 * mu ** 4 / 3072)
    small = mu <= 0.7
    assert small.sum() >= 3
    # the remainder is O(mu^6): measured coefficient 2.4e-3 ... 2.9e-3
    assert np.all(np.abs(br.period - lindstedt)[small] <= 5e-3 * mu[small] ** 6 + 1e-9)
    assert np.all(br.stable) and np.all(br.trivial_multiplier_error < 1e-9)
    np.testing.assert_allclose(br.amplitude[:, 0], 2.0, atol=1e-2)   # x amplitude -> 2


@pytest.mark.slow
def test_van_der_pol_relaxation_asymptotics(vdp, vdp_cycle):
    br = continue_limit_cycle(vdp, vdp_cycle, p_min=1.0, p_max=20.0,
                              options=ContinuationOptions(ds=0.1, ds_max=1.0, newton_tol=1e-9))
    assert br.status == "bound" and br.p[-1] == pytest.approx(20.0)
    mu, T = br.p, br.period
    two = (3 - 2 * math.log(2)) * mu + 3 * AIRY_ZERO * mu ** (-1 / 3)
    three = two - 2 / 3 * np.log(mu) / mu
    big = mu >= 10
    assert big.sum() >= 3
    # remainder O(1/mu) (measured (T - three) mu = -1.60 ... -1.52 on [10, 20])
    assert np.all(np.abs(T - three)[big] * mu[big] < 2.0)
    assert np.all(np.abs(T - three)[big] < np.abs(T - two)[big])
    assert np.all(np.diff(T) > 0)


@pytest.mark.parametrize("s", [-1.0, 1.0])
def test_hopf_normal_form(s):
    flow = _flow(FOCUS, "mu", {"s": s}, lambda mu: {"p1": mu, "p2": mu})
    eq = continue_equilibria(flow, np.zeros(2), -0.5, p_min=-0.5, p_max=0.5,
                             options=ContinuationOptions(ds=0.05, ds_max=0.1))
    assert eq.status == "bound" and len(eq.hopf_points) == 1
    h = eq.hopf_points[0]
    assert h.located and abs(h.p) < 1e-9 and abs(h.omega - 1.0) < 1e-9
    assert np.all(eq.stable[eq.p < -1e-9]) and not np.any(eq.stable[eq.p > 1e-9])
    q = h.eigenvector
    J = flow.jacobian(h.x, h.p)
    np.testing.assert_allclose(J @ q, 1j * h.omega * q, atol=1e-9)
    assert abs(q.real @ q.imag) < 1e-12 and abs(np.linalg.norm(q.real) - 1) < 1e-12

    br = continue_from_hopf(flow, h, p_min=-0.3, p_max=0.3,
                            options=ContinuationOptions(ds=0.02, ds_max=0.05, newton_tol=1e-9))
    assert br.status == "bound" and len(br) >= 5
    assert np.all(br.p * s < 0)                                   # the side of the family
    r2 = np.sum(br.x0 ** 2, axis=1)
    np.testing.assert_allclose(r2, -br.p / s, atol=1e-9)          # measured 7e-11
    np.testing.assert_allclose(br.period, 2 * np.pi, atol=1e-9)   # measured 8e-13
    np.testing.assert_allclose(br.multipliers[:, 0].real, np.exp(4 * np.pi * s * r2),
                               rtol=1e-7)
    assert np.all(br.stable == (s < 0))


def test_brusselator_hopf_and_first_cycles():
    a = 1.5
    flow = _flow(BRUSSELATOR, "b", {"a": a})
    eq = continue_equilibria(flow, np.array([a, 2 / a]), 2.0, p_min=2.0, p_max=4.0,
                             options=ContinuationOptions(ds=0.05, ds_max=0.2))
    (h,) = eq.hopf_points
    assert abs(h.p - (1 + a * a)) < 1e-9 and abs(h.omega - a) < 1e-9
    np.testing.assert_allclose(h.x, [a, h.p / a], atol=1e-9)
    periods = []
    for eps in (0.02, 0.01):
        c = cycle_from_hopf(flow, h, eps)
        assert c.converged and c.stable and c.p > h.p       # supercritical
        # the cycle closes under an independent integrator
        sol = solve_ivp(lambda t, y: [a - (c.p + 1) * y[0] + y[0] ** 2 * y[1],
                                      c.p * y[0] - y[0] ** 2 * y[1]],
                        (0, c.period), c.x0, rtol=1e-12, atol=1e-12, method="DOP853")
        np.testing.assert_allclose(sol.y[:, -1], c.x0, atol=1e-8)
        periods.append(c.period - 2 * np.pi / a)
    # period and parameter offsets are O(eps^2): halving eps divides them by ~4
    assert 3.0 < periods[0] / periods[1] < 5.0
    br = continue_from_hopf(flow, h, p_min=2.0, p_max=4.0,
                            options=ContinuationOptions(ds=0.02, ds_max=0.1, newton_tol=1e-9))
    assert br.status == "bound" and br.p[-1] == pytest.approx(4.0)
    assert np.all(np.diff(br.amplitude[:, 0]) > 0) and np.all(br.stable)
    assert br.counters["segments"] >= 2                   # the section was renewed
    assert f"after {br.counters['continuation_steps']} steps" in br.stop_reason
    d = br.to_dict()
    assert d["gearbif_version"] and d["p"] == br.p.tolist() and d["parameter"] == "b"


def test_neutral_saddle_is_not_a_hopf_point():
    # the focus with p1 = 3 + p, p2 = -3: real eigenvalues (|p1 - p2| > 2) summing to p
    flow = _flow(FOCUS, "p", {"p2": -3.0, "s": -1.0}, lambda p: {"p1": 3.0 + p})
    eq = continue_equilibria(flow, np.zeros(2), -0.5, p_min=-0.5, p_max=0.5,
                             options=ContinuationOptions(ds=0.1, ds_max=0.2))
    assert eq.hopf_points == ()
    (ns,) = eq.specials("neutral_saddle")
    assert abs(ns.p) < 1e-9


def test_hopf_test_function_is_the_bialternate_determinant():
    rng = np.random.default_rng(3)
    for n in (2, 3, 4):
        A = rng.normal(size=(n, n))
        lam = np.linalg.eigvals(A)
        # det(2 A (.) I) = prod_{i<j} (lambda_i + lambda_j); for n = 2 it is the trace
        prod = np.prod([lam[i] + lam[j] for i in range(n) for j in range(i + 1, n)]).real
        m = n * (n - 1) // 2
        assert hopf_test(lam) == pytest.approx(np.sign(prod) * abs(prod) ** (1 / m), rel=1e-10)
    assert hopf_test(np.array([0.3 + 1j, 0.3 - 1j])) == pytest.approx(0.6)


def test_bad_input(vdp):
    with pytest.raises(CaseError, match="period"):
        find_limit_cycle(vdp, np.array([2.0, 0.0]), -1.0, 1.0)
    with pytest.raises(CaseError, match="x0: the vector field vanishes"):
        find_limit_cycle(vdp, np.zeros(2), 6.0, 1.0)
    with pytest.raises(CaseError, match="x0"):
        find_limit_cycle(vdp, np.zeros(3), 6.0, 1.0)
    bad = find_limit_cycle(vdp, np.array([2.0, 0.0]), 6.5, 1.0,
                           options=LimitCycleOptions(max_iter=0))
    assert not bad.converged and "maximum iterations" in bad.status
    with pytest.raises(CaseError, match="cycle: not converged"):
        continue_limit_cycle(vdp, bad, p_max=2.0)
    with pytest.raises(CaseError, match="options.tol"):
        LimitCycleOptions(tol=2.0)
    with pytest.raises(CaseError, match="parameter: 'nu' is not a parameter"):
        AutonomousFlow(vdp_example.VAN_DER_POL, "nu")
    forced = System("forced_vdp", vdp_example.rhs, {"mu": 1.0}, n=2, forcing_period=1.0)
    with pytest.raises(CaseError, match="system: forced_vdp is forced"):
        AutonomousFlow(forced, "mu")
    with pytest.raises(CaseError, match="system: must be a gearbif.systems.System"):
        AutonomousFlow(vdp_example.rhs, "mu")


@pytest.fixture(scope="module")
def twisted():
    def build(a_of_p, b, kappa):
        return _flow(TWISTED, "p", {"b": b, "kappa": kappa}, lambda p: {"a": a_of_p(p)})
    return build


def test_period_doubling_of_a_cycle(twisted):
    flow = twisted(lambda p: p - 0.5, 0.5, 0.5)        # transverse rates p and p - 1
    c = find_limit_cycle(flow, np.array([1.0, 0, 0, 0]), 6.3, -0.3)
    assert c.converged and abs(c.period - 2 * np.pi) < 1e-10
    np.testing.assert_allclose(sorted(c.multipliers.real),
                               sorted([-np.exp(-0.6 * np.pi), -np.exp(-2.6 * np.pi),
                                       np.exp(-4 * np.pi)]), rtol=1e-7, atol=1e-11)
    br = continue_limit_cycle(flow, c, p_min=-0.3, p_max=0.3,
                              options=ContinuationOptions(ds=0.05, ds_max=0.1))
    (pd,) = br.special_points
    assert pd.kind == "period_doubling" and pd.located and abs(pd.p) < 1e-9
    assert abs(pd.data["multiplier"] + 1) < 1e-9
    assert np.all(br.stable == (br.p < 0))


def test_neimark_sacker_of_a_cycle(twisted):
    flow = twisted(lambda p: p, 0.0, 0.3)              # transverse pair exp(2 pi (p +- 0.3 i))
    c = find_limit_cycle(flow, np.array([1.0, 0, 0, 0]), 6.3, -0.3)
    br = continue_limit_cycle(flow, c, p_min=-0.3, p_max=0.3,
                              options=ContinuationOptions(ds=0.05, ds_max=0.1))
    (ns,) = br.special_points
    assert ns.kind == "neimark_sacker" and abs(ns.p) < 1e-9
    mu = ns.data["multiplier"]
    assert abs(abs(mu) - 1) < 1e-9 and abs(np.angle(mu) - 0.6 * np.pi) < 1e-9
