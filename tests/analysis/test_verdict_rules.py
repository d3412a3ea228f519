"""The decision table of the regime verdict, row by row, on constructed evidence."""

from __future__ import annotations

import pytest

from gearbif.analysis.verdict_rules import (LyapunovEvidence, OrbitEvidence, SectionEvidence,
                                            VerdictThresholds, decide, lyapunov_category)
from gearbif.model.case import CaseError

T = 1.0 / 5000.0          # a forcing period [s]
TH = VerdictThresholds()


def lyap(per_period, error_per_period, periods=1000):
    return LyapunovEvidence(per_period / T, error_per_period / T, periods, T)


def section(geometry, period=None, dimension=None, drift=0.0, k=None, stable=True, inc=None):
    return SectionEvidence(500, geometry, period, dimension, 0.9 if dimension else None, drift, k,
                           inc, stable)


def orbit(stable=True, mu=0.95, d0=1e-3, d1=1e-4, expected=0.5, period=1):
    return OrbitEvidence(period, True, stable, mu, (mu,), d0, d1, 10, expected)


def test_lyapunov_categories_at_their_boundaries():
    n = TH.n_sigma
    assert lyapunov_category(lyap(0.015, 0.004), TH) == "positive"          # 3.75 sigma
    assert lyapunov_category(lyap(0.015, 0.015 / n * 1.01), TH) == "unresolved"
    assert lyapunov_category(lyap(-0.05, 0.01), TH) == "negative"
    assert lyapunov_category(lyap(0.0005, 0.0008), TH) == "zero"           # 0.0005 + 0.0024 < 0.003
    assert lyapunov_category(lyap(0.0005, 0.0009), TH) == "unresolved"     # 0.0032 > 0.003
    # inside the zero band, a positive exponent beyond its error is still not chaos
    assert lyapunov_category(lyap(0.002, 0.0001), TH) == "zero"
    assert lyapunov_category(None, TH) == "unknown"


def test_a_proven_orbit_decides_periodic_whatever_the_samples_say():
    # the samples are those of the approach to the orbit: they do not count against the proof
    d = decide(orbit(), lyap(-0.05, 0.01), section("cloud", dimension=1.7, k=0.95))
    assert (d.regime, d.period, d.rule, d.confidence) == ("periodic", 1, "P", 1.0)
    # a resolved positive exponent is reported as a contradiction and lowers the confidence
    d = decide(orbit(), lyap(0.05, 0.01), section("cloud", dimension=1.7))
    assert d.regime == "periodic" and any("positive" in c for c in d.contradictions)
    assert d.confidence == pytest.approx(TH.contradiction_factor)


def test_an_orbit_the_trajectory_does_not_approach_proves_nothing():
    o = orbit(d0=1e-3, d1=1e-3, expected=0.1)       # expected to shrink by 10, did not move
    assert not o.approached
    d = decide(o, lyap(0.02, 0.003), section("cloud", dimension=1.8))
    assert d.regime == "chaotic" and d.rule == "C"
    # a slowly attracting orbit: shrank by the square root of the predicted factor
    assert orbit(d0=1e-3, d1=0.87e-3, expected=0.78).approached      # sqrt(0.78) = 0.883
    assert not orbit(d0=1e-3, d1=0.9e-3, expected=0.78).approached
    assert not orbit(stable=False, mu=1.04).proves_periodic(TH)
    assert not orbit(mu=1.0 - TH.mu_margin / 2).proves_periodic(TH)


def test_positive_exponent_gives_chaotic_with_confidence_from_its_margin():
    weak = decide(None, lyap(0.015, 0.0049), section("cloud", dimension=1.9))
    strong = decide(None, lyap(0.06, 0.005), section("cloud", dimension=1.9))
    assert weak.regime == strong.regime == "chaotic"
    assert 0.5 <= weak.confidence < strong.confidence == 1.0
    contra = decide(None, lyap(0.06, 0.005), section("curve", dimension=1.0, k=0.05))
    assert len(contra.contradictions) == 2 and contra.confidence < strong.confidence


def test_positive_exponent_on_repeating_samples_is_not_settled():
    d = decide(None, lyap(0.02, 0.002), section("points", period=1))
    assert (d.regime, d.rule) == ("not_settled", "S")
    assert "leaving" in d.reasons[-1]


def test_zero_exponent_and_a_closed_curve_is_quasiperiodic():
    d = decide(None, lyap(1e-5, 2e-4), section("curve", dimension=1.02, k=0.02, inc=True))
    assert (d.regime, d.rule) == ("quasiperiodic", "Q") and d.confidence > 0.9
    cloud = decide(None, lyap(1e-5, 2e-4), section("cloud", dimension=1.6))
    assert cloud.regime == "undetermined" and "not a closed curve" in cloud.reasons[-1]


def test_unresolved_sign_at_the_end_of_the_budget_is_undetermined_with_the_numbers():
    ev = LyapunovEvidence(30.0, 52.0, 200, T)
    d = decide(None, ev, section("cloud", dimension=1.88, k=0.475))
    assert d.regime == "undetermined" and d.rule == "U" and not d.pending
    assert "lambda_1 = 30 +- 52 1/s" in d.reasons[-1] and "over 200 periods" in d.reasons[-1]
    assert "sign not resolved" in d.reasons[-1]
    assert decide(None, ev, section("cloud", dimension=1.88), final=False).pending


def test_drifting_samples_are_not_settled_and_negative_repeating_ones_periodic_without_proof():
    d = decide(None, lyap(-0.01, 0.001), section("cloud", dimension=1.3, drift=0.6))
    assert (d.regime, d.rule) == ("not_settled", "D")
    n = decide(None, lyap(-0.01, 0.001), section("points", period=3))
    assert (n.regime, n.period, n.rule, n.confidence) == ("periodic", 3, "N", 0.5)
    attracting = decide(None, lyap(-0.01, 0.001), section("cloud", dimension=1.1))
    assert attracting.regime == "undetermined" and "longer period" in attracting.reasons[-1]


def test_unstable_orbits_met_on_the_way_are_reported():
    u = OrbitEvidence(1, True, False, 1.038, (1.038,), 1e-9, symmetric=True)
    d = decide(None, lyap(0.02, 0.003), section("cloud", dimension=1.9), unstable_orbits=(u,))
    assert d.regime == "chaotic"
    assert "unstable period-1 orbit (max |mu| = 1.038, symmetric)" in d.reasons[0]


def test_statistics_still_changing_keep_the_decision_pending_until_the_budget_ends():
    sec = section("cloud", dimension=1.9, stable=False)
    assert decide(None, lyap(0.02, 0.003), sec, final=False).pending
    assert decide(None, lyap(0.02, 0.003), sec, final=True).regime == "chaotic"


def test_thresholds_are_validated():
    with pytest.raises(CaseError, match="thresholds.n_sigma"):
        VerdictThresholds(n_sigma=0.0)
    with pytest.raises(CaseError, match="zero_one"):
        VerdictThresholds(zero_one_regular=0.9)
