"""The transition-matrix path against the integrator it stands in for.

Inside one contact state the gear's flow over a grid sub-interval is the
affine map y -> Phi_j y + p_j. The tests check

* that map itself: Phi_j against a central finite-difference Jacobian of the
  integrator's flow over the sub-interval (the flow is affine, so the
  difference quotient is exact up to the integration error), and p_j against
  the flow from rest;
* whole runs on both paper cases, with contact loss: the end state, every
  sample and every located contact event (count, mesh, direction, time)
  against DOP853 at rtol 1e-11, the differences bounded by the measured
  ones with a margin;
* samples off the grid and a span that starts and ends between grid points;
* a grid four times coarser than the default still finds every event;
* just past the contact-loss onset (the continuation's grazing point), contact
  lost for 0.43-2.4 us, less than one sub-interval, is found every time: the
  same events as DOP853's, on the default grid and on one four times coarser;
* the refusals: condensed models, bad frequencies, bad grids.
"""

from __future__ import annotations

import numpy as np
import pytest

from gearbif import simulate
from gearbif.integrate.flow import default_atol, gear_flow, static_deflection
from gearbif.integrate.simulate import as_model
from gearbif.integrate.transition import (TransitionFlow, grid_points, table_rtol_for)
from gearbif.model.case import CaseError
from gearbif.model.casefile import load_case

TRANS = "masoumi2015-translational"
ROT = "masoumi2015-rotational"


def _ref(model, args, y0, tau0, tau1, tau_out=None):
    return gear_flow(model, args, y0, tau0, tau1, rtol=1e-11, atol=default_atol(model, 1e-11),
                     tau_out=tau_out, max_events=10_000)


