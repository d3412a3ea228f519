"""Crossings that start and end inside one step, grazing, and divergence.

A harmonic oscillator x = A cos(w t + phi) with the event functions
h_0 = x + A (1 - delta) and h_1 = x - A (1 - delta) touches zero near every
minimum (h_0) and maximum (h_1) of x: each extremum makes a crossing pair of
depth delta A and duration 2 sqrt(2 delta) / w, far shorter than a step for
small delta, with no sign change of h at the ends of the step. The crossing
times are known in closed form,

    w t + phi = pi -+ arccos(1 - delta) + 2 pi k      (h_0),
    w t + phi =    -+ arccos(1 - delta) + 2 pi k      (h_1).

A crossing pair is resolvable when its depth is far above the integration
error of x: the test measures that error at the exact crossing times and
requires every pair to be found when delta A exceeds it a hundredfold, the
times within the error propagated through the slope at the crossing plus the
root tolerance, |dt| <= 10 err / |dx/dt| + 2e-12 t_end. Dips the integration cannot resolve must end as
"grazing within tolerance" (counted), never silently.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from gearbif.integrate.generic import ode_flow
from gearbif.kernels import codes


@njit(cache=True)
def osc_rhs(t, y, mode, args, out):
    out[0] = y[1]
    out[1] = -args[0] * args[0] * y[0]


@njit(cache=True)
def osc_events(t, y, mode, args, out):
    out[0] = y[0] + args[1]
    out[1] = y[0] - args[1]


@njit(cache=True)
def osc_event_grad(i, t, y, mode, args, grad):
    grad[0] = 1.0
    grad[1] = 0.0
    grad[2] = 0.0


@njit(cache=True)
def osc_on_event(i, direction, t, y, mode, args):
    mode[0] += 1          # the field ignores the mode: events are only counted


def _exact_crossings(w, phi, delta, t1):
    """(times, event index, direction) of every crossing in (0, t1), sorted."""
    a = np.arccos(1.0 - delta)
    rows = []
    for k in range(-1, int(w * t1 / (2 * np.pi)) + 2):
        for base, idx, first in ((np.pi, 0, -1), (0.0, 1, 1)):
            for s, sign in ((-1.0, first), (1.0, -first)):
                t = (base + s * a + 2 * np.pi * k - phi) / w
                if 0.0 < t < t1:
                    rows.append((t, idx, sign))
    rows.sort()
    return (np.array([r[0] for r in rows]), np.array([r[1] for r in rows], dtype=int),
            np.array([r[2] for r in rows], dtype=int))


def _cases(n=20, seed=2024):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(1.0, 3.0), rng.uniform(0.0, 2 * np.pi)) for _ in range(n)]


def _run(method, rtol, delta, w, phi, periods=3.0):
    t1 = periods * 2 * np.pi / w
    y0 = np.array([np.cos(phi), -w * np.sin(phi)])
    args = np.array([w, 1.0 - delta])
    res = ode_flow(osc_rhs, args, y0, 0.0, t1, rtol=rtol, atol=1e-2 * rtol, events=osc_events,
                   event_grad=osc_event_grad, on_event=osc_on_event, n_events=2,
                   max_events=64, method=method)
    assert res.ok, res.message
    t_ex, idx_ex, sign_ex = _exact_crossings(w, phi, delta, t1)
    # integration error of x at the exact crossing times (same tolerances, no events
    # needed: the field does not depend on the mode)
    probe = ode_flow(osc_rhs, args, y0, 0.0, t1, rtol=rtol, atol=1e-2 * rtol, t_out=t_ex,
                     method=method)
    err = float(np.max(np.abs(probe.y_out[:, 0] - np.cos(w * t_ex + phi)))) if t_ex.size else 0.0
    return res, (t_ex, idx_ex, sign_ex), max(err, 1e-16)


DIPS = (1e-2, 1e-4, 1e-6, 1e-8)
# the integration error of x is about rtol (measured: <= 0.25 rtol for dop853, 0.65 rtol
# for dp5): dips of at least 100 rtol are resolvable, the rest are tested as grazing
GRID = [(rtol, delta) for rtol in (1e-6, 1e-8, 1e-10, 1e-12) for delta in DIPS
        if delta >= 100 * rtol]
BELOW = [(rtol, delta) for rtol in (1e-6, 1e-8) for delta in DIPS if delta < 100 * rtol]


@pytest.mark.parametrize("method", ["dop853", "dp5"])
@pytest.mark.parametrize("rtol, delta", GRID)
def test_every_crossing_pair_inside_a_step_is_found(method, rtol, delta):
    found = 0
    pairs_inside_one_step = 0
    for w, phi in _cases():
        res, (t_ex, idx_ex, sign_ex), err = _run(method, rtol, delta, w, phi)
        assert delta >= 100 * err, f"dip {delta} not resolvable at rtol {rtol} (error {err:.1e})"
        n = res.event_t.size
        if n == t_ex.size and np.array_equal(res.event_index, idx_ex) \
                and np.array_equal(res.event_sign, sign_ex):
            slope = w * np.sqrt(1.0 - (1.0 - delta) ** 2)      # |dx/dt| at a crossing
            root_tol = 1e-12 * res.t_end                         # the kernel's root tolerance
            assert np.max(np.abs(res.event_t - t_ex)) <= 10.0 * err / slope + 2.0 * root_tol
            found += 1
        pairs_inside_one_step += int(res.counters[codes.C_NDIP])
        assert res.counters[codes.C_NGRAZE] == 0
    assert found == 20
    if delta <= 1e-6:
        # the pairs are shorter than a step: most are found as dips, not as sign changes
        assert pairs_inside_one_step >= 20


@pytest.mark.parametrize("method", ["dop853", "dp5"])
@pytest.mark.parametrize("rtol, delta", BELOW)
def test_dips_near_the_tolerance_are_located_or_reported_as_grazing(method, rtol, delta):
    """Dips within ~100x the integration error: each is a located pair or a counted graze."""
    for w, phi in _cases():
        res, (t_ex, _, _), err = _run(method, rtol, delta, w, phi)
        assert err > 1e-2 * delta          # not clearly resolvable
        pairs = t_ex.size // 2
        located = res.event_t.size // 2
        assert res.event_t.size % 2 == 0
        assert located + res.counters[codes.C_NGRAZE] >= pairs


def test_gear_orbit_just_past_grazing_has_no_tensile_mesh_force(rot_model, rot_branch):
    """Rotational paper case 0.04 Hz past the ring-planet grazing: every brief loss is located.

    There the teeth separate by ~1e-5 of the backlash for a small part of each
    mesh period, inside one integration step. A missed separation leaves the
    mesh in drive contact with D < b, i.e. a tensile mesh force k (D - b) < 0.
    """
    from gearbif.integrate.flow import default_atol, gear_flow
    from gearbif.kernels import gear as gk
    from gearbif.periodic import gear_periodic_orbit, grazing_margins

    g = rot_branch.specials("grazing")[0]
    f = g.mesh_frequency_hz + 0.04
    orbit = gear_periodic_orbit(rot_model, f, initial=g.x, transient_periods=0)
    assert orbit.converged
    margins = grazing_margins(rot_model, orbit)
    b = margins.half_backlash
    losing = margins.loss < 0
    assert losing.any() and np.all(-margins.loss[losing] < 1e-3 * b[losing])
    args = rot_model.args(f, rot_model.case.sun_torque)
    spp, periods = 4000, 10
    tau = np.arange(periods * spp) / spp
    for rtol in (1e-8, 1e-10):
        fr = gear_flow(rot_model, args, orbit.x0, 0.0, float(periods), rtol=rtol,
                       atol=default_atol(rot_model, rtol), tau_out=tau)
        assert fr.ok
        nm = rot_model.n_mesh
        defl, force, stiff = (np.empty((tau.size, nm)) for _ in range(3))
        gk.gear_mesh_quantities(tau, fr.y_out, fr.mode_out, args, defl, force, stiff)
        assert not np.any(force < 0.0), "tensile mesh force: a contact loss was missed"
        # one separation and one re-engagement per losing mesh and period
        for m in np.flatnonzero(losing):
            sel = fr.event_index == 2 * m
            assert np.sum(sel & (fr.event_sign < 0)) == periods
            assert np.sum(sel & (fr.event_sign > 0)) == periods


def test_a_state_beyond_the_bound_ends_as_diverged_at_once():
    for y0 in (np.array([1e300, 0.0]), np.array([np.inf, 0.0]), np.array([np.nan, 1.0])):
        res = ode_flow(osc_rhs, np.array([1.0, 0.5]), y0, 0.0, 10.0, y_bound=1e6)
        assert res.status == codes.STATUS_DIVERGED
        assert res.counters[codes.C_NSTEP] == 0


@njit(cache=True)
def growth_rhs(t, y, mode, args, out):
    out[0] = args[0] * y[0]


def test_growth_without_bound_ends_as_diverged_in_bounded_time():
    res = ode_flow(growth_rhs, np.array([5.0]), np.array([1.0]), 0.0, 1e6, rtol=1e-8,
                   atol=1e-10, y_bound=1e12, method="dop853")
    assert res.status == codes.STATUS_DIVERGED
    # the last state within the bound, at the time exp(5 t) reached it
    assert 1e11 < res.y_end[0] <= 1e12
    assert abs(res.t_end - np.log(res.y_end[0]) / 5.0) < 1e-6
    assert res.counters[codes.C_NSTEP] < 1000


def test_gear_run_from_an_absurd_state_ends_as_diverged(rot_model):
    from gearbif.integrate.flow import default_atol, gear_flow

    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    y0 = np.full(2 * rot_model.n, 1e300)
    fr = gear_flow(rot_model, args, y0, 0.0, 5.0, rtol=1e-8, atol=default_atol(rot_model, 1e-8))
    assert fr.status == codes.STATUS_DIVERGED and fr.message.startswith("diverged")


def _dip_by_the_definition(g0, g1, r0, r1, h):
    """The dip screen without its early exit: the cubic Hermite's interior minimum against the variation."""
    from gearbif.kernels.events import cubic_min

    s = 1.0 if g0 > 0.0 else -1.0
    a, c, da, dc = s * g0, s * g1, s * r0 * h, s * r1 * h
    th, v = cubic_min(a, c, da, dc)
    return th >= 0.0 and v <= abs(da) + abs(dc) + abs(c - a)


