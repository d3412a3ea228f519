"""One tangent vector carried in the state (kernels.gear_tangent, lyapunov.benettin_tangent).

The verdicts' lambda_1 integrates z = [y, v] with one callable for f(y) and J(y) v. The
trajectory must be the matrix path's bit for bit (the step is controlled on y alone), the
exponent equal to rounding, the saltation at contact changes the same.
"""

import numpy as np
import pytest
from numba import njit

from gearbif import Damping, build_model, load_case
from gearbif.integrate.flow import default_atol, divergence_bound, gear_flow, initial_mode
from gearbif.kernels import codes
from gearbif.kernels import gear as gk
from gearbif.kernels import gear_integrate as gi
from gearbif.kernels import gear_tangent as gt
from gearbif.kernels.codes import step_control
from gearbif.kernels.events import apply_saltation

# (case, mesh frequency [Hz] with contact loss on the attractor, damping)
CASES = [("masoumi2015-translational", 2100.0, "modal"),
         ("masoumi2015-translational", 2100.0, "mesh dampers in contact"),
         ("masoumi2015-rotational", 1800.0, "modal")]


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"{c[0]}-{c[2]}")
def trans(request):
    """Both paper cases at a mesh frequency with contact loss on the attractor, and a state
    there; the translational one also with Rayleigh damping whose mesh dampers act in
    contact only (the field jumps at every contact change: saltation matrices)."""
    name, f_hz, damping = request.param
    case = load_case(name)
    if damping != "modal":
        case = case.with_(damping=Damping(kind="rayleigh", rayleigh_alpha=15.0,
                                          rayleigh_beta=2e-7, mesh_damping="contact"))
    model = build_model(case)
    T = model.case.sun_torque
    args = model.args(f_hz, T)
    fr = gear_flow(model, args, model.equilibrium_state(T), 0.0, 150.0, rtol=1e-8,
                   atol=default_atol(model, 1e-8, 1.0))
    assert fr.ok
    return model, args, fr.y_end


def _rng_state(model, seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=2 * model.n) * 1e-5, rng.normal(size=2 * model.n)


@pytest.mark.parametrize("modes", [(1, 1, 1, 1, 1, 1), (1, 0, 1, -1, 0, 1)])
def test_the_field_of_state_and_tangent_is_f_and_jv(trans, modes):
    model, args, _ = trans
    y, v = _rng_state(model, 3)
    mode = np.resize(np.array(modes, dtype=np.int64), model.n_mesh)
    out = np.empty(4 * model.n)
    gt.rhs_tangent_full(0.37, np.concatenate([y, v]), mode, args, out)
    f = np.empty_like(y)
    gk.rhs_full(0.37, y, mode, args, f)
    jv = np.empty((y.size, 1))
    gk.jvp_one_full(0.37, y, mode, args, v.reshape(-1, 1).copy(), jv)
    assert np.array_equal(out[:y.size], f)                  # the state's field, bit for bit
    scale = np.max(np.abs(jv))
    assert np.max(np.abs(out[y.size:] - jv[:, 0])) <= 1e-15 * scale    # rounding (8e-19 seen)
    # affine within a contact state: the central difference is J v to rounding
    eps = 1e-7
    fp, fm = np.empty_like(y), np.empty_like(y)
    gk.rhs_full(0.37, y + eps * v, mode, args, fp)
    gk.rhs_full(0.37, y - eps * v, mode, args, fm)
    assert np.max(np.abs((fp - fm) / (2 * eps) - out[y.size:])) <= 1e-6 * scale


@njit
def _matrix_saltation(i, t, y, mode_old, mode_new, V, args):
    n = y.shape[0]
    apply_saltation(gk.rhs_full, gk.event_grad_full, args, i, t, y, mode_old, mode_new, V,
                    np.empty(n), np.empty(n), np.empty(n + 1), np.empty((n, 1)))


