"""Regime classification on systems whose regime is known."""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gearbif.analysis import (
    RegimeEvidence,
    RegimeThresholds,
    amplitude_spectrum,
    classify_regime,
    spectral_peaks,
    transient_drift,
    zero_one_test,
)
from gearbif.model.case import CaseError

T_DUFFING = 2 * np.pi


def _duffing_strobe(gamma, n_periods, n_transient=100, chunk=10):
    """x'' + 0.25 x' - x + x^3 = gamma cos t: stroboscopic samples and lambda_1 [1/s].

    The tangent vector of the variational equation is renormalised every
    ``chunk`` periods; the error is the standard error of the chunk estimates.
    """

    def rhs(t, s):
        x, v, dx, dv = s
        return [v, -0.25 * v + x - x**3 + gamma * np.cos(t), dv, -0.25 * dv + (1 - 3 * x * x) * dx]

    s = np.array([1.0, 0.0, 1.0, 0.0])
    samples, logs = [], []
    for start in range(0, n_transient + n_periods, chunk):
        t_eval = (start + np.arange(1, chunk + 1)) * T_DUFFING
        sol = solve_ivp(rhs, (start * T_DUFFING, t_eval[-1]), s, method="DOP853", rtol=1e-9, atol=1e-10,
                        t_eval=t_eval)
        s = sol.y[:, -1].copy()
        growth = np.hypot(s[2], s[3])
        s[2:] /= growth
        if start >= n_transient:
            samples.append(sol.y[:2].T)
            logs.append(np.log(growth) / (chunk * T_DUFFING))
    logs = np.array(logs)
    return np.concatenate(samples), float(logs.mean()), float(logs.std(ddof=1) / np.sqrt(logs.size))


@pytest.fixture(scope="module")
def duffing_periodic():
    return _duffing_strobe(0.2, n_periods=300)


@pytest.fixture(scope="module")
def duffing_chaotic():
    return _duffing_strobe(0.4, n_periods=500)


def _henon(n, n_transient=1000):
    x, y = 0.1, 0.1
    out = np.empty((n, 2))
    for i in range(n_transient + n):
        x, y = 1.0 - 1.4 * x * x + y, 0.3 * x
        if i >= n_transient:
            out[i - n_transient] = (x, y)
    return out


def _torus_strobe(n, ratio=np.sqrt(2.0)):
    t = 2 * np.pi * np.arange(n)
    b = ratio * t
    return np.c_[np.cos(t) * (1 + 0.4 * np.cos(b)), np.sin(t) * (1 + 0.4 * np.cos(b)), 0.4 * np.sin(b)]


def test_duffing_weak_forcing_is_periodic(duffing_periodic):
    x, lam, err = duffing_periodic
    # a stable period-1 orbit with complex Floquet multipliers: both exponents -delta/2
    assert lam == pytest.approx(-0.125, abs=max(3 * err, 1e-3))
    res = classify_regime(RegimeEvidence(x, lyapunov_exponent=lam, lyapunov_error=err, time_unit=T_DUFFING))
    assert (res.regime, res.period) == ("periodic", 1)
    assert res.confidence > 0.9
    assert res.evidence["lyapunov_sign"] == "negative"


def test_duffing_strong_forcing_is_chaotic(duffing_chaotic):
    x, lam, err = duffing_chaotic
    assert lam * T_DUFFING > 0.5 and lam > 5 * err  # clearly positive, ~0.97 per period
    assert zero_one_test(x[:, 0]).K > 0.9
    res = classify_regime(RegimeEvidence(x, lyapunov_exponent=lam, lyapunov_error=err, time_unit=T_DUFFING))
    assert res.regime == "chaotic" and res.period is None
    assert res.confidence > 0.9
    # without the Lyapunov exponent: K and the cloud-like section decide (rule 5)
    res2 = classify_regime(RegimeEvidence(x))
    assert res2.regime == "chaotic"
    assert res2.evidence["section_geometry"] == "cloud"
    assert any("rule 5" in r for r in res2.rules)


