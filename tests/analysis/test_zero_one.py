"""0-1 test for chaos on signals with known dynamics.

Thresholds come from the spread measured over 20 random starts (or phases) and
N = 500, 1000, 2000 samples with the default 100 random c (seeds 0..19):

=============================  =====================  =================
signal                         K measured (min..max)  asserted
=============================  =====================  =================
logistic r = 4                 0.9941 .. 0.9991       K > 0.98
  same, mean/std = 280         identical (to 1e-12)   K > 0.98
logistic r = 3.5 (period 4)    -0.035 .. -0.002       abs(K) < 0.1
period 3 + period 7, mean 50   -0.027 .. 0.020 (N>=1000)  abs(K) < 0.1
cos(n) + cos(sqrt(2) n)        -0.027 .. 0.017 (N>=1000)  abs(K) < 0.1
Gaussian white noise           0.9964 .. 0.9993       K > 0.98
=============================  =====================  =================

so each threshold is several times the measured spread away from the values.
"""

import functools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gearbif.analysis import zero_one_test
from gearbif.analysis.zero_one import (
    C_RANGE,
    DEFAULT_LOW_FREQUENCY_MAX,
    principal_observables,
    spectral_fraction,
    zero_one_test_multi,
)
from gearbif.model.case import CaseError

STARTS = (0.123, 0.377, 0.61, 0.805)  # initial conditions of the logistic map


def _logistic(r, n, x0=0.3, n_transient=1000):
    x = x0
    out = np.empty(n)
    for i in range(n_transient + n):
        x = r * x * (1.0 - x)
        if i >= n_transient:
            out[i - n_transient] = x
    return out


def _reference_k_c(phi, c, n_cut):
    """Direct O(N n_cut) evaluation of K_c from the definitions (centred data, no FFT)."""
    phi = phi - phi.mean()
    n = phi.size
    j = np.arange(1, n + 1)
    p = np.cumsum(phi * np.cos(j * c))
    q = np.cumsum(phi * np.sin(j * c))
    lags = np.arange(1, n_cut + 1)
    m = np.array([np.mean((p[k:] - p[:-k]) ** 2 + (q[k:] - q[:-k]) ** 2) for k in lags])
    return np.corrcoef(lags, m)[0, 1]


@functools.lru_cache(maxsize=4)
def _lorenz_x(dt, n):
    """x of the Lorenz system (10, 28, 8/3) on the attractor, sampled every dt (dense output)."""
    def rhs(t, s):
        x, y, z = s
        return [10 * (y - x), x * (28 - z) - y, x * y - 8 / 3 * z]

    start = solve_ivp(rhs, (0, 30), [1.0, 1.0, 1.0], method="DOP853", rtol=1e-8, atol=1e-8).y[:, -1]
    t = dt * np.arange(n)
    sol = solve_ivp(rhs, (0, t[-1]), start, method="DOP853", rtol=1e-8, atol=1e-8, dense_output=True)
    return sol.sol(t)[0]


# --------------------------------------------------------------------------- known dynamics
@pytest.mark.parametrize("x0", STARTS)
def test_logistic_r4_is_chaotic(x0):
    res = zero_one_test(_logistic(4.0, 1000, x0))
    assert res.K > 0.98
    assert res.status == "ok" and res.usable and res.K_c.size == 100


@pytest.mark.parametrize("x0", STARTS)
def test_large_mean_does_not_hide_chaos(x0):
    """mean/std = 280: the raw modified displacement fell to K = 0.63 here; centring gives K ~ 1."""
    x = _logistic(4.0, 2000, x0)
    shifted = x - x.mean() + 280.0 * x.std()
    assert shifted.mean() / shifted.std() == pytest.approx(280.0)
    res = zero_one_test(shifted)
    assert res.K > 0.98 and res.mean == pytest.approx(280.0 * x.std())
    assert res.K == pytest.approx(zero_one_test(x).K, abs=1e-9)  # K does not see the mean


@pytest.mark.parametrize("x0", STARTS)
@pytest.mark.parametrize("offset", [0.0, 1e3])
def test_logistic_r35_period4_is_regular(x0, offset):
    x = _logistic(3.5, 1000, x0)
    assert np.max(np.abs(x[4:] - x[:-4])) < 1e-9  # it is the period-4 orbit
    res = zero_one_test(x + offset)
    assert abs(res.K) < 0.1 and res.usable


def test_logistic_r355_period8_is_regular():
    x = _logistic(3.55, 2000)
    assert np.max(np.abs(x[8:] - x[:-8])) < 1e-9
    assert abs(zero_one_test(x).K) < 0.1