def test_the_dip_screens_early_exit_never_changes_its_answer():
    """Far from zero against the step's variation (most steps) the screen answers at once;
    it must answer as the cubic Hermite's minimum does, also at the exit's edge and for
    dips that are found (random values across scales, both signs)."""
    from gearbif.kernels.events import dip_suspected

    rng = np.random.default_rng(7)
    found = exits = 0
    for _ in range(20000):
        scale = 10.0 ** rng.uniform(-9, -3)
        g0 = rng.choice([-1.0, 1.0]) * scale * rng.uniform(0.01, 1.0)
        g1 = g0 * rng.uniform(0.05, 2.0)
        h = 10.0 ** rng.uniform(-4, -1)
        # slopes from far below to far above what reaches zero within the step
        r0, r1 = (rng.standard_normal(2) * abs(g0) / h * 10.0 ** rng.uniform(-3, 1.5))
        got = dip_suspected(g0, g1, r0, r1, h)
        assert got == _dip_by_the_definition(g0, g1, r0, r1, h), (g0, g1, r0, r1, h)
        found += got
        a, c = abs(g0), abs(g1)
        exits += min(a, c) > 2.0 * (abs(r0 * h) + abs(r1 * h) + abs(c - a))
    assert found > 1000 and exits > 1000      # both answers and the early exit exercised
