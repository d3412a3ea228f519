"""Lyapunov exponents by the Benettin / QR method (gearbif.analysis.lyapunov).

Known mathematics: the Lorenz spectrum (0.9056, 0, -14.5723 for sigma = 10,
rho = 28, beta = 8/3; Sprott, *Chaos and Time-Series Analysis*, 2003) and its
trace identity lambda_1 + lambda_2 + lambda_3 = -(sigma + 1 + beta); the forced
damped linear oscillator, whose exponents are the real parts of its eigenvalues
(-zeta omega_n twice when underdamped, -zeta omega_n +- omega_n sqrt(zeta^2 - 1)
when overdamped) whatever the forcing; for the gear, the sum of all exponents is
the time average of tr J, which only the damping sets, and a periodic orbit has
lambda_1 equal to its largest Floquet exponent (< 0 when it is stable).
"""

import dataclasses

import numpy as np
import pytest
from numba import njit

import gearbif
from gearbif.analysis.lyapunov import (JitSystem, LyapunovResult, gear_damping_trace,
                                       gear_lyapunov, largest_lyapunov, lyapunov_spectrum)
from gearbif.integrate.flow import default_atol, gear_flow
from gearbif.kernels import gear as gk
from gearbif.model.case import CaseError


# One jitted pair for both textbook systems (p[0] selects): the generic Benettin
# kernel is compiled per system and process, so this halves the compilation time.
LORENZ_ID, OSCILLATOR_ID = 0.0, 1.0


@njit(cache=True)
def textbook(t, y, mode, p, out):
    """Lorenz (p = [0, sigma, rho, beta]) or the forced damped oscillator
    x'' + 2 zeta wn x' + wn^2 x = F cos(W t) (p = [1, zeta, wn, F, W]), non-autonomous."""
    if p[0] == LORENZ_ID:
        s, r, b = p[1], p[2], p[3]
        out[0] = s * (y[1] - y[0])
        out[1] = y[0] * (r - y[2]) - y[1]
        out[2] = y[0] * y[1] - b * y[2]
    else:
        z, wn, F, W = p[1], p[2], p[3], p[4]
        out[0] = y[1]
        out[1] = F * np.cos(W * t) - 2.0 * z * wn * y[1] - wn * wn * y[0]


@njit(cache=True)
def textbook_jvp(t, y, mode, p, V, out):
    for j in range(V.shape[1]):
        if p[0] == LORENZ_ID:
            s, r, b = p[1], p[2], p[3]
            out[0, j] = s * (V[1, j] - V[0, j])
            out[1, j] = (r - y[2]) * V[0, j] - V[1, j] - y[0] * V[2, j]
            out[2, j] = y[1] * V[0, j] + y[0] * V[1, j] - b * V[2, j]
        else:
            z, wn = p[1], p[2]
            out[0, j] = V[1, j]
            out[1, j] = -2.0 * z * wn * V[1, j] - wn * wn * V[0, j]


TEXTBOOK = JitSystem(textbook, textbook_jvp)
LORENZ = OSCILLATOR = TEXTBOOK
SIGMA, RHO, BETA = 10.0, 28.0, 8.0 / 3.0
LORENZ_P = np.array([LORENZ_ID, SIGMA, RHO, BETA])


@pytest.fixture(scope="module")
def lorenz_spectrum():
    p = LORENZ_P
    return lyapunov_spectrum(LORENZ, np.array([1.0, 1.0, 20.0]), p, transient=50.0,
                             discard_chunks=10, n_chunks=1000, chunk=1.0, rtol=1e-10, atol=1e-10)


# A finite-time exponent of a chaotic trajectory is a statistic: it depends on the trajectory
# (start, tolerances, the machine's floating point), with the batch-means standard error as its
# spread. Measured over three starts, 1000 chunks: l1 = 0.905..0.916 with errors 0.007..0.009
# (a fixed 2 % band was only 2 to 2.7 standard errors wide), l2 = -0.001..0.001 with errors
# 0.003..0.004, l3 = -14.571..-14.583 with errors 0.005..0.007. The tests allow SIGMAS standard
# errors plus the finite-time bias of order 1/T (1e-3 here), and require the errors to be small
# (ERROR_CEILING relative) so that the check is tight.
SIGMAS = 4.0
FINITE_TIME_BIAS = 1e-3
ERROR_CEILING = 0.02


def _within_error(value, known, error):
    return abs(value - known) <= SIGMAS * error + FINITE_TIME_BIAS


