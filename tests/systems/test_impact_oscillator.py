"""The impacting period-1 orbit of a forced oscillator with a rigid stop, in closed form.

x'' + 2 zeta x' + x = F cos(omega t), x <= d, impact law v+ = -r v- at x = d.
Between impacts the motion is linear: z(t) = z_p(t) + Phi(t - tau) (z(tau+) - z_p(tau)),
z_p the periodic particular solution, Phi(t) = exp(A t). A period-1 orbit with
one impact per period T = 2 pi / omega at phase tau with impact velocity V > 0
satisfies (I - Phi(T)) z_p(tau) = (I - Phi(T)) d e1 + V (e2 + r Phi(T) e2), i.e.
z_p(tau) = d e1 + V g; with z_p(tau) = A_p (cos th, -omega sin th) this is a
quadratic equation in V (Shaw & Holmes, "A periodically forced piecewise linear
oscillator", J. Sound Vib. 90, 1983; the rigid-stop limit as in Peterka's
impact oscillator). The monodromy is Phi(T - tau) S Phi(tau) with the saltation
matrix S of the impact, both built here with scipy.linalg.expm.
"""

import math

import numpy as np
from examples_path import load_example
from scipy.linalg import expm

ex = load_example("impact_oscillator")


def analytic_orbit(zeta, F, omega, d, r):
    """(x0 at t = 0, impact time tau in [0, T), impact velocity V, monodromy)."""
    A = np.array([[0.0, 1.0], [-1.0, -2.0 * zeta]])
    T = 2 * math.pi / omega
    H = F / complex(1.0 - omega ** 2, 2.0 * zeta * omega)     # x_p = Re(H e^{i omega t})
    amp, phase = abs(H), math.atan2(H.imag, H.real)
    Phi = expm(A * T)
    e1, e2 = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    g = np.linalg.solve(np.eye(2) - Phi, e2 + r * Phi @ e2)
    # z_p(tau) = d e1 + V g = amp (cos th, -omega sin th), th = omega tau + phase
    a1, a2 = d, 0.0
    b1, b2 = g
    # ((a1 + V b1)/amp)^2 + ((a2 + V b2)/(amp omega))^2 = 1
    qa = (b1 / amp) ** 2 + (b2 / (amp * omega)) ** 2
    qb = 2 * (a1 * b1 / amp ** 2 + a2 * b2 / (amp * omega) ** 2)
    qc = (a1 / amp) ** 2 + (a2 / (amp * omega)) ** 2 - 1.0
    roots = np.roots([qa, qb, qc])
    out = []
    for V in roots:
        if abs(V.imag) > 1e-12 or V.real <= 0:
            continue
        V = V.real
        zp = d * e1 + V * g
        th = math.atan2(-zp[1] / omega, zp[0])
        tau = ((th - phase) / omega) % T
        z_plus = np.array([d, -r * V])

        def zp_at(t):
            return np.array([amp * math.cos(omega * t + phase),
                             -amp * omega * math.sin(omega * t + phase)])

        def state(t):          # t in [tau, tau + T)
            return zp_at(t) + expm(A * (t - tau)) @ (z_plus - zp_at(tau))

        # admissible: x <= d over the whole period (no other contact)
        ts = np.linspace(tau + 1e-9, tau + T - 1e-9, 2001)
        if max(state(t)[0] for t in ts) > d + 1e-12:
            continue
        x0 = state(T if tau > 0 else T)                       # t = T == 0 mod T
        a_minus = -2 * zeta * V - d + F * math.cos(omega * tau)
        a_plus = 2 * zeta * r * V - d + F * math.cos(omega * tau)
        f_minus, f_plus = np.array([V, a_minus]), np.array([-r * V, a_plus])
        R = np.diag([1.0, -r])
        grad = np.array([-1.0, 0.0])                            # h = d - x
        S = R + np.outer(f_plus - R @ f_minus, grad) / (grad @ f_minus)
        M = expm(A * (T - tau)) @ S @ expm(A * tau)
        out.append((x0, tau, V, M))
    return out


def test_impact_orbit_matches_closed_form():
    p = ex.IMPACT.as_dict(ex.IMPACT.params())
    sols = analytic_orbit(p["zeta"], p["F"], p["omega"], p["d"], p["r"])
    assert len(sols) == 1
    x0, tau, V, M = sols[0]
    fm, orbit = ex.period_one_orbit(p["omega"])
    assert orbit.converged
    t_imp, v_imp = ex.impacts(fm, orbit)
    assert len(t_imp) == 1
    print("x0 error", np.abs(orbit.x0 - x0).max(), "tau error", abs(t_imp[0] - tau),
          "V error", abs(v_imp[0] - V), "M error", np.abs(orbit.monodromy - M).max())
    np.testing.assert_allclose(orbit.x0, x0, rtol=0, atol=1e-9)
    assert abs(t_imp[0] - tau) < 1e-9
    assert abs(v_imp[0] - V) < 1e-8
    np.testing.assert_allclose(orbit.monodromy, M, rtol=0, atol=1e-8)
    mu_ref = np.linalg.eigvals(M)
    assert max(np.min(np.abs(mu_ref - m)) for m in orbit.multipliers) < 1e-8
    # Liouville with the saltation: det M = exp(-2 zeta T) det S, both sides independent
    assert math.isclose(np.linalg.det(orbit.monodromy), np.linalg.det(M), rel_tol=1e-8)
