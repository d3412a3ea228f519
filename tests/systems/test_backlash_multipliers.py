"""Floquet multipliers of a backlash oscillator with contact damping against scipy.

The reference restarts scipy's DOP853 at every contact event (located by scipy's
own root finder on its dense output) and maps the variational matrix by the
saltation matrix S = I + (f+ - f-) grad(h)^T / (grad(h) . f-), built here from the
two vector fields, independently of gearbif's kernels. Measured: multipliers and
monodromy agree to about 2e-12 (rtol 1e-12); the test allows 1e-9.
"""

import numpy as np
from examples_path import load_example
from scipy.integrate import solve_ivp

ex = load_example("backlash_oscillator")
P = ex.BACKLASH.params(omega=0.8)
c, k, b, cc, F, omega = P


def field(t, y, side):
    """side: +1 upper contact, -1 lower contact, 0 free."""
    x, v = y
    force = 0.0 if side == 0 else k * (x - side * b) + cc * v
    return np.array([v, -c * v - force + F * np.cos(omega * t)])


def jac(side):
    if side == 0:
        return np.array([[0.0, 1.0], [0.0, -c]])
    return np.array([[0.0, 1.0], [-k, -c - cc]])


def region(x):
    return 1 if x >= b else (-1 if x < -b else 0)


def scipy_monodromy(x0, T, rtol=1e-12, atol=1e-14, saltation=True):
    """End state and monodromy by event-restarted DOP853 with saltation matrices (or without)."""
    t, y, V = 0.0, np.array(x0, float), np.eye(2)
    side = region(y[0])
    crossings = 0
    while t < T:
        def rhs(tt, u, side=side):
            return np.concatenate([field(tt, u[:2], side), (jac(side) @ u[2:].reshape(2, 2)).ravel()])
        # the surfaces that bound the current region
        if side == 0:
            surfaces = [(lambda tt, u: u[0] - b, 1, +1), (lambda tt, u: u[0] + b, -1, -1)]
        else:
            surfaces = [(lambda tt, u, s=side: u[0] - s * b, -side, 0)]
        events = []
        for h, direction, _ in surfaces:
            h.terminal = True
            h.direction = direction
            events.append(h)
        sol = solve_ivp(rhs, (t, T), np.concatenate([y, V.ravel()]), method="DOP853",
                        rtol=rtol, atol=atol, events=events)
        assert sol.status >= 0
        if sol.status == 0:
            return sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2), crossings
        j = next(i for i, te in enumerate(sol.t_events) if len(te))
        t = float(sol.t_events[j][0])
        u = sol.y_events[j][0]
        y, V = u[:2].copy(), u[2:].reshape(2, 2)
        new_side = surfaces[j][2]
        fm, fp = field(t, y, side), field(t, y, new_side)
        grad = np.array([1.0, 0.0])                      # h = x -+ b
        S = np.eye(2) + np.outer(fp - fm, grad) / (grad @ fm)
        V = S @ V if saltation else V
        side = new_side
        crossings += 1
    return y, V, crossings


def test_backlash_multipliers_match_event_restarted_scipy():
    fm, orbit = ex.period_one_orbit(0.8)
    assert orbit.converged
    T = 2 * np.pi / omega
    y_end, M_ref, crossings = scipy_monodromy(orbit.x0, T)
    assert crossings == 4                   # contact begins and ends on both sides
    np.testing.assert_allclose(y_end, orbit.x0, atol=1e-9)
    mu_ref = np.linalg.eigvals(M_ref)
    mu = orbit.multipliers
    # match each gearbif multiplier with the nearest reference one
    err = max(np.min(np.abs(mu_ref - m)) for m in mu)
    print("multiplier error", err, "monodromy error", np.abs(orbit.monodromy - M_ref).max())
    assert err < 1e-9
    # the whole monodromy, which the saltation matrices change (the multipliers of this
    # system happen not to: the saltations at entry and exit of a contact act as a change
    # of coordinates), so the kernel's saltation is checked on M itself
    np.testing.assert_allclose(orbit.monodromy, M_ref, rtol=0, atol=1e-9)
    _, M_nosalt, _ = scipy_monodromy(orbit.x0, T, saltation=False)
    assert np.abs(M_nosalt - M_ref).max() > 1e-3