def test_lorenz_spectrum(lorenz_spectrum):
    r = lorenz_spectrum
    assert isinstance(r, LyapunovResult) and r.success
    l1, l2, l3 = r.exponents
    assert np.all(r.error > 0) and np.all(np.isfinite(r.half_difference))
    assert r.error[0] < ERROR_CEILING * 0.9056 and r.error[2] < ERROR_CEILING * 14.5723
    assert r.error[1] < ERROR_CEILING
    # the known values lie within a few standard errors (the error estimate is honest)
    assert _within_error(l1, 0.9056, r.error[0])
    assert _within_error(l2, 0.0, r.error[1])
    assert _within_error(l3, -14.5723, r.error[2])
    assert np.all(np.diff(r.exponents) <= 0)
    # D_KY = 2 + (l1 + l2) / |l3| = 2.062; its error from those of l1, l2 (l3's is 1e-3 relative)
    ky_error = np.hypot(r.error[0], r.error[1]) / abs(l3)
    assert abs(r.kaplan_yorke_dimension - 2.062) <= SIGMAS * ky_error + FINITE_TIME_BIAS


def test_lorenz_trace_identity(lorenz_spectrum):
    # sum of all exponents = time average of tr J = -(sigma + 1 + beta), exactly
    r = lorenz_spectrum
    assert r.sum == pytest.approx(-(SIGMA + 1.0 + BETA), rel=1e-6)


def test_lorenz_history(lorenz_spectrum):
    r = lorenz_spectrum
    assert r.history.shape == (1000, 3) and r.n_chunks == 1000
    np.testing.assert_allclose(r.history[-1], r.exponents, rtol=1e-12)
    np.testing.assert_allclose(r.history_time, np.arange(1, 1001, dtype=float))
    # the running estimate settles: late rows spread far less than early ones
    assert np.ptp(r.history[500:, 0]) < 0.2 * np.ptp(r.history[:100, 0])
    assert r.transient == pytest.approx(60.0)
    assert r.to_dict()["exponents"] == pytest.approx(list(r.exponents))


def test_largest_lyapunov_lorenz():
    p = LORENZ_P
    r = largest_lyapunov(LORENZ, np.array([1.0, 1.0, 20.0]), p, transient=50.0,
                         n_chunks=1000, chunk=1.0, rtol=1e-10, atol=1e-10, seed=3)
    assert r.m == 1
    assert r.error[0] < ERROR_CEILING * 0.9056
    assert _within_error(r.largest, 0.9056, r.error[0])


@pytest.mark.parametrize("zeta", [0.05, 0.3])
def test_forced_underdamped_oscillator(zeta):
    wn, W = 2.0, 1.3
    T = 2.0 * np.pi / W
    p = np.array([OSCILLATOR_ID, zeta, wn, 1.0, W])
    r = lyapunov_spectrum(OSCILLATOR, np.array([0.5, 0.0]), p, n_chunks=400, chunk=T,
                          discard_chunks=10, rtol=1e-10, atol=1e-12, forcing_period=T)
    np.testing.assert_allclose(r.exponents, -zeta * wn, rtol=0.02)
    # trace identity: exact (no 1/T bias in the sum)
    assert r.sum == pytest.approx(-2.0 * zeta * wn, rel=1e-7)
    np.testing.assert_allclose(r.per_period, r.exponents * T)


def test_forced_overdamped_oscillator():
    zeta, wn, W = 2.0, 2.0, 1.3
    p = np.array([OSCILLATOR_ID, zeta, wn, 1.0, W])
    # the chunk keeps exp((l2 - l1) chunk) far above round-off
    r = lyapunov_spectrum(OSCILLATOR, np.array([0.5, 0.0]), p, n_chunks=2000, chunk=1.0,
                          discard_chunks=10, rtol=1e-10, atol=1e-12)
    root = wn * np.sqrt(zeta * zeta - 1.0)
    np.testing.assert_allclose(r.exponents, [-zeta * wn + root, -zeta * wn - root], rtol=0.02)
    assert r.sum == pytest.approx(-2.0 * zeta * wn, rel=1e-6)


def test_bad_input_raises():
    p = LORENZ_P
    with pytest.raises(CaseError, match="lyapunov.m"):
        lyapunov_spectrum(LORENZ, np.ones(3), p, m=4)
    with pytest.raises(CaseError, match="lyapunov.chunk"):
        lyapunov_spectrum(LORENZ, np.ones(3), p, chunk=0.0)
    with pytest.raises(CaseError, match="lyapunov.n_chunks"):
        lyapunov_spectrum(LORENZ, np.ones(3), p, n_chunks=0)


# ---------------------------------------------------------------- gear

CASE = gearbif.load_case("masoumi2015-translational")


@pytest.fixture(scope="module")
def model():
    return gearbif.build_model(CASE)


def _kernel_trace(model, f, mode):
    """tr J [1/s] of the gear kernel at a random state (per mesh cycle times f_m)."""
    args = model.args(f)
    n2 = 2 * model.n
    J = np.empty((n2, n2))
    y = np.random.default_rng(0).standard_normal(n2) * 1e-6
    gk.gear_jacobian(0.37, y, np.asarray(mode, dtype=np.int64), args, J)
    return np.trace(J) * f


