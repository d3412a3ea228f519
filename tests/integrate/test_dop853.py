"""The 8th-order Dormand-Prince 8(5,3) kernel (:mod:`gearbif.kernels.dop853`).

* Fixed-step global error on a damped linear oscillator (closed form) ~ h^8.
* Dense output: within one step from the exact state, the interpolation error
  of the order-7 polynomial ~ h^8 (local error of an order-7 interpolant).
* Event location: level crossings of the closed-form solution, to 1e-11.
* Against dp5 at tight tolerance on the gear models from the same state on the
  attractor, with contact loss: recorded RMS (1e-8 relative), the same contact
  event sequence, and the monodromy matrix (variational equations with
  saltation) to 1e-7.
"""

import dataclasses

import numpy as np
import pytest
from numba import njit
from scipy.optimize import brentq

from gearbif.integrate import default_atol, gear_flow, simulate
from gearbif.integrate.generic import ode_flow
from gearbif.integrate.simulate import as_model
from gearbif.kernels import dop853, pairs, rk
from gearbif.kernels.noop import no_jvp, no_on_event
from gearbif.model.gear_model import build_model

ROT = "masoumi2015-rotational"
FULL = "masoumi2015-translational"
W, ZETA = 2.0 * np.pi, 0.05


@njit(cache=True)
def osc_rhs(t, y, mode, args, out):
    """x'' + 2 zeta w x' + w^2 x = 0."""
    w, z = args[0], args[1]
    out[0] = y[1]
    out[1] = -w * w * y[0] - 2.0 * z * w * y[1]


@njit(cache=True)
def osc_events(t, y, mode, args, out):
    """Level crossing x = c (c = args[2])."""
    out[0] = y[0] - args[2]


@njit(cache=True)
def osc_event_grad(i, t, y, mode, args, grad):
    grad[:] = 0.0
    grad[0] = 1.0


def osc_exact(t, w=W, z=ZETA):
    """Solution with x(0) = 1, x'(0) = 0."""
    wd = w * np.sqrt(1.0 - z * z)
    e = np.exp(-z * w * t)
    return np.array([e * (np.cos(wd * t) + z * w / wd * np.sin(wd * t)),
                     -e * (w * w / wd) * np.sin(wd * t)])


def _osc(t1, level=10.0, **kw):
    """ode_flow on the oscillator; a level event that never fires (one specialization)."""
    return ode_flow(osc_rhs, np.array([W, ZETA, level]), np.array([1.0, 0.0]), 0.0, t1,
                    events=osc_events, event_grad=osc_event_grad, on_event=no_on_event,
                    n_events=1, method="dop853", **kw)


def test_unknown_method_is_rejected():
    with pytest.raises(ValueError, match="method"):
        ode_flow(osc_rhs, np.array([W, ZETA]), np.array([1.0, 0.0]), 0.0, 1.0, method="rk4")


def test_fixed_step_order_eight():
    t1 = 10.0
    nsteps = np.array([40.0, 60.0, 80.0, 120.0])
    errs = []
    for ns in nsteps:
        h = t1 / ns
        r = _osc(t1, rtol=1.0, atol=1e6, h0=h, hmax=h)
        assert r.ok and r.counters[rk.C_NREJECT] == 0 and r.counters[rk.C_NSTEP] == ns
        errs.append(np.max(np.abs(r.y_end - osc_exact(t1))))
    slope = np.polyfit(np.log(t1 / nsteps), np.log(errs), 1)[0]
    assert 7.5 < slope < 8.6, (slope, errs)


def test_global_error_follows_tolerance_and_beats_dp5():
    t1 = 10.0
    for rtol in (1e-7, 1e-10, 1e-13):
        a = _osc(t1, rtol=rtol, atol=rtol)
        assert a.ok
        err = np.max(np.abs(a.y_end - osc_exact(t1)))
        assert err < 30 * rtol, (rtol, err)
    # at tight tolerance far fewer right-hand sides than dp5 for the same accuracy
    b = ode_flow(osc_rhs, np.array([W, ZETA, 10.0]), np.array([1.0, 0.0]), 0.0, t1,
                 rtol=1e-13, atol=1e-13)
    assert np.max(np.abs(b.y_end - osc_exact(t1))) < 30e-13
    assert a.counters[rk.C_NFEV] < 0.3 * b.counters[rk.C_NFEV]


def test_dense_output_order_seven():
    """One step of size h from the exact state: samples inside the step err ~ h^8."""
    hs = np.array([0.1, 0.07, 0.05, 0.035])
    errs = []
    for h in hs:
        th = np.linspace(0.05, 0.95, 19) * h
        r = _osc(h, rtol=1.0, atol=1e6, h0=h, hmax=h, t_out=th)
        assert r.ok and r.counters[rk.C_NSTEP] == 1
        ex = np.array([osc_exact(t) for t in th])
        # interpolation error well above the step's own (order-8, local h^9) error
        errs.append(np.max(np.abs(r.y_out - ex)))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 7.5 < slope < 8.5, (slope, errs)


def test_dense_output_samples_along_adaptive_run():
    t_out = np.linspace(0.0, 10.0, 301)
    r = _osc(10.0, rtol=1e-11, atol=1e-11, t_out=t_out)
    ex = np.array([osc_exact(t) for t in t_out])
    assert np.max(np.abs(r.y_out - ex)) < 1e-9