def _rel(a, b, n):
    """max(|dz|/|z_b|, |dv|/|v_b|) over rows (positions and velocities scaled apart)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    ez = np.abs(a[:, :n] - b[:, :n]).max() / np.abs(b[:, :n]).max()
    ev = np.abs(a[:, n:] - b[:, n:]).max() / np.abs(b[:, n:]).max()
    return max(ez, ev)


@pytest.fixture(scope="module")
def trans():
    model = as_model(TRANS)
    f = 2100.0
    args = model.args(f, model.case.sun_torque)
    return model, f, args


def test_table_entry_is_the_flow_map_and_its_jacobian(trans):
    model, f, args = trans
    G = grid_points(f)
    flow = TransitionFlow(model, args, G, table_rtol=1e-12)
    scale = static_deflection(model)
    y0 = 0.05 * scale * np.random.default_rng(7).standard_normal(2 * model.n)
    mode = np.ones(model.n_mesh, dtype=np.int64)
    s = flow.state_index(mode)
    j = 17
    flow.fill(s, j)
    assert flow.built[s, j] and flow.built[s].sum() == 1
    assert flow.state_index(mode) == s
    Phi, p = flow.Phi[s, j], flow.p[s, j]
    t0, t1 = j / G, (j + 1) / G

    def phi(y):
        fl = gear_flow(model, args, y, t0, t1, rtol=1e-12, atol=default_atol(model, 1e-12),
                       mode0=mode, max_events=0)
        assert fl.event_tau.size == 0 and np.array_equal(fl.mode_end, mode)
        return fl.y_end

    # the affine map at a state in full contact (kernel coordinates: about the static state)
    assert _rel(Phi @ y0 + p, phi(y0), model.n) < 1e-10
    # Phi against central differences, column by column (exact for an affine flow)
    n2 = 2 * model.n
    for k in (0, 5, 8, model.n + 2, model.n + 5, n2 - 1):
        e = np.zeros(n2)
        e[k] = 1e-2 * scale
        col = (phi(y0 + e) - phi(y0 - e)) / (2 * e[k])
        err = np.abs(col - Phi[:, k]).max() / max(np.abs(Phi[:, k]).max(), 1e-300)
        assert err < 1e-6, (k, err)


@pytest.mark.parametrize("case, f", [(TRANS, 2100.0), (ROT, 1800.0)])
def test_run_matches_dop853_with_contact_loss(case, f):
    model = as_model(case)
    args = model.args(f, model.case.sun_torque)
    y0 = model.equilibrium_state(None)
    N = 30
    tau_out = np.arange(20 * 40, N * 40 + 1) / 40.0       # on the grid (40 divides it)
    ref = _ref(model, args, y0, 0.0, float(N), tau_out)
    G = grid_points(f, 40)
    flow = TransitionFlow(model, args, G, table_rtol=table_rtol_for(1e-9))
    r = flow.run(y0, 0.0, float(N), rtol=1e-9, atol=default_atol(model, 1e-9),
                 tau_out=tau_out, max_events=10_000)
    assert r.ok and r.tau_end == N
    assert ref.event_tau.size > 20          # contact is lost and regained every period
    assert np.array_equal(r.event_index, ref.event_index)
    assert np.array_equal(r.event_sign, ref.event_sign)
    # measured 1.3e-11 and 1.2e-11 mesh cycles (translational, rotational); bound 100x
    assert np.abs(r.event_tau - ref.event_tau).max() < 2e-9
    assert np.array_equal(r.mode_out, ref.mode_out)
    # measured: end state 8.5e-13 and 3.5e-13, samples 1.4e-12 and 1.4e-11
    assert _rel(r.y_end, ref.y_end, model.n) < 1e-10
    assert _rel(r.y_out, ref.y_out, model.n) < 2e-9
    st = flow.stats
    assert st.grid_steps > 10 * st.fallback_intervals > 0
    assert st.table_entries <= st.tables * G


def test_off_grid_samples_and_span(trans):
    model, f, args = trans
    y0 = model.equilibrium_state(None)
    t0, t1 = 0.3141, 12.718
    # mostly off the grid, with samples at both ends of the span
    tau_out = np.concatenate([[t0], np.linspace(5.0, 12.5, 53), [t1]])
    ref = _ref(model, args, y0, t0, t1, tau_out)
    flow = TransitionFlow(model, args, 64, table_rtol=1e-11)
    r = flow.run(y0, t0, t1, rtol=1e-9, atol=default_atol(model, 1e-9), tau_out=tau_out)
    assert r.ok and abs(r.tau_end - t1) < 1e-12
    # measured 1.7e-11 (samples) and 7.3e-12 (end)
    assert _rel(r.y_out, ref.y_out, model.n) < 2e-9
    assert _rel(r.y_end, ref.y_end, model.n) < 1e-9
    assert np.array_equal(r.event_index, ref.event_index)
    assert not np.isnan(r.y_out).any()


def test_coarse_grid_still_finds_every_event(trans):
    model, f, args = trans
    y0 = model.equilibrium_state(None)
    ref = _ref(model, args, y0, 0.0, 20.0)
    G = 32                                           # 15 us sub-intervals, 4x the default
    flow = TransitionFlow(model, args, G, table_rtol=1e-11)
    r = flow.run(y0, 0.0, 20.0, rtol=1e-9, atol=default_atol(model, 1e-9))
    assert ref.event_tau.size > 50
    assert np.array_equal(r.event_index, ref.event_index)
    # measured 3.5e-12 mesh cycles and 6.1e-12
    assert np.abs(r.event_tau - ref.event_tau).max() < 2e-9
    assert _rel(r.y_end, ref.y_end, model.n) < 1e-9


def test_simulate_transition_matches_dop853():
    kw = dict(transient_periods=60, periods=10, rtol=1e-9)
    a = simulate(TRANS, 2100.0, **kw)
    b = simulate(TRANS, 2100.0, method="transition", **kw)
    assert a.status == "ok" and b.status == "ok"
    # measured: RMS 3.3e-13 relative, samples 1.9e-12 of the largest
    assert abs(b.rms() - a.rms()) < 1e-10 * a.rms()
    assert len(a.events) == len(b.events) > 0
    assert b.counters["grid_steps"] > 0 and b.counters["table_entries"] > 0
    qa, qb = np.asarray(a.q), np.asarray(b.q)
    assert np.abs(qa - qb).max() < 2e-10 * np.abs(qa).max()


def test_refusals(trans):
    model, f, args = trans
    with pytest.raises(ValueError, match="mesh_frequency_hz"):
        grid_points(-3.0)
    with pytest.raises(ValueError, match="grid"):
        TransitionFlow(model, args, 0)
    assert grid_points(2100.0, 100) % 100 == 0
    assert grid_points(2100.0) * 2100.0 * 4e-6 >= 1.0
    condensed = as_model(load_case(TRANS).with_(condense_above_hz=1e5))
    with pytest.raises(CaseError, match="options.method"):
        simulate(condensed, 2100.0, transient_periods=1, periods=1, method="transition")


@pytest.fixture(scope="module")
def past_grazing(trans):
    """Orbits just past the translational case's contact-loss onset (near 2025.3 Hz).

    The continuation locates the grazing point; shooting from the branch point after it
    gives the orbits at f_g + df, whose ring-planet contact is lost once per period for
    less than one grid sub-interval (measured 2.4 us at df = 0.03 Hz and 0.43 us at
    df = 0.001 Hz, against 3.95 us sub-intervals).
    """
    from gearbif.bifurcation import continue_orbits
    from gearbif.periodic import gear_periodic_orbit

    model = trans[0]
    br = continue_orbits(model, 2000.0, 2100.0)
    f_g = next(sp.mesh_frequency_hz for sp in br.special_points if sp.kind == "grazing")
    fs = np.asarray(br.mesh_frequency_hz)
    after = int(np.flatnonzero(fs > f_g)[0])
    start = np.asarray(br.states)[after]
    orbits = []
    for df in (0.03, 0.001):
        orb = gear_periodic_orbit(model, f_g + df, initial=start)
        assert orb.status == "converged"
        orbits.append((f_g + df, np.asarray(orb.x0)))
    return model, orbits


@pytest.mark.parametrize("grid", [None, 32])
def test_contact_lost_for_a_fraction_of_a_subinterval_is_found(past_grazing, grid):
    model, orbits = past_grazing
    for f, y0 in orbits:
        args = model.args(f, model.case.sun_torque)
        G = grid or grid_points(f)
        ref = _ref(model, args, y0, 0.0, 3.0)
        assert ref.event_tau.size == 18           # 3 ring-planet meshes, lost and regained
        # every loss is shorter than a sub-interval (a pair of events per mesh and period)
        t = ref.event_tau.reshape(3, 2, 3)        # period, loss/regain, planet
        assert np.all((t[:, 1] - t[:, 0]) < 1.0 / G)
        flow = TransitionFlow(model, args, G, table_rtol=1e-11)
        r = flow.run(y0, 0.0, 3.0, rtol=1e-9, atol=default_atol(model, 1e-9))
        assert np.array_equal(r.event_index, ref.event_index)
        assert np.array_equal(r.event_sign, ref.event_sign)
        # measured at most 1.8e-11 mesh cycles, end states 3.8e-13
        assert np.abs(r.event_tau - ref.event_tau).max() < 2e-9
        assert _rel(r.y_end, ref.y_end, model.n) < 5e-11


def test_event_log_overflow_stops_where_the_integrator_does(trans):
    from gearbif.kernels import codes

    model, f, args = trans
    y0 = model.equilibrium_state(None)
    kw = dict(rtol=1e-9, atol=default_atol(model, 1e-9), max_events=5)
    ref = gear_flow(model, args, y0, 0.0, 20.0, **kw)
    r = TransitionFlow(model, args, grid_points(f), table_rtol=1e-11).run(y0, 0.0, 20.0, **kw)
    assert ref.status == r.status == codes.STATUS_EVENT_OVERFLOW
    assert r.event_tau.size == 5 and np.array_equal(r.event_index, ref.event_index)
    # both stop at the sixth event (measured 1e-14 apart)
    assert abs(r.tau_end - ref.tau_end) < 2e-9
    # no log, no overflow
    quiet = TransitionFlow(model, args, grid_points(f)).run(y0, 0.0, 20.0, rtol=1e-9,
                                                            atol=kw["atol"], max_events=0)
    assert quiet.ok and quiet.event_tau.size == 0 and quiet.tau_end == 20.0
    with pytest.raises(ValueError, match="tau1"):
        TransitionFlow(model, args, 64).run(y0, 2.0, 1.0, rtol=1e-9, atol=kw["atol"])


def test_transmission_error_moves_the_event_functions_in_time():
    """With a static transmission error the contact functions depend on tau as well:
    the screen's rates carry d/dtau, and the events are still DOP853's."""
    import dataclasses

    c = load_case(TRANS)
    sp = dataclasses.replace(c.sun_planet, error_cos=(2e-6, 5e-7), error_sin=(1e-6, 0.0))
    rp = dataclasses.replace(c.ring_planet, error_cos=(1.5e-6,), error_sin=(-1e-6,))
    case = c.with_(sun_planet=sp, ring_planet=rp)
    kw = dict(transient_periods=60, periods=10, rtol=1e-9)
    a = simulate(case, 2100.0, **kw)
    b = simulate(case, 2100.0, method="transition", **kw)
    assert as_model(case).args(2100.0, c.sun_torque)[0].ec.shape[1] == 2
    assert len(a.events) == len(b.events) > 0
    assert [(e.mesh, e.before, e.after) for e in a.events] == \
        [(e.mesh, e.before, e.after) for e in b.events]
    # measured: event times 2.8e-11 mesh cycles apart, RMS 1.5e-13 relative, samples 5.9e-13
    assert max(abs(x.time - y.time) for x, y in zip(a.events, b.events)) * 2100.0 < 2e-9
    assert abs(b.rms() - a.rms()) < 1e-10 * a.rms()
    assert np.abs(a.q - b.q).max() < 2e-10 * np.abs(a.q).max()
