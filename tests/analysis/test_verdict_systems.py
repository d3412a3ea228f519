"""The verdict pipeline on forced systems whose regime is known.

* forced van der Pol x'' - mu (1 - x^2) x' + x = A cos(w t): weakly forced at
  the golden-mean frequency ratio the limit cycle becomes an invariant torus
  (quasiperiodic: lambda_1 = 0 exactly, the stroboscopic points fill a closed
  curve); strongly forced at w = 1 it locks onto a period-1 orbit;
* Duffing x'' + delta x' - x + x^3 = gamma cos t (Ueda / Guckenheimer-Holmes):
  gamma = 0.2 a stable period-1 orbit whose two multipliers form a complex
  pair, so |mu| = exp(-delta T / 2) by Liouville (det M = exp(-delta T));
  gamma = 0.4 the chaotic attractor (lambda_1 ~ 0.15 per unit time).
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from gearbif.analysis.verdict import VerdictOptions, classify_forced_system


@njit(cache=True)
def vdp_rhs(t, y, mode, a, out):
    out[0] = y[1]
    out[1] = a[0] * (1.0 - y[0] * y[0]) * y[1] - y[0] + a[1] * np.cos(a[2] * t)


@njit(cache=True)
def vdp_jvp(t, y, mode, a, V, out):
    for j in range(V.shape[1]):
        out[0, j] = V[1, j]
        out[1, j] = (-2.0 * a[0] * y[0] * y[1] - 1.0) * V[0, j] + a[0] * (1.0 - y[0] * y[0]) * V[1, j]


@njit(cache=True)
def duffing_rhs(t, y, mode, a, out):
    out[0] = y[1]
    out[1] = -a[0] * y[1] + y[0] - y[0] ** 3 + a[1] * np.cos(t)


@njit(cache=True)
def duffing_jvp(t, y, mode, a, V, out):
    for j in range(V.shape[1]):
        out[0, j] = V[1, j]
        out[1, j] = (1.0 - 3.0 * y[0] * y[0]) * V[0, j] - a[0] * V[1, j]


GOLDEN = (1.0 + 5.0 ** 0.5) / 2.0


def test_weakly_forced_van_der_pol_torus_is_quasiperiodic():
    v = classify_forced_system(vdp_rhs, vdp_jvp, np.array([0.2, 0.1, GOLDEN]), 2 * np.pi / GOLDEN,
                               np.array([1.0, 0.0]))
    assert (v.regime, v.rule) == ("quasiperiodic", "Q"), v.reasons
    assert v.section.geometry == "curve" and abs(v.section.dimension - 1.0) < 0.15
    lam = v.lyapunov
    assert abs(lam.per_period) + 3 * lam.error_per_period <= 3e-3
    assert v.orbit is None


def test_strongly_forced_van_der_pol_locks_to_a_period_one_orbit_by_proof():
    v = classify_forced_system(vdp_rhs, vdp_jvp, np.array([0.2, 0.5, 1.0]), 2 * np.pi,
                               np.array([1.0, 0.0]))
    assert (v.regime, v.period, v.rule) == ("periodic", 1, "P"), v.reasons
    assert v.orbit.converged and v.orbit.stable and v.orbit.max_multiplier < 1.0
    # the proof costs a few periods, not a fixed budget of hundreds
    assert v.budget["periods"] <= VerdictOptions().transient_periods + 150


def test_duffing_period_one_orbit_has_the_liouville_multiplier_modulus():
    delta = 0.25
    v = classify_forced_system(duffing_rhs, duffing_jvp, np.array([delta, 0.2]), 2 * np.pi,
                               np.array([1.0, 0.0]))
    assert (v.regime, v.period, v.rule) == ("periodic", 1, "P"), v.reasons
    mu = np.array(v.orbit.multipliers)
    assert abs(mu[0].imag) > 0                          # a complex pair ...
    assert abs(mu[0]) == pytest.approx(np.exp(-delta * np.pi), rel=1e-6)   # |mu|^2 = det M


def test_duffing_strong_forcing_is_chaotic_beyond_three_standard_errors():
    v = classify_forced_system(duffing_rhs, duffing_jvp, np.array([0.25, 0.4]), 2 * np.pi,
                               np.array([1.0, 0.0]))
    assert (v.regime, v.rule) == ("chaotic", "C"), v.reasons
    lam = v.lyapunov
    assert lam.exponent - 3 * lam.error > 0
    assert 0.05 < lam.exponent < 0.3          # the known ~0.15 per unit time
    assert v.section.geometry == "cloud"


def test_a_budget_too_small_to_resolve_the_sign_says_undetermined_and_why():
    opts = VerdictOptions(transient_periods=20, probe_periods=40, block_periods=50,
                          max_periods=45, shooting=False)
    v = classify_forced_system(duffing_rhs, duffing_jvp, np.array([0.25, 0.4]), 2 * np.pi,
                               np.array([1.0, 0.0]), options=opts)
    assert v.regime == "undetermined" and v.rule == "U"
    assert v.reasons and ("not estimated" in v.reasons[-1] or "not resolved" in v.reasons[-1])
    assert v.budget["evidence_periods"] <= 50


def test_the_same_inputs_give_the_same_verdict():
    a = classify_forced_system(duffing_rhs, duffing_jvp, np.array([0.25, 0.4]), 2 * np.pi,
                               np.array([1.0, 0.0]))
    b = classify_forced_system(duffing_rhs, duffing_jvp, np.array([0.25, 0.4]), 2 * np.pi,
                               np.array([1.0, 0.0]))
    strip = lambda d: {k: v for k, v in d.items() if k != "budget"}      # noqa: E731
    assert strip(a.to_dict()) == strip(b.to_dict())


def test_duffing_period_five_attractor_is_proven_from_its_return_period():
    """gamma = 0.2604: from (1, 0) the trajectory settles on a period-5 orbit that coexists
    with the stable period-1 orbit (its samples return after 5 forcing periods). The probe's
    return period is shot for first: the verdict is that orbit, proven at the probe, with the
    product of its multipliers exp(-5 delta T) (Liouville); the trajectory, integrated
    independently by scipy, ends on one of its points."""
    from scipy.integrate import solve_ivp

    delta, gamma, T = 0.25, 0.2604, 2 * np.pi
    v = classify_forced_system(duffing_rhs, duffing_jvp, np.array([delta, gamma]), T,
                               np.array([1.0, 0.0]))
    assert (v.regime, v.period, v.rule) == ("periodic", 5, "P"), v.reasons
    mu = np.array(v.orbit.multipliers)
    assert abs(np.prod(mu)) == pytest.approx(np.exp(-delta * 5 * T), rel=1e-6)
    assert v.budget["evidence_periods"] <= VerdictOptions().probe_periods + 5 * 50
    # the orbit's five points (v.final_state is its first) and where the trajectory ends
    rhs = lambda t, y: [y[1], -delta * y[1] + y[0] - y[0] ** 3 + gamma * np.cos(t)]  # noqa: E731
    orbit = solve_ivp(rhs, (0.0, 5 * T), v.final_state, t_eval=T * np.arange(6),
                      method="DOP853", rtol=1e-11, atol=1e-12).y.T
    assert np.linalg.norm(orbit[5] - orbit[0]) < 1e-6                    # period 5 ...
    assert min(np.linalg.norm(orbit[k] - orbit[0]) for k in range(1, 5)) > 0.1   # ... minimal
    end = solve_ivp(rhs, (0.0, 300 * T), [1.0, 0.0], t_eval=[300 * T], method="DOP853",
                    rtol=1e-9, atol=1e-11).y[:, -1]
    assert min(np.linalg.norm(orbit[:5] - end, axis=1)) < 1e-5   # measured 2e-7 (still nearing)