@pytest.mark.parametrize("phase", [0.0, 1.3, 4.1])
def test_periodic_signal_with_large_mean_is_regular(phase):
    n = np.arange(2000)
    x = 50.0 + np.cos(2 * np.pi * n / 3 + phase) + 0.3 * np.sin(2 * np.pi * n / 7)
    res = zero_one_test(x)
    assert abs(res.K) < 0.1 and res.usable


@pytest.mark.parametrize("phase", [0.0, 2.2])
@pytest.mark.parametrize("ratio", [np.sqrt(2.0), (1 + np.sqrt(5.0)) / 2])
def test_quasiperiodic_two_incommensurate_frequencies_is_regular(phase, ratio):
    n = np.arange(1, 3001)
    x = 10.0 + np.cos(n) + 0.7 * np.cos(ratio * n + phase)
    res = zero_one_test(x)
    assert abs(res.K) < 0.1 and res.usable


def test_iid_noise_diffuses():
    rng = np.random.default_rng(7)
    assert zero_one_test(rng.normal(size=2000)).K > 0.98


# --------------------------------------------------------------------------- oversampling
def test_oversampled_flow_is_flagged_and_stroboscopic_rate_is_not():
    """Lorenz x: sampling step 0.02 puts ~all power below pi/5 and K is wrong; 0.2 is right."""
    fine = _lorenz_x(0.02, 1000)
    res = zero_one_test(fine)
    assert res.low_frequency_fraction > 0.99 and res.status == "oversampled" and not res.usable
    assert res.K < 0.5  # what an unflagged K would have claimed: "regular", for a chaotic flow
    with pytest.raises(CaseError, match="oversampled"):
        zero_one_test(fine, strict=True)
    coarse = zero_one_test(_lorenz_x(0.2, 1000), strict=True)
    assert coarse.usable and coarse.K > 0.98
    assert coarse.low_frequency_fraction < DEFAULT_LOW_FREQUENCY_MAX


def test_spectral_fraction_of_white_noise_and_of_lines():
    x = np.random.default_rng(3).normal(size=4001)
    # white noise: the band's share of [0, pi], to sampling error ~ 1/sqrt(N/2 bins)
    assert spectral_fraction(x, (0.0, np.pi / 5)) == pytest.approx(0.2, abs=0.03)
    assert spectral_fraction(x, C_RANGE) == pytest.approx(0.6, abs=0.03)
    assert spectral_fraction(x, (0.0, np.pi)) == pytest.approx(1.0, abs=1e-12)
    n = np.arange(1000)
    assert spectral_fraction(np.cos(np.pi * n), (0.0, np.pi / 5)) < 1e-20  # period 2: line at pi
    assert spectral_fraction(np.cos(np.pi * n), (0.0, np.pi)) == pytest.approx(1.0)
    assert spectral_fraction(np.cos(2 * np.pi * 10 * n / 1000), (0.0, 0.1)) == pytest.approx(1.0)
    assert np.isnan(spectral_fraction(np.ones(100), (0.0, 1.0)))
    with pytest.raises(CaseError, match="band"):
        spectral_fraction(x, (1.0, 0.5))


# --------------------------------------------------------------------------- several observables
def _mixture(n, seed):
    """A regular part with ~650 times the variance of a chaotic one, rotated into every column."""
    g = np.random.default_rng(seed)
    j = np.arange(n)
    regular = 10 * np.cos(2 * np.pi * j / 5 + g.uniform(0, 6)) + 8 * np.cos(np.sqrt(2) * j + g.uniform(0, 6))
    chaos = _logistic(4.0, n, g.uniform(0.1, 0.9))
    chaos -= chaos.mean()
    th = g.uniform(0.3, 1.2)
    x = np.c_[np.cos(th) * regular - np.sin(th) * chaos, np.sin(th) * regular + np.cos(th) * chaos,
              3 * np.sin(2 * np.pi * j / 7)]
    return x + [280.0, -5.0, 1.0], regular, chaos


def test_per_observable_k_and_the_maximum():
    chaos = _logistic(4.0, 1000, 0.2)
    j = np.arange(1000)
    x = np.c_[100 * np.cos(2 * np.pi * j / 3), chaos, np.full(1000, 7.0)]
    res = zero_one_test_multi(x, names=("regular", "chaotic", "locked"))
    k = res.K_per_observable
    assert abs(k[0]) < 0.1 and k[1] > 0.98 and k[2] == 0.0
    assert [r.status for r in res.observables] == ["ok", "ok", "constant_signal"]
    assert res.K == k[1] and res.deciding == "chaotic" and res.used == (0, 1) and res.rule == "max"
    assert res.status == "ok" and res.usable
    # each column is the single-observable test with the same draws
    assert k[1] == zero_one_test(chaos).K
    d = res.to_dict()
    assert d["deciding"] == "chaotic" and [o["name"] for o in d["observables"]] == ["regular", "chaotic", "locked"]


