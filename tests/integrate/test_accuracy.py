"""Accuracy of the integrators: known mathematics and an independent integrator.

* DP5 order: on a damped linear oscillator (closed-form solution) the global
  error is proportional to the tolerance (log-log slope ~1) and, with fixed
  steps, to h^5.
* Event location: a dead-zone oscillator whose contact changes happen at
  closed-form times (half periods of the contact oscillation and free flights
  across the gap) is located to ~1e-10.
* gearbif's numba path (``method="dp5"``) against scipy's Radau (the paper's
  method, :mod:`gearbif.integrate.scipy_path`) from the same state over the same
  span, below, at and above the first resonance, with and without contact loss.
* Steady-state RMS is converged in the transient length and the tolerance.
* Monodromy matrix (variational equations with saltation matrices) against
  central finite differences of the one-period flow map, with contact changes
  inside the period, for a continuous field and for a field that jumps (mesh
  dampers acting only in contact).
"""

import dataclasses

import numpy as np
import pytest
from numba import njit

from gearbif.integrate import default_atol, gear_flow, simulate
from gearbif.integrate.generic import ode_flow
from gearbif.integrate.scipy_path import run_scipy, scipy_events
from gearbif.integrate.simulate import as_model
from gearbif.kernels import gear as gk
from gearbif.kernels import pairs, rk
from gearbif.kernels.noop import no_event_grad, no_events, no_jvp, no_on_event
from gearbif.model.gear_model import build_model

ROT = "masoumi2015-rotational"       # first mode 1860 Hz
FULL = "masoumi2015-translational"   # first mode 1758 Hz


# ---------------------------------------------------------------- textbook systems

@njit(cache=True)
def osc_rhs(t, y, mode, args, out):
    """x'' + 2 zeta w x' + w^2 x = 0."""
    w, z = args[0], args[1]
    out[0] = y[1]
    out[1] = -w * w * y[0] - 2.0 * z * w * y[1]


def osc_exact(t, w, z):
    """Solution with x(0) = 1, x'(0) = 0."""
    wd = w * np.sqrt(1.0 - z * z)
    e = np.exp(-z * w * t)
    return np.array([e * (np.cos(wd * t) + z * w / wd * np.sin(wd * t)),
                     -e * (w * w / wd) * np.sin(wd * t)])


@njit(cache=True)
def deadzone_rhs(t, y, mode, args, out):
    """x'' = -k g(x) with the dead zone of half-width b selected by mode[0]."""
    k, b = args[0], args[1]
    s = mode[0]
    g = y[0] - b if s > 0 else (y[0] + b if s < 0 else 0.0)
    out[0] = y[1]
    out[1] = -k * g


@njit(cache=True)
def deadzone_events(t, y, mode, args, out):
    out[0] = y[0] - args[1]
    out[1] = y[0] + args[1]


@njit(cache=True)
def deadzone_grad(i, t, y, mode, args, grad):
    grad[:] = 0.0
    grad[0] = 1.0


@njit(cache=True)
def deadzone_on_event(i, direction, t, y, mode, args):
    if i == 0:
        mode[0] = 1 if direction > 0 else 0
    else:
        mode[0] = 0 if direction > 0 else -1


def _integrate_fixed(rhs, args, y0, t1, h):
    """rk.integrate with every step accepted at h (h0 = hmax = h, loose tolerances)."""
    cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
    n = y0.size
    _, y_end, status, _ = rk.integrate(
        rhs, no_jvp, no_events, no_event_grad, no_on_event, args, 0.0, t1, y0,
        np.zeros(1, np.int64), np.empty((n, 0)),
        rk.step_control("dp5", 1.0, 1e6, n, h0=h, hmax=h, max_steps=10**7), np.empty(0), np.empty((0, n)), np.empty((0, 1), np.int64), np.zeros(0, np.int64),
        np.zeros(0, np.bool_), np.empty(0), np.empty(0, np.int64), np.empty(0, np.int64), cnt,
        pairs.BOTH)
    assert status == rk.STATUS_OK
    assert cnt[rk.C_NREJECT] == 0
    return y_end


def test_dp5_global_error_proportional_to_tolerance():
    w, z, t1 = 2.0 * np.pi, 0.05, 10.0
    args = np.array([w, z])
    y_exact = osc_exact(t1, w, z)
    rtols = 10.0 ** -np.arange(5.0, 11.1, 1.0)
    errs = []
    for r in rtols:
        res = ode_flow(osc_rhs, args, np.array([1.0, 0.0]), 0.0, t1, rtol=r, atol=r)
        assert res.ok
        errs.append(np.max(np.abs(res.y_end - y_exact)))
    slope = np.polyfit(np.log(rtols), np.log(errs), 1)[0]
    assert 0.85 < slope < 1.2, (slope, errs)
    assert errs[-1] < 1e-9