def test_henon_given_k_is_chaotic():
    x = _henon(2000)
    k = zero_one_test(x[:, 0]).K
    res = classify_regime(RegimeEvidence(x, zero_one_k=k))
    assert res.regime == "chaotic"
    assert res.evidence["zero_one_source"] == "given"
    assert res.evidence["section"]["dimension"] == pytest.approx(1.22, abs=0.1)
    # with its Lyapunov exponent ln-growth 0.419 per iteration (T = 1)
    res2 = classify_regime(RegimeEvidence(x, zero_one_k=k, lyapunov_exponent=0.419, lyapunov_error=0.005,
                                          time_unit=1.0))
    assert res2.regime == "chaotic" and res2.confidence > res.confidence


def test_two_frequency_torus_is_quasiperiodic():
    x = _torus_strobe(1500)
    res = classify_regime(RegimeEvidence(x))
    assert res.regime == "quasiperiodic" and res.period is None
    assert res.evidence["section"]["dimension"] == pytest.approx(1.0, abs=0.05)
    assert res.evidence["zero_one_K"] < 0.1
    # a zero Lyapunov exponent and incommensurate lines raise the confidence
    fs, n = 16.0, 2**14
    t = np.arange(n) / fs
    sig = np.cos(2 * np.pi * t) + 0.5 * np.cos(2 * np.pi * np.sqrt(2.0) * t)
    spec = amplitude_spectrum(sig, fs)
    peaks = spectral_peaks(spec.frequencies, spec.amplitudes, rel_threshold=0.1)
    full = classify_regime(RegimeEvidence(x, lyapunov_exponent=1e-4, lyapunov_error=1e-3, time_unit=1.0,
                                          peak_frequencies=peaks, base_frequency=1.0),
                           RegimeThresholds(peak_tol=1e-4))
    assert full.regime == "quasiperiodic"
    assert full.evidence["spectrum_category"] == "incommensurate"
    assert full.confidence > res.confidence


def test_quasiperiodic_circle_map_is_quasiperiodic():
    th, out = 0.1, []
    for i in range(2500):
        th = (th + (np.sqrt(5) - 1) / 2 - 0.5 / (2 * np.pi) * np.sin(2 * np.pi * th)) % 1.0
        if i >= 500:
            out.append(th)
    a = 2 * np.pi * np.array(out)
    res = classify_regime(RegimeEvidence(np.c_[np.cos(a), np.sin(a) * (1 + 0.2 * np.cos(a))]))
    assert res.regime == "quasiperiodic"


