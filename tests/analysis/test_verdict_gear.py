"""Verdicts on the paper's full model: what is true of each regime, on any machine.

No trajectory is pinned: a periodic point is periodic by a converged, stable
shooting orbit; a chaotic point has lambda_1 positive beyond three standard
errors; the imbalance of a symmetry-broken response is of the order of the
nominal mesh force, far above solver noise (1e-14 of it on a symmetric one).
"""

from __future__ import annotations

import pytest

from gearbif import build_model, load_case
from gearbif.analysis.verdict import (SYMMETRY_BROKEN, SYMMETRY_SYMMETRIC, VerdictOptions,
                                      classify_operating_point)


@pytest.fixture(scope="module")
def full():
    return build_model(load_case("masoumi2015-translational"))


def test_periodic_point_with_contact_loss_is_periodic_by_proof_in_few_periods(full):
    v = classify_operating_point(full, 5300.0)
    assert (v.regime, v.period, v.rule) == ("periodic", 1, "P"), v.reasons
    assert v.orbit.stable and v.orbit.max_multiplier < 1 - 1e-3
    assert v.symmetry == "symmetric" and v.measures["imbalance_relative"] < 1e-9
    # contact loss every mesh cycle, located
    assert v.measures["events_per_period"] > 0
    # the old fixed budget integrated 950 + 50 periods and 200 more with a tangent vector
    assert v.budget["periods"] < 950


@pytest.mark.slow
def test_chaotic_point_with_a_lyapunov_time_of_fifty_periods_is_chaotic_and_unbalanced(full):
    """4975 Hz: lambda_1 T ~ 0.015, resolved within the default budget."""
    v = classify_operating_point(full, 4975.0)
    assert (v.regime, v.rule) == ("chaotic", "C"), v.reasons
    lam = v.lyapunov
    assert lam.exponent - 3 * lam.error > 0 and 0.005 < lam.per_period < 0.05
    assert v.symmetry == "symmetry broken"
    assert v.measures["imbalance_relative"] > 100 * SYMMETRY_BROKEN
    assert v.budget["evidence_periods"] <= VerdictOptions().max_periods


@pytest.mark.slow
def test_chaos_that_keeps_the_symmetry(full):
    """8200 Hz: chaotic (lambda_1 T ~ 0.07) and symmetric: the sun bearing carries nothing."""
    v = classify_operating_point(full, 8200.0)
    assert v.regime == "chaotic" and v.lyapunov.exponent - 3 * v.lyapunov.error > 0
    assert v.symmetry == "symmetric"
    assert v.measures["imbalance_relative"] < SYMMETRY_SYMMETRIC


def test_a_short_budget_on_a_chaotic_point_says_undetermined_with_the_numbers(full):
    opts = VerdictOptions(transient_periods=200, max_periods=150, shooting=False)
    v = classify_operating_point(full, 4975.0, options=opts)
    assert v.regime in ("undetermined", "not_settled"), v.reasons
    assert v.reasons and ("not resolved" in v.reasons[-1] or "too few periods" in v.reasons[-1]
                          or "drift" in v.reasons[-1] or "leaving" in v.reasons[-1])
    assert v.confidence == 0.0