def test_dp5_fixed_step_order_five():
    w, z, t1 = 2.0 * np.pi, 0.05, 10.0
    args = np.array([w, z])
    y_exact = osc_exact(t1, w, z)
    hs = t1 / np.array([400.0, 800.0, 1600.0, 3200.0])
    errs = [np.max(np.abs(_integrate_fixed(osc_rhs, args, np.array([1.0, 0.0]), t1, h) - y_exact))
            for h in hs]
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 4.7 < slope < 5.4, (slope, errs)


def test_event_location_against_closed_form_crossings():
    """Contact half-oscillations (pi/w) and free flights across the gap (2b/v) in closed form."""
    k, b, A = 4.0, 0.3, 1.0
    w = np.sqrt(k)
    args = np.array([k, b])
    flight = 2.0 * b / (A * w)
    period = 2.0 * np.pi / w + 2.0 * flight
    t_a = np.pi / (2.0 * w)                       # leaves drive contact at x = b
    one = np.array([t_a, t_a + flight, t_a + flight + np.pi / w, t_a + 2 * flight + np.pi / w])
    t_end = 5.0 * period - 0.1
    exact = np.concatenate([one + p * period for p in range(5)])
    exact = exact[exact < t_end]
    idx_exact = np.tile([0, 1, 1, 0], 5)[: exact.size]
    sign_exact = np.tile([-1, -1, 1, 1], 5)[: exact.size]
    ev_t = np.empty(64)
    ev_i = np.empty(64, np.int64)
    ev_s = np.empty(64, np.int64)
    mode = np.array([1], dtype=np.int64)
    cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
    _, y_end, status, n_log = rk.integrate(
        deadzone_rhs, no_jvp, deadzone_events, deadzone_grad, deadzone_on_event, args,
        0.0, t_end, np.array([b + A, 0.0]), mode, np.empty((2, 0)),
        rk.step_control("dp5", 1e-12, 1e-14, 2, max_steps=10**7), np.empty(0), np.empty((0, 2)), np.empty((0, 1), np.int64),
        np.zeros(2, np.int64), np.zeros(2, np.bool_), ev_t, ev_i, ev_s, cnt, pairs.BOTH)
    assert status == rk.STATUS_OK
    assert n_log == exact.size
    np.testing.assert_array_equal(ev_i[:n_log], idx_exact)
    np.testing.assert_array_equal(ev_s[:n_log], sign_exact)
    assert np.max(np.abs(ev_t[:n_log] - exact)) < 1e-10


# ------------------------------------------------------------------ dp5 vs Radau

_MODELS = {}


def _model(name):
    if name not in _MODELS:
        _MODELS[name] = as_model(name)
    return _MODELS[name]


def _compare_with_radau(name, f, pre_periods, contact_loss, radau_rtol=1e-9):
    """dp5 and Radau from the same state near the attractor over the same span."""
    model = _model(name)
    pre = simulate(model, f, transient_periods=pre_periods, periods=1, samples_per_period=4,
                   rtol=1e-9)
    kw = dict(transient_periods=1, periods=3, samples_per_period=40, initial_state=pre)
    a = simulate(model, f, rtol=1e-11, method="dp5", **kw)
    b = simulate(model, f, rtol=radau_rtol, method="Radau", **kw)
    assert a.success and b.success, (a.status, b.status)
    # the premise: contact loss (or none) in the compared span
    assert (len(a.events) > 0) == contact_loss, len(a.events)
    rms_a, rms_b = a.rms("sun.u"), b.rms("sun.u")
    assert abs(rms_a - rms_b) <= 1e-3 * rms_a, (rms_a, rms_b)
    ya = model.to_kernel_state(a.final_q, a.final_v, f)
    yb = model.to_kernel_state(b.final_q, b.final_v, f)
    n = model.n
    err_z = np.max(np.abs(ya[:n] - yb[:n])) / np.max(np.abs(ya[:n]))
    err_v = np.max(np.abs(ya[n:] - yb[n:])) / np.max(np.abs(ya[n:]))
    assert max(err_z, err_v) < 1e-5, (err_z, err_v)
    # the same contact changes, located by scipy and by the numba integrator
    assert len(a.events) == len(b.events)
    ta = np.array([e.time for e in a.events]) * f
    tb = np.array([e.time for e in b.events]) * f
    ka = [(e.mesh, e.before, e.after) for e in a.events]
    kb = [(e.mesh, e.before, e.after) for e in b.events]
    order_a, order_b = np.lexsort((ta, [k[0] for k in ka])), np.lexsort((tb, [k[0] for k in kb]))
    assert [ka[i] for i in order_a] == [kb[i] for i in order_b]
    if ta.size:
        assert np.max(np.abs(ta[order_a] - tb[order_b])) < 1e-6   # mesh cycles
    np.testing.assert_array_equal(a.contact, b.contact)
    return a, b