def test_event_location_against_closed_form_crossings():
    level, t_end = 0.1, 6.0
    x = lambda t: osc_exact(t)[0] - level                      # noqa: E731
    grid = np.linspace(0.0, t_end, 6001)
    xs = np.array([x(t) for t in grid])
    brackets = np.nonzero(np.sign(xs[:-1]) != np.sign(xs[1:]))[0]
    exact = np.array([brentq(x, grid[k], grid[k + 1], xtol=1e-15, rtol=1e-15) for k in brackets])
    sign_exact = np.where(xs[brackets + 1] > 0, 1, -1)
    assert exact.size >= 8
    for direction in (0, 1):
        ev_t = np.empty(64)
        ev_i = np.empty(64, np.int64)
        ev_s = np.empty(64, np.int64)
        cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
        _, _, status, n_log = rk.integrate(
            osc_rhs, no_jvp, osc_events, osc_event_grad, no_on_event, np.array([W, ZETA, level]),
            0.0, t_end, np.array([1.0, 0.0]), np.zeros(1, np.int64), np.empty((2, 0)),
            rk.step_control("dop853", 1e-12, 1e-14, 2, max_steps=10**7), np.empty(0),
            np.empty((0, 2)), np.empty((0, 1), np.int64), np.full(1, direction, np.int64),
            np.zeros(1, np.bool_), ev_t, ev_i, ev_s, cnt, pairs.BOTH)
        assert status == rk.STATUS_OK
        keep = sign_exact > 0 if direction else np.ones(exact.size, bool)
        assert n_log == keep.sum()
        np.testing.assert_array_equal(ev_s[:n_log], sign_exact[keep])
        assert np.max(np.abs(ev_t[:n_log] - exact[keep])) < 1e-11


# ------------------------------------------------------------------ gear models

_MODELS = {}


def _model(name):
    if name not in _MODELS:
        _MODELS[name] = as_model(name)
    return _MODELS[name]


@pytest.mark.parametrize("name, f, settle", [(ROT, 1800.0, 200), (FULL, 2100.0, 200)])
def test_matches_dp5_with_contact_loss(name, f, settle):
    model = _model(name)
    pre = simulate(model, f, transient_periods=settle, periods=1, samples_per_period=4,
                   rtol=1e-9, method="dop853")
    assert pre.success
    kw = dict(transient_periods=0, periods=3, samples_per_period=50, initial_state=pre,
              rtol=1e-12, atol=default_atol(model, 1e-12))
    a = simulate(model, f, method="dp5", **kw)
    b = simulate(model, f, method="dop853", **kw)
    assert a.success and b.success
    assert len(a.events) > 0                                 # the premise: contact loss
    assert [(e.mesh, e.before, e.after) for e in a.events] == \
           [(e.mesh, e.before, e.after) for e in b.events]
    dt = max(abs(ea.time - eb.time) for ea, eb in zip(a.events, b.events)) * f
    assert dt < 1e-9, dt
    # RMS (mean removed) of every coordinate and mesh deflection that moves
    def rms(r):
        x = np.concatenate([r.q, r.mesh_deflection], axis=1)
        return np.sqrt(np.mean((x - x.mean(axis=0)) ** 2, axis=0))
    ra, rb = rms(a), rms(b)
    moving = ra > 1e-3 * ra.max()
    assert moving.sum() >= 4
    rel = np.max(np.abs(ra - rb)[moving] / ra[moving])
    assert rel < 1e-8, rel
    # fewer right-hand-side evaluations at this tolerance
    assert b.counters["rhs_evaluations"] < a.counters["rhs_evaluations"]


def _contact_damped(model, c):
    """Mesh dampers acting only in contact: the field jumps at contact events (saltation)."""
    case = model.case
    case = case.with_(damping=dataclasses.replace(case.damping, mesh_damping="contact"),
                      sun_planet=dataclasses.replace(case.sun_planet, damping=c),
                      ring_planet=dataclasses.replace(case.ring_planet, damping=c))
    return build_model(case)


@pytest.mark.parametrize("name, f, jump", [(ROT, 1800.0, False), (ROT, 1800.0, True),
                                           (FULL, 2100.0, False)])
def test_monodromy_matches_dp5(name, f, jump):
    model = _contact_damped(_model(name), 1000.0) if jump else _model(name)
    args = model.args(f)
    y = gear_flow(model, args, model.equilibrium_state(), 0.0, 200.0, rtol=1e-9,
                  atol=default_atol(model, 1e-9), method="dop853").y_end
    n2 = y.size
    rtol = 1e-12
    atol = default_atol(model, rtol)
    res = {m: gear_flow(model, args, y, 200.0, 201.0, rtol=rtol, atol=atol, V0=np.eye(n2),
                        method=m) for m in ("dp5", "dop853")}
    a, b = res["dp5"], res["dop853"]
    assert a.ok and b.ok
    assert a.event_tau.size >= 2                               # contact changes in the period
    np.testing.assert_array_equal(np.sort(a.event_index), np.sort(b.event_index))
    n = n2 // 2
    scale = np.r_[np.full(n, np.max(np.abs(y[:n]))), np.full(n, np.max(np.abs(y[n:])))]
    A = a.V_end * scale[None, :] / scale[:, None]
    B = b.V_end * scale[None, :] / scale[:, None]
    err = np.max(np.abs(A - B)) / np.max(np.abs(A))
    assert err < 1e-7, err
    assert b.counters[rk.C_NJVP] < a.counters[rk.C_NJVP]
    # V in the error control: same monodromy
    c = gear_flow(model, args, y, 200.0, 201.0, rtol=rtol, atol=atol, V0=np.eye(n2),
                  method="dop853", var_error=True)
    C = c.V_end * scale[None, :] / scale[:, None]
    assert c.ok and np.max(np.abs(A - C)) / np.max(np.abs(A)) < 1e-7