def test_a_contact_change_applies_the_matrix_paths_saltation(trans):
    model, args, _ = trans
    y, v = _rng_state(model, 5)
    for i, direction in ((2, -1), (3, 1)):          # mesh 1: loses drive contact / back side
        mode = np.ones(model.n_mesh, dtype=np.int64)
        if i == 3:
            mode[1] = -1                              # back-side contact on mesh 1
        z, mode_t = np.concatenate([y, v]), mode.copy()
        gt.on_event_tangent_full(i, direction, 0.2, z, mode_t, args)
        V, mode_m = v.reshape(-1, 1).copy(), mode.copy()
        gk.gear_on_event(i, direction, 0.2, y, mode_m, args)
        _matrix_saltation(i, 0.2, y, mode, mode_m, V, args)
        assert np.array_equal(mode_t, mode_m) and not np.array_equal(mode_t, mode)
        assert np.array_equal(z[:y.size], y)                # the state is not touched
        # off the event surface the mesh force differs between the contact states: S != I
        assert np.max(np.abs(z[y.size:] - v)) > 1e-3 * np.max(np.abs(v))
        assert np.array_equal(z[y.size:], V[:, 0])


def _lyapunov(model, args, y0, monkeypatch, matrix, transient=0.0, n_discard=0, chunks=20):
    if matrix:
        monkeypatch.setattr(gi, "_tangent_in_state", lambda *a: False)
    else:
        monkeypatch.undo()
    n = y0.size
    ctrl = step_control("dop853", 1e-8, default_atol(model, 1e-8, 1.0), n,
                        y_bound=divergence_bound(model))
    mode = initial_mode(model, args, 0.0, y0)
    Q = (np.arange(n, dtype=float) + 1.0).reshape(n, 1)
    Q /= np.linalg.norm(Q)
    out = dict(y_end=np.empty(n), log_r=np.empty((chunks, 1)), history=np.empty((chunks, 1)),
               y_chunks=np.empty((chunks, n)), counters=np.zeros(codes.N_COUNTERS, np.int64))
    res = gi.benettin_qr_gear(args, 0.0, transient, y0, mode, Q, 1.0, chunks, n_discard, ctrl,
                              np.zeros(2 * model.n_mesh, dtype=np.int64), out["y_end"],
                              out["log_r"], out["history"], out["y_chunks"], out["counters"])
    return res, out, Q, mode


@pytest.mark.parametrize("transient, n_discard", [(0.0, 0), (3.0, 4)])
def test_lambda1_with_the_tangent_in_the_state_is_the_matrix_paths(trans, monkeypatch,
                                                                   transient, n_discard):
    model, args, y0 = trans
    res_m, out_m, Q_m, mode_m = _lyapunov(model, args, y0, monkeypatch, True, transient, n_discard)
    res_t, out_t, Q_t, mode_t = _lyapunov(model, args, y0, monkeypatch, False, transient, n_discard)
    assert res_m[1:] == res_t[1:] == (codes.STATUS_OK, 20) and res_m[0] == res_t[0]
    c_m, c_t = out_m["counters"], out_t["counters"]
    assert c_t[codes.C_NEVENT] > 0                      # contact changes: saltations
    for c in (codes.C_NSTEP, codes.C_NREJECT, codes.C_NEVENT, codes.C_NFEV):
        assert c_m[c] == c_t[c]                          # the same steps
    if transient == 0.0:                                 # (the transient is a plain flow)
        assert c_t[codes.C_NJVP] == c_t[codes.C_NFEV]   # every evaluation is also J v
    assert np.array_equal(out_m["y_end"], out_t["y_end"]) and np.array_equal(mode_m, mode_t)
    assert np.array_equal(out_m["y_chunks"], out_t["y_chunks"])
    # the tangent vectors differ by rounding only (1e-14 seen)
    assert np.max(np.abs(out_m["log_r"] - out_t["log_r"])) < 1e-11
    assert np.max(np.abs(out_m["history"] - out_t["history"])) < 1e-11
    assert np.max(np.abs(Q_m - Q_t)) < 1e-11


def test_the_paths_are_chosen_by_vector_count_and_error_control(trans):
    model, args, y0 = trans
    n = y0.size
    plain = step_control("dop853", 1e-8, 1e-14, n)
    with_var = step_control("dop853", 1e-8, 1e-14, n, var_error=True)
    assert gi._tangent_in_state(args, np.empty((n, 1)), plain)
    assert not gi._tangent_in_state(args, np.empty((n, 2)), plain)
    assert not gi._tangent_in_state(args, np.empty((n, 1)), with_var)