@pytest.mark.parametrize("f, pre, loss", [
    (1000.0, 50, False),    # below the first mode (1860 Hz)
    (1800.0, 200, True),    # at the resonance: contact loss
    (2600.0, 50, False),    # above
])
def test_dp5_matches_radau_rotational(f, pre, loss):
    _compare_with_radau(ROT, f, pre, loss)


@pytest.mark.slow
@pytest.mark.parametrize("f, pre, loss", [
    (1000.0, 30, False),    # below the first mode (1758 Hz)
    (2100.0, 200, True),    # at the response peak: contact loss
    (3000.0, 30, False),    # above
])
def test_dp5_matches_radau_full_model(f, pre, loss):
    _compare_with_radau(FULL, f, pre, loss, radau_rtol=1e-8)


def test_scipy_events_are_the_switching_functions():
    """h_2m = D_m - b_m, h_2m+1 = D_m + b_m with D_m = Delta_ref,m + w_m . z (no transmission error)."""
    model = _model(ROT)
    args = model.args(1800.0)
    G = model.arrays
    assert G.ec.shape[1] == 0 and np.all(G.ebar == 0.0)
    evs = scipy_events(model, args)
    nm = model.n_mesh
    assert sorted(ev.event_index for ev in evs) == list(range(2 * nm))   # all meshes have backlash
    rng = np.random.default_rng(1)
    y = rng.normal(scale=1e-4, size=2 * model.n)
    D = G.dref + np.sum(G.w * y[G.idx], axis=1)
    for ev in evs:
        assert ev.terminal is False and ev.direction == 0
        m = ev.event_index // 2
        expected = D[m] - G.b[m] if ev.event_index % 2 == 0 else D[m] + G.b[m]
        assert ev(0.37, y) == pytest.approx(expected, rel=1e-12, abs=1e-12 * G.b[m])


def test_run_scipy_output_layout():
    model = _model(ROT)
    f = 1800.0
    args = model.args(f)
    tau = 2.0 + np.arange(10) / 10.0
    run = run_scipy(model, args, model.equilibrium_state(), 2, 3, tau, 1e-8,
                    default_atol(model, 1e-8), "LSODA")
    y_out, mode_out, ev, y_end, mode_end, cnt = (run.y_out, run.mode_out, run.events, run.y_end,
                                                 run.mode_end, run.counters)
    assert run.ok and run.message == "ok" and run.tau_reached == 3.0
    assert y_out.shape == (10, 2 * model.n) and np.all(np.isfinite(y_out))
    assert mode_out.shape == (10, model.n_mesh) and mode_out.dtype == np.int64
    assert y_end.shape == (2 * model.n,) and mode_end.shape == (model.n_mesh,)
    assert all(a.shape == ev[0].shape for a in ev)
    assert cnt["rhs_evaluations"] > 0 and cnt["steps"] > 0
    ref = gear_flow(model, args, model.equilibrium_state(), 0.0, 3.0, rtol=1e-11,
                    atol=default_atol(model, 1e-11))
    assert np.max(np.abs(y_end - ref.y_end)) < 1e-5 * np.max(np.abs(ref.y_end))


# --------------------------------------------------------------- convergence

def _steady_rms(model, f, transient, rtol):
    r = simulate(model, f, transient_periods=transient, periods=20, rtol=rtol)
    assert r.success
    return r


@pytest.mark.parametrize("name, f, transient", [
    (ROT, 1800.0, 300),
    pytest.param(FULL, 2100.0, 300, marks=pytest.mark.slow),
])
def test_steady_state_rms_converged(name, f, transient):
    """A period-1 point with contact loss: RMS independent of transient length and tolerance."""
    model = _model(name)
    base = _steady_rms(model, f, transient, 1e-8)
    strobe = base.stroboscopic()
    assert np.max(np.abs(strobe[1:] - strobe[:-1])) < 1e-6 * np.max(np.abs(strobe))  # periodic
    assert len(base.events) > 0                                                   # contact loss
    longer = _steady_rms(model, f, 2 * transient, 1e-8)
    tighter = _steady_rms(model, f, transient, 1e-10)
    for other in (longer, tighter):
        assert abs(other.rms() - base.rms()) <= 1e-4 * base.rms()


