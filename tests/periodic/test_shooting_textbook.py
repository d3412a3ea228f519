"""Shooting and Floquet multipliers on textbook systems with known answers.

x'' + c x' + (a + e cos(W t)) x + beta x^3 = F cos(W t) (tests/periodic/periodic_systems.py):
forced linear oscillator (exact orbit and multipliers), Mathieu/Hill equation
(multipliers against an independent scipy monodromy), forced Duffing
(Liouville's formula, coexisting stable/unstable orbits vs simulation).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from periodic_systems import hill_duffing_jvp, hill_duffing_rhs, jac_numpy, params, rhs_numpy
from scipy.integrate import solve_ivp

from gearbif.periodic import (OdeFlowMap, ShootingOptions, ShootingSystem, find_periodic_orbit,
                              floquet, is_stable, stability_margin)


def flowmap(p, period_k=1, rtol=1e-12, atol=1e-14):
    """Flow map of the oscillator family; the parameter is the forcing frequency W."""
    return OdeFlowMap(hill_duffing_rhs, hill_duffing_jvp,
                      lambda W: np.array([*p[:5], W]), lambda W: 2 * math.pi / W, 2,
                      period_k=period_k, rtol=rtol, atol=atol, parameter="W")


def scipy_monodromy(p, x0, T):
    """Independent monodromy: scipy DOP853 on the 2 + 4 variational system at rtol 1e-12."""
    def f(t, u):
        y = u[:2]
        V = u[2:].reshape(2, 2)
        return np.concatenate([rhs_numpy(t, y, p), (jac_numpy(t, y, p) @ V).ravel()])

    sol = solve_ivp(f, (0.0, T), np.concatenate([x0, np.eye(2).ravel()]), method="DOP853",
                    rtol=1e-12, atol=1e-14)
    assert sol.success
    return sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2)


# ---------------------------------------------------------------- forced linear oscillator

@pytest.mark.parametrize("period_k", [1, 2])
def test_forced_linear_oscillator_exact_orbit_and_multipliers(period_k):
    zeta, w, F, W = 0.05, 1.3, 0.7, 1.0
    p = params(c=2 * zeta * w, a=w * w, F=F, W=W)
    orbit = find_periodic_orbit(flowmap(p, period_k), np.array([0.3, -0.2]), W)
    assert orbit.converged and orbit.iterations <= 2   # F is affine: one Newton step
    # x_p = A cos(W t - phi): A = F / sqrt((w^2 - W^2)^2 + (2 zeta w W)^2)
    A = F / math.hypot(w * w - W * W, 2 * zeta * w * W)
    phi = math.atan2(2 * zeta * w * W, w * w - W * W)
    np.testing.assert_allclose(orbit.x0, [A * math.cos(phi), A * W * math.sin(phi)],
                               rtol=0, atol=1e-10 * A)
    T = period_k * 2 * math.pi / W
    assert orbit.period == pytest.approx(T, rel=1e-15) and orbit.period_k == period_k
    lam = -zeta * w + 1j * w * math.sqrt(1 - zeta ** 2)
    exact = np.exp(np.array([lam, np.conj(lam)]) * T)
    mu = orbit.multipliers
    assert abs(mu[0]) >= abs(mu[1])
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(exact), rtol=0, atol=1e-11)
    assert orbit.stable and orbit.stability_margin == pytest.approx(1 - math.exp(-zeta * w * T), abs=1e-11)
    assert orbit.contact_signature == {}


def test_shooting_system_caches_one_flow_for_residual_and_jacobian():
    p = params(c=0.1, a=1.0, F=0.5, W=1.4)
    fm = flowmap(p)
    sys = ShootingSystem(fm)
    x = np.array([0.1, 0.2])
    F = sys.residual(x, 1.4)
    J = sys.jacobian(x, 1.4)
    assert fm.counters.flow_evaluations == 1 and fm.counters.monodromy_evaluations == 1
    x_end, M, info = fm(x, 1.4, with_monodromy=True)
    np.testing.assert_array_equal(F, x_end - x)
    np.testing.assert_array_equal(J, M - np.eye(2))
    assert info.ok and info.counters["rhs_evaluations"] > 0


# ---------------------------------------------------------------- Mathieu / Hill equation

@pytest.mark.parametrize("delta, eps, c, expect", [
    (0.25, 0.1, 0.0, "unstable"),      # inside the first (period-2) tongue
    (0.5, 0.1, 0.0, "elliptic"),       # between the tongues: |mu| = 1, not asymptotically stable
    (0.5, 0.1, 0.02, "stable"),        # damped: inside the unit circle
    (0.25, 0.2, 0.02, "unstable"),     # damped but parametrically excited
])
def test_hill_multipliers_match_independent_monodromy(delta, eps, c, expect):
    """Forced Hill equation x'' + c x' + (delta + eps cos t) x = cos t.

    Its unique periodic orbit (M - I is regular) has the multipliers of the
    Mathieu equation: shooting finds it also when it is unstable.
    """
    p = params(c=c, a=delta, e=eps, F=1.0, W=1.0)
    fm = flowmap(p)
    orbit = find_periodic_orbit(fm, np.array([0.0, 0.0]), 1.0)
    assert orbit.converged and orbit.iterations <= 2     # affine F
    T = 2 * math.pi
    x_ref, M_ref = scipy_monodromy(p, orbit.x0, T)
    np.testing.assert_allclose(x_ref, orbit.x0, rtol=0, atol=1e-9 * np.linalg.norm(orbit.x0))
    mu_ref, _ = floquet(M_ref)
    np.testing.assert_allclose(orbit.multipliers, mu_ref, rtol=0, atol=1e-9)
    # Liouville: det M = exp(-c T)
    assert np.prod(orbit.multipliers).real == pytest.approx(math.exp(-T * c), rel=1e-10)
    trace = np.trace(orbit.monodromy)
    if expect == "unstable":
        # first tongue: both multipliers real and negative (period-2 instability)
        assert not orbit.stable and orbit.stability_margin < 0
        assert np.all(np.abs(orbit.multipliers.imag) < 1e-12) and np.all(orbit.multipliers.real < 0)
        assert trace < -2 * math.exp(-math.pi * c)
    elif expect == "elliptic":
        assert abs(trace) < 2
        np.testing.assert_allclose(np.abs(orbit.multipliers), 1.0, atol=1e-10)
        assert not orbit.stable           # |mu| = 1 is not < 1 - tiny
    else:
        assert orbit.stable and orbit.stability_margin > 0


def test_mathieu_trivial_orbit_monodromy():
    p = params(a=0.25, e=0.1, W=1.0)
    orbit = find_periodic_orbit(flowmap(p), np.zeros(2), 1.0)
    _, M_ref = scipy_monodromy(p, np.zeros(2), 2 * math.pi)
    np.testing.assert_allclose(orbit.monodromy, M_ref, rtol=0, atol=1e-8)


def test_mathieu_unstable_growth_matches_leading_multiplier():
    """Started on the leading Floquet vector, the distance to the orbit grows by |mu_0| per period."""
    p = params(a=0.25, e=0.1, F=1.0, W=1.0)
    fm = flowmap(p)
    orbit = find_periodic_orbit(fm, np.zeros(2), 1.0)
    v = orbit.floquet_vectors[:, 0].real
    x = orbit.x0 + 1e-3 * v / np.linalg.norm(v)
    for _ in range(5):
        x, _, _ = fm(x, 1.0)
    growth = np.linalg.norm(x - orbit.x0) / 1e-3
    assert growth == pytest.approx(abs(orbit.multipliers[0]) ** 5, rel=1e-8)


# ---------------------------------------------------------------- forced Duffing

DUFFING = dict(c=0.1, a=1.0, beta=0.2, F=0.3)
W_HYST = 1.2     # three coexisting period-one orbits (harmonic balance: A = 0.85, 1.24, 1.90)


def harmonic_balance_guesses(W):
    c, beta, F = DUFFING["c"], DUFFING["beta"], DUFFING["F"]
    a, k = 1 - W * W, 0.75 * beta
    s = np.roots([k * k, 2 * a * k, a * a + (c * W) ** 2, -F * F])
    amps = np.sort(np.sqrt(s[(np.abs(s.imag) < 1e-9) & (s.real > 0)].real))
    out = []
    for A in amps:
        phi = math.atan2(c * W, a + k * A * A)
        out.append((A, np.array([A * math.cos(phi), A * W * math.sin(phi)])))
    return out


def test_duffing_coexisting_orbits_liouville_and_stability_by_simulation():
    p = params(**DUFFING, W=W_HYST)
    fm = flowmap(p)
    guesses = harmonic_balance_guesses(W_HYST)
    assert len(guesses) == 3
    T = 2 * math.pi / W_HYST
    orbits = [find_periodic_orbit(fm, x0, W_HYST) for _, x0 in guesses]
    for (A, _), o in zip(guesses, orbits):
        assert o.converged, o.status
        assert max(o.residual_history[-1], 0) <= 1e-9 * np.linalg.norm(o.x0)
        # Liouville: det M = exp(int tr J dt) = exp(-c T) exactly (tr J = -c)
        assert np.prod(o.multipliers).real == pytest.approx(math.exp(-DUFFING["c"] * T), rel=1e-10)
        # amplitude of the orbit near the harmonic-balance one
        assert abs(np.hypot(o.x0[0], o.x0[1] / W_HYST) - A) < 0.1 * A
    # the three orbits are distinct; the middle one is a saddle (real multiplier > 1)
    assert min(np.linalg.norm(orbits[i].x0 - orbits[j].x0) for i in range(3) for j in range(i)) > 0.1
    assert [o.stable for o in orbits] == [True, False, True]
    mid = orbits[1]
    assert abs(mid.multipliers[0].imag) < 1e-12 and mid.multipliers[0].real > 1
    # stability labels vs direct simulation started on the orbit, perturbed along the
    # leading Floquet vector: the distance shrinks iff the orbit is stable
    for o in orbits:
        v = o.floquet_vectors[:, 0].real
        v /= np.linalg.norm(v)
        d0 = 1e-5
        x = o.x0 + d0 * v
        for _ in range(20):
            x, _, _ = fm(x, W_HYST)
        assert (np.linalg.norm(x - o.x0) < d0) == o.stable


def test_duffing_monodromy_matches_finite_differences_and_scipy():
    p = params(**DUFFING, W=1.5)
    fm = flowmap(p)
    x = np.array([0.2, -0.1])
    x_end, M, _ = fm(x, 1.5, with_monodromy=True)
    h = 1e-6
    M_fd = np.column_stack([(fm(x + h * e, 1.5)[0] - fm(x - h * e, 1.5)[0]) / (2 * h)
                            for e in np.eye(2)])
    np.testing.assert_allclose(M, M_fd, rtol=0, atol=1e-8 * np.abs(M).max())
    y_ref, M_ref = scipy_monodromy(p, x, 2 * math.pi / 1.5)
    np.testing.assert_allclose(x_end, y_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(M, M_ref, rtol=0, atol=1e-9 * np.abs(M).max())


def test_newton_converges_quadratically_on_duffing():
    p = params(**DUFFING, W=1.6)
    orbit = find_periodic_orbit(flowmap(p), np.array([0.5, 0.5]), 1.6,
                                ShootingOptions(tol=1e-12, jacobian="newton"))
    assert orbit.converged
    r = np.array(orbit.residual_history)
    big = r[r > 1e-9]
    # e_{j+1} <= C e_j^2 while above the noise floor: log-ratio order close to 2
    orders = np.log(big[2:] / big[1:-1]) / np.log(big[1:-1] / big[:-2])
    assert big.size >= 3 and np.all(orders[-1:] > 1.6), r


def test_broyden_is_superlinear_and_chord_linear_on_duffing():
    """Same orbit as Newton; Broyden's contraction factor falls to ~1e-3, chord's stays
    bounded away from 0 (linear); both integrate the monodromy only twice (first iterate
    and converged point: no refresh is needed from this start)."""
    p = params(**DUFFING, W=1.6)
    x0 = np.array([0.5, 0.5])
    newton = find_periodic_orbit(flowmap(p), x0, 1.6, ShootingOptions(tol=1e-12,
                                                                      jacobian="newton"))
    for mode in ("broyden", "chord"):
        o = find_periodic_orbit(flowmap(p), x0, 1.6, ShootingOptions(tol=1e-12, jacobian=mode))
        assert o.converged, o.status
        np.testing.assert_allclose(o.x0, newton.x0, rtol=0, atol=1e-11)
        np.testing.assert_allclose(o.multipliers, newton.multipliers, rtol=0, atol=1e-10)
        assert o.counters["monodromy_evaluations"] == 2 and o.counters["jacobian_refreshes"] == 0
        r = np.array(o.residual_history)
        ratios = r[1:] / r[:-1]
        if mode == "broyden":
            assert ratios[2:].min() < 1e-2 and o.iterations < 2 * newton.iterations
        else:
            big = ratios[r[1:] > 1e-9]
            assert big.min() > 1e-3 and big.max() < 0.5 and o.iterations > newton.iterations


def test_failure_statuses():
    p = params(**DUFFING, W=1.6)
    # max_iter = 0 from a poor guess
    o = find_periodic_orbit(flowmap(p), np.array([1.0, 1.0]), 1.6, ShootingOptions(max_iter=0))
    assert o.status == "not converged: maximum iterations (0) reached" and not o.stable
    # softening Duffing x'' + x - x^3: a large start escapes to infinity in finite time
    soft = params(c=0.1, a=1.0, beta=-1.0, F=0.1, W=1.0)
    o = find_periodic_orbit(flowmap(soft), np.array([3.0, 0.0]), 1.0)
    assert o.status.startswith("not converged: integrator failure"), o.status
    assert not o.stable and np.isnan(o.residual_norm)


# ---------------------------------------------------------------- Floquet helpers

def test_floquet_sorting_and_stability_helpers():
    rng = np.random.default_rng(3)
    Q = rng.standard_normal((4, 4))
    mu_true = np.array([0.5, -0.9, 0.3 + 0.4j, 0.3 - 0.4j])
    D = np.zeros((4, 4))
    D[0, 0], D[1, 1] = 0.5, -0.9
    D[2:, 2:] = [[0.3, 0.4], [-0.4, 0.3]]
    M = Q @ D @ np.linalg.inv(Q)
    mu, vec = floquet(M)
    np.testing.assert_allclose(np.abs(mu), [0.9, 0.5, 0.5, 0.5], atol=1e-12)
    assert sorted(np.round(mu, 10), key=lambda z: (z.real, z.imag)) == \
        sorted(np.round(mu_true, 10), key=lambda z: (z.real, z.imag))
    np.testing.assert_allclose(M @ vec, vec * mu, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(vec, axis=0), 1.0)
    assert stability_margin(mu) == pytest.approx(0.1) and is_stable(mu)
    # autonomous: the trivial multiplier +1 is left out
    mu_aut = np.array([1.0 + 1e-12, 0.8, 0.2])
    assert not is_stable(mu_aut) and is_stable(mu_aut, autonomous=True)
    assert stability_margin(mu_aut, autonomous=True) == pytest.approx(0.2)


def test_options_validation():
    with pytest.raises(ValueError, match="options.tol"):
        ShootingOptions(tol=0.0)
    with pytest.raises(ValueError, match="options.max_iter"):
        ShootingOptions(max_iter=-1)
    with pytest.raises(ValueError, match="options.jacobian"):
        ShootingOptions(jacobian="secant")
    with pytest.raises(ValueError, match="options.refresh_ratio"):
        ShootingOptions(refresh_ratio=1.0)
    fm = flowmap(params(F=1.0))
    with pytest.raises(ValueError, match="x0"):
        find_periodic_orbit(fm, np.zeros(3), 1.0)