@pytest.mark.parametrize("seed", range(4))
def test_regular_component_dominating_the_variance_does_not_hide_chaos(seed):
    """Measured over 20 seeds, N = 500..2000: first principal component of the raw data K <= -0.006,
    the raw columns' maximum K 0.00..0.43, the principal observables' combined K >= 0.9966."""
    x, regular, chaos = _mixture(1000, seed)
    assert np.var(regular) > 500 * np.var(chaos)
    centred = x - x.mean(axis=0)
    first_pc = centred @ np.linalg.svd(centred, full_matrices=False)[2][0]
    assert zero_one_test(first_pc).K < 0.1  # the old classifier's observable: chaos hidden
    pcs = principal_observables(x)
    assert pcs.shape == (1000, 3)
    np.testing.assert_allclose(pcs.std(axis=0), 1.0, rtol=1e-12)
    res = zero_one_test_multi(pcs)
    assert res.K > 0.98 and res.status == "ok"
    assert res.deciding == "observable 2"  # the smallest component carries the chaos
    assert abs(res.K_per_observable[0]) < 0.1


def test_regular_data_give_small_k_on_every_principal_observable():
    j = np.arange(1500)
    t, b = 2 * np.pi * j, 2 * np.pi * np.sqrt(2.0) * j / 7.0
    torus = np.c_[np.cos(b) * (1 + 0.4 * np.cos(0.3 * t + b)), np.sin(b) * (1 + 0.4 * np.cos(b)),
                  0.4 * np.sin(b)]
    res = zero_one_test_multi(principal_observables(torus))
    assert res.status == "ok" and np.all(np.abs(res.K_per_observable) < 0.1)


def test_principal_observables_leave_out_noise_components():
    rng = np.random.default_rng(11)
    j = np.arange(600)
    signal = np.c_[np.cos(j), np.sin(np.sqrt(3) * j)]
    x = np.c_[signal, 1e-9 * rng.normal(size=600)]  # integration-noise-sized third coordinate
    pcs = principal_observables(x)
    assert pcs.shape == (600, 2)
    assert zero_one_test_multi(pcs).K < 0.1
    assert zero_one_test(x[:, 2]).K > 0.9  # the noise alone would have said "chaotic"
    assert principal_observables(x, max_components=1).shape == (600, 1)
    assert principal_observables(np.ones((50, 3))).shape == (50, 1)
    with pytest.raises(CaseError, match="relative_floor"):
        principal_observables(x, relative_floor=0.0)


def test_all_constant_and_all_oversampled_columns():
    res = zero_one_test_multi(np.ones((100, 2)))
    assert res.status == "constant_signal" and res.K == 0.0 and res.deciding is None
    fine = _lorenz_x(0.02, 1000)[:500]
    res = zero_one_test_multi(np.c_[fine, np.ones(fine.size)])
    assert res.status == "oversampled" and not res.usable and res.used == (0,)
    with pytest.raises(CaseError, match=r"samples\[:, 0\] \(observable 0\): looks oversampled"):
        zero_one_test_multi(np.c_[fine, np.ones(fine.size)], strict=True)


# --------------------------------------------------------------------------- mechanics
def test_matches_direct_evaluation_of_definitions():
    x = 3.0 + _logistic(3.9, 600)
    res = zero_one_test(x, n_c=7, regularisation=0.0)
    for c, kc in zip(res.c_values, res.K_c):
        assert kc == pytest.approx(_reference_k_c(x, c, res.n_cut), abs=1e-10)
    assert res.K == pytest.approx(np.median(res.K_c), abs=0)


def test_reproducible_with_seed():
    x = _logistic(3.8, 1000)
    a, b = zero_one_test(x), zero_one_test(x)
    assert a.K == b.K and np.array_equal(a.K_c, b.K_c)
    c = zero_one_test(x, seed=12345)
    assert not np.array_equal(a.c_values, c.c_values)
    assert abs(a.K - c.K) < 0.05  # a property of the dynamics, not of the draw
    assert all(C_RANGE[0] < v < C_RANGE[1] for v in a.c_values)
    assert a.to_dict()["K"] == a.K


def test_constant_signal_is_regular_and_bad_input_rejected():
    res = zero_one_test(np.full(200, 3.0))
    assert res.K == 0.0 and res.status == "constant_signal"
    with pytest.raises(CaseError, match="observable"):
        zero_one_test(np.ones(5))
    with pytest.raises(CaseError, match="observable"):
        zero_one_test(np.r_[np.ones(50), np.nan])
    with pytest.raises(CaseError, match="low_frequency_max"):
        zero_one_test(np.arange(50.0), low_frequency_max=0.0)
    with pytest.raises(CaseError, match="names"):
        zero_one_test_multi(np.ones((50, 2)), names=("a",))
    with pytest.raises(CaseError, match="samples"):
        zero_one_test_multi(np.ones((10, 2)))