# ----------------------------------------------------------------- monodromy

def _contact_damped(model, c):
    case = model.case
    case = case.with_(damping=dataclasses.replace(case.damping, mesh_damping="contact"),
                      sun_planet=dataclasses.replace(case.sun_planet, damping=c),
                      ring_planet=dataclasses.replace(case.ring_planet, damping=c))
    return build_model(case)


def _monodromy_vs_fd(model, f, settle, rel_step=1e-4):
    args = model.args(f)
    y = gear_flow(model, args, model.equilibrium_state(), 0.0, float(settle), rtol=1e-9,
                  atol=default_atol(model, 1e-9)).y_end
    rtol = 1e-12
    atol = default_atol(model, rtol)
    tau0 = float(settle)
    n2 = y.size
    n = n2 // 2
    fl = gear_flow(model, args, y, tau0, tau0 + 1.0, rtol=rtol, atol=atol, V0=np.eye(n2))
    assert fl.ok
    scale = np.r_[np.full(n, np.max(np.abs(y[:n]))), np.full(n, np.max(np.abs(y[n:])))]
    M_fd = np.empty((n2, n2))
    for j in range(n2):
        d = rel_step * scale[j]
        yp, ym = y.copy(), y.copy()
        yp[j] += d
        ym[j] -= d
        fp = gear_flow(model, args, yp, tau0, tau0 + 1.0, rtol=rtol, atol=atol)
        fm = gear_flow(model, args, ym, tau0, tau0 + 1.0, rtol=rtol, atol=atol)
        # the perturbed flows cross the same switching surfaces (simultaneous crossings of
        # in-phase planets may come in another order)
        np.testing.assert_array_equal(np.sort(fp.event_index), np.sort(fl.event_index))
        np.testing.assert_array_equal(np.sort(fm.event_index), np.sort(fl.event_index))
        M_fd[:, j] = (fp.y_end - fm.y_end) / (2.0 * d)
    # compare in scaled coordinates (positions and velocities on a common footing)
    A = fl.V_end * scale[None, :] / scale[:, None]
    B = M_fd * scale[None, :] / scale[:, None]
    return fl, np.max(np.abs(A - B)) / np.max(np.abs(A)), (args, y, tau0)


def _max_saltation(model, args, y0, tau0, fl):
    """max |S - I| over the events of the flow ``fl`` (S from the kernel's fields and gradient)."""
    n2 = 2 * model.n
    worst = 0.0
    for t, i, s in zip(fl.event_tau, fl.event_index, fl.event_sign):
        part = gear_flow(model, args, y0, tau0, float(t), rtol=1e-12,
                         atol=default_atol(model, 1e-12), max_events=0)
        y = part.y_end
        mode_new = part.mode_end.copy()
        mode_old = mode_new.copy()
        m = i // 2                              # undo the transition of event i
        if i % 2 == 0:
            mode_old[m] = 0 if s > 0 else 1
        else:
            mode_old[m] = -1 if s > 0 else 0
        fm, fp = np.empty(n2), np.empty(n2)
        gk.gear_rhs(float(t), y, mode_old, args, fm)
        gk.gear_rhs(float(t), y, mode_new, args, fp)
        grad = np.empty(n2 + 1)
        gk.gear_event_grad(int(i), float(t), y, mode_new, args, grad)
        S = np.eye(n2) + np.outer(fp - fm, grad[:n2]) / (grad[:n2] @ fm + grad[n2])
        worst = max(worst, float(np.max(np.abs(S - np.eye(n2)))))
    return worst


def test_monodromy_matches_finite_differences_with_contact_loss():
    model = _model(ROT)
    fl, err, _ = _monodromy_vs_fd(model, 1800.0, 200)
    assert fl.event_tau.size >= 2           # contact changes inside the period
    assert err < 1e-5, err


def test_monodromy_matches_finite_differences_with_jumping_field():
    """Mesh dampers acting only in contact: the field jumps, the saltation matrix matters."""
    model = _contact_damped(_model(ROT), 1000.0)
    fl, err, (args, y0, tau0) = _monodromy_vs_fd(model, 1800.0, 200)
    assert fl.event_tau.size >= 2
    assert err < 1e-5, err
    # the check is sensitive: the saltation matrices are far from the identity
    assert _max_saltation(model, args, y0, tau0, fl) > 1e-2


@pytest.mark.slow
def test_monodromy_full_model_with_contact_loss():
    model = _model(FULL)
    fl, err, _ = _monodromy_vs_fd(model, 2100.0, 200)
    assert fl.event_tau.size >= 2
    assert err < 1e-5, err