def test_damping_trace_matches_the_kernel_jacobian(model):
    tr = gear_damping_trace(model)
    assert tr == pytest.approx(-np.sum(np.diag(model.damping) / model.lin.mass))
    # stiffness sits in the off-diagonal block: tr J depends on the damping only
    for mode in (np.ones(model.n_mesh), np.zeros(model.n_mesh)):
        assert _kernel_trace(model, 4000.0, mode) == pytest.approx(tr, rel=1e-12)


def test_damping_trace_with_switched_mesh_dampers():
    case = CASE.with_(damping=dataclasses.replace(CASE.damping, mesh_damping="contact"),
                      sun_planet=dataclasses.replace(CASE.sun_planet, damping=800.0),
                      ring_planet=dataclasses.replace(CASE.ring_planet, damping=600.0))
    m = gearbif.build_model(case)
    nm = m.n_mesh
    assert np.any(m.damping_switch > 0)
    on = gear_damping_trace(m, contact_fraction=np.ones(nm))
    off = gear_damping_trace(m, contact_fraction=np.zeros(nm))
    assert on < off
    assert _kernel_trace(m, 4000.0, np.ones(nm)) == pytest.approx(on, rel=1e-12)
    assert _kernel_trace(m, 4000.0, np.zeros(nm)) == pytest.approx(off, rel=1e-12)
    half = gear_damping_trace(m, contact_fraction=np.full(nm, 0.5))
    assert half == pytest.approx(0.5 * (on + off), rel=1e-12)


def test_gear_trace_identity_with_contact_loss(model):
    # 5300 Hz: the meshes separate every cycle (events and mode switches in the
    # tangent dynamics); sum of all 36 exponents = mean tr J
    tr = gear_damping_trace(model)
    # tangent vectors in the error control: the identity holds to the tolerance
    r = gear_lyapunov(model, 5300.0, transient_periods=300, periods=5, align_periods=0,
                      rtol=1e-9, var_error=True)
    assert r.success and r.m == 2 * model.n
    assert r.counters["events"] > 0
    assert r.time_unit == "s"
    assert r.sum == pytest.approx(tr, rel=1e-6)
    # default: steps chosen for the state only; the stiff, strongly damped torsional
    # directions are then integrated less accurately (documented ~3e-5 at rtol 1e-9)
    r = gear_lyapunov(model, 5300.0, transient_periods=300, periods=5, align_periods=0,
                      rtol=1e-9)
    assert r.sum == pytest.approx(tr, rel=1e-4)


def test_gear_periodic_point_has_negative_largest_exponent(model):
    f = 3000.0
    r = gear_lyapunov(model, f, m=1, transient_periods=300, periods=200, align_periods=30,
                      rtol=1e-9)
    assert r.success
    lam, err = r.largest, r.error[0]
    assert lam + 3 * err < 0
    assert r.per_period[0] == pytest.approx(lam / f)
    # the periodic orbit's largest Floquet exponent, from the monodromy matrix
    args = model.args(f)
    mon = gear_flow(model, args, r.final_state, 0.0, 1.0, rtol=1e-10,
                    atol=default_atol(model, 1e-10), mode0=r.final_mode, V0=np.eye(2 * model.n))
    assert np.max(np.abs(mon.y_end - r.final_state)) < 1e-6 * np.max(np.abs(r.final_state))
    floquet = np.max(np.log(np.abs(np.linalg.eigvals(mon.V_end)))) * f
    assert abs(lam - floquet) < 3 * err + 0.05 * abs(floquet)


@pytest.mark.slow
def test_gear_chaotic_points(model):
    """The regimes of docs/REGIMES.md: chaos at 8200 Hz (symmetric) and 5000 Hz (symmetry broken)."""
    from gearbif.analysis.imbalance import imbalance

    # 8200 Hz: lambda_1 > 0 well beyond its error, yet the chaotic attractor keeps
    # the cyclic symmetry (no bearing imbalance)
    r = gearbif.simulate(model, 8200.0, transient_periods=1000, periods=20, rtol=1e-9,
                         samples_per_period=20)
    lam = gear_lyapunov(model, 8200.0, m=1, initial_state=r, transient_periods=0,
                        periods=500, align_periods=30, rtol=1e-9)
    assert lam.largest - 3 * lam.error[0] > 0
    assert imbalance(r, model).sun_imbalance < 1e-6
    # 5000 Hz: chaos with broken symmetry, the sun bearing carries a dynamic
    # imbalance of the order of the nominal mesh force
    r = gearbif.simulate(model, 5000.0, transient_periods=1000, periods=20, rtol=1e-9,
                         samples_per_period=20)
    im = imbalance(r, model)
    assert im.symmetry_index > 0.1
    assert im.sun_imbalance > 0.1