@pytest.mark.parametrize("k", [2, 3])
def test_noisy_period_k_sequence_is_periodic(k):
    rng = np.random.default_rng(k)
    base = rng.normal(size=(k, 4))
    x = np.tile(base, (400 // k + 1, 1))[:400] + 1e-9 * rng.normal(size=(400, 4))
    res = classify_regime(RegimeEvidence(x))
    assert (res.regime, res.period) == ("periodic", k)
    assert 0.5 < res.confidence <= 1.0


def test_long_period_beyond_k_max_found_from_clusters():
    rng = np.random.default_rng(5)
    base = rng.normal(size=(20, 2))
    x = np.tile(base, (25, 1))
    res = classify_regime(RegimeEvidence(x), RegimeThresholds(k_max=8))
    assert (res.regime, res.period) == ("periodic", 20)


def test_repeating_samples_with_positive_lyapunov_exponent_are_not_settled():
    x = np.tile([[1.0, 0.0], [-1.0, 0.5]], (100, 1))
    res = classify_regime(RegimeEvidence(x, lyapunov_exponent=0.3, lyapunov_error=0.01, time_unit=1.0))
    assert res.regime == "not_settled" and res.period is None
    assert res.evidence["period"]["period"] == 2
    assert res.confidence == 0.0  # every piece of evidence speaks against "not settled"


def test_decaying_transient_is_not_settled():
    n = np.arange(400)
    r = np.exp(-0.01 * n)
    x = np.c_[r * np.cos(0.9 * n), r * np.sin(0.9 * n)]
    assert transient_drift(x) > 0.5
    res = classify_regime(RegimeEvidence(x))
    assert res.regime == "not_settled" and res.period is None
    assert any("drift" in r for r in res.rules)


def test_attracting_without_short_period_is_not_settled():
    x = _torus_strobe(600)
    res = classify_regime(RegimeEvidence(x, lyapunov_exponent=-0.5, lyapunov_error=0.01, time_unit=1.0))
    assert res.regime == "not_settled"
    assert any("rule 6" in r for r in res.rules)


def test_deterministic_and_json_serialisable(duffing_chaotic):
    x, lam, err = duffing_chaotic
    ev = RegimeEvidence(x, lyapunov_exponent=lam, lyapunov_error=err, time_unit=T_DUFFING)
    a, b = classify_regime(ev).to_dict(), classify_regime(ev).to_dict()
    assert json.dumps(a, sort_keys=True, allow_nan=False) == json.dumps(b, sort_keys=True, allow_nan=False)
    assert a["evidence"]["lyapunov_per_period"] == pytest.approx(lam * T_DUFFING)


def test_bad_evidence_rejected():
    x = np.random.default_rng(0).normal(size=(100, 2))
    with pytest.raises(CaseError, match="time_unit"):
        RegimeEvidence(x, lyapunov_exponent=0.1)
    with pytest.raises(CaseError, match="samples"):
        RegimeEvidence(np.full((10, 2), np.nan))
    with pytest.raises(CaseError, match="lyapunov_error"):
        RegimeEvidence(x, lyapunov_exponent=0.1, lyapunov_error=-1.0, time_unit=1.0)


def _logistic(n, x0=0.3, n_transient=500):
    x, out = x0, np.empty(n)
    for i in range(n_transient + n):
        x = 4.0 * x * (1.0 - x)
        if i >= n_transient:
            out[i - n_transient] = x
    return out


def test_chaos_in_a_small_component_is_not_hidden_by_a_dominant_regular_one():
    """The 0-1 test runs on every principal observable above the noise, combined by the maximum."""
    j = np.arange(1200)
    regular = 10 * np.cos(2 * np.pi * j / 5) + 8 * np.cos(np.sqrt(2.0) * j)
    chaos = _logistic(1200) - 0.5
    th = 0.7
    x = np.c_[np.cos(th) * regular - np.sin(th) * chaos, np.sin(th) * regular + np.cos(th) * chaos]
    res = classify_regime(RegimeEvidence(x))
    z01 = res.evidence["zero_one"]
    ks = [o["K"] for o in z01["observables"]]
    assert len(ks) == 2 and abs(ks[0]) < 0.1 and ks[1] > 0.98  # the first component is regular
    assert res.evidence["zero_one_K"] == max(ks) and z01["deciding"] == "observable 1"
    assert res.evidence["zero_one_category"] == "chaotic"
    assert res.regime == "chaotic" and any("rule 5" in r for r in res.rules)


def test_oversampled_samples_do_not_vote_with_the_0_1_test():
    # a slowly turning chaotic-looking record: 20 samples per revolution of a noisy phase
    rng = np.random.default_rng(4)
    phase = np.cumsum(2 * np.pi / 20 * (1 + 0.3 * rng.standard_normal(600)))
    x = np.c_[np.cos(phase), np.sin(phase)]
    res = classify_regime(RegimeEvidence(x))
    assert res.evidence["zero_one"]["status"] == "oversampled"
    assert res.evidence["zero_one_category"] == "unusable"
    assert all(v["piece"] != "zero_one" for v in res.evidence["votes"])
    assert any("not used" in r and "oversampled" in r for r in res.rules)
