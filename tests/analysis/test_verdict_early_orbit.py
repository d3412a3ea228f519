"""The transient cut short by a proven stable orbit (step 1 of the verdict pipeline).

A trajectory that already repeats with a period k to ``on_orbit`` of its scale
after a block of the transient is shot for k alone; a stable orbit it is seen to
approach is the verdict, and the rest of the transient is not integrated. The
verdict must be the one the whole transient gives: the same orbit (Newton's
fixed point, its multipliers), found from the same attractor. Samples that do
not repeat (chaos) get the verdict without the attempt, to the last bit.

Known mathematics used: the Duffing oscillator x'' + delta x' - x + x^3 =
gamma cos t has at gamma = 0.2 a stable period-1 orbit whose multipliers form
a complex pair of modulus exp(-delta pi) (Liouville), and at gamma = 0.4 a
chaotic attractor.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gearbif.analysis.verdict import (VerdictOptions, _periods_to_settle, _settled_period,
                                      classify_forced_system)
from gearbif.model.case import CaseError

from test_verdict_systems import duffing_jvp, duffing_rhs


class _Scale:
    def scale(self, x):
        return 1.0


def _approach(period: int, distance: float, n: int = 50, mu: float = 0.9, seed: int = 2):
    """x_i = p_(i mod k) + mu^(i - n + 1) d b, |b| = 1: the last sample ``distance`` off."""
    rng = np.random.default_rng(seed)
    points = rng.standard_normal((period, 4))
    b = rng.standard_normal(4)
    b /= np.linalg.norm(b)
    i = np.arange(n)
    return points[i % period] + (distance * mu ** (i - n + 1))[:, None] * b[None, :]


@pytest.mark.parametrize("period", [1, 2, 3, 5])
def test_samples_repeating_to_on_orbit_give_their_smallest_period(period):
    opts = VerdictOptions()
    assert _settled_period(_approach(period, 1e-6), _Scale(), opts) == [period]


def test_samples_still_on_their_way_or_chaotic_give_no_period():
    opts = VerdictOptions()
    # the last ten returns |x_(i+1) - x_i| = (1 - mu) mu^(i-n+1) d must all be within on_orbit:
    # the oldest is 0.1 * 0.9^-9 * d (2.6e-3 for d = 1e-2, 5.2e-4 for d = 2e-3)
    assert _settled_period(_approach(1, 1e-2), _Scale(), opts) == []
    assert _settled_period(_approach(1, 2e-3), _Scale(), opts) == [1]
    x = np.random.default_rng(4).standard_normal((50, 4))
    assert _settled_period(x, _Scale(), opts) == []


def test_the_periods_to_settle_are_extrapolated_from_the_decay_of_the_returns():
    opts = VerdictOptions()
    # returns after k: |x_(i+k) - x_i| = (1 - mu^k) mu^(i-n+1) d; the largest of the last ten,
    # (1 - mu^k) mu^-(k+9) d, reaches on_orbit = 1e-3 after log(1e-3 / that) / log(mu) periods
    d, mu = 1.0, 0.9
    for period in (1, 2, 3):
        expected = np.log(1e-3 / ((1 - mu ** period) * mu ** -(period + 9) * d)) / np.log(mu)
        got = _periods_to_settle(_approach(period, d, mu=mu), _Scale(), opts)
        assert got == pytest.approx(expected, rel=0.05)
    assert _periods_to_settle(_approach(1, 1e-6), _Scale(), opts) == 0.0
    # random samples: no decay, or a chance one far too slow for the attempt's 150 periods
    for seed in range(6):
        x = np.random.default_rng(seed).standard_normal((50, 4))
        assert _periods_to_settle(x, _Scale(), opts) > 150


def test_early_orbit_periods_is_validated():
    with pytest.raises(CaseError, match="verdict.early_orbit_periods"):
        VerdictOptions(early_orbit_periods=-1)


DUFFING_P1 = np.array([0.25, 0.2])
T = 2 * np.pi


def _verdict(params, y0, **changes):
    return classify_forced_system(duffing_rhs, duffing_jvp, params, T, np.asarray(y0, float),
                                  options=replace(VerdictOptions(), **changes))


def test_a_settled_start_is_decided_after_one_block_with_the_orbit_of_the_whole_transient():
    whole = _verdict(DUFFING_P1, [1.0, 0.0], early_orbit_periods=0)
    assert (whole.regime, whole.period, whole.rule) == ("periodic", 1, "P")
    assert whole.budget["transient_periods"] == VerdictOptions().transient_periods
    # a chained start: near the attractor, as a sweep's next point starts
    start = whole.final_state + 1e-3
    early = _verdict(DUFFING_P1, start)
    assert (early.regime, early.period, early.rule) == ("periodic", 1, "P"), early.reasons
    block = VerdictOptions().early_orbit_periods
    assert early.budget["transient_periods"] == block
    assert early.budget["periods"] < whole.budget["periods"] - 100
    # the same orbit: Newton's fixed point and the Liouville modulus of its complex pair
    assert np.linalg.norm(early.final_state - whole.final_state) < 1e-8
    mu = np.abs(np.array(early.orbit.multipliers))
    assert mu == pytest.approx(np.exp(-0.25 * np.pi), rel=1e-6)
    assert early.orbit.distance_after <= VerdictOptions().on_orbit
    # and without the early attempt, the same start takes the whole transient
    late = _verdict(DUFFING_P1, start, early_orbit_periods=0)
    assert late.budget["transient_periods"] == VerdictOptions().transient_periods
    assert np.linalg.norm(late.final_state - early.final_state) < 1e-8


def test_chaotic_samples_get_exactly_the_verdict_without_the_attempt():
    """Nothing proven: the trajectory goes back to its start and the whole transient is
    integrated at once, so the verdict is the one of early_orbit_periods = 0 to the last bit
    (what a chaotic transient makes of the trajectory hangs on those bits); only the cost
    of the lost attempt, one block, differs."""
    v = _verdict(np.array([0.25, 0.4]), [1.0, 0.0])
    assert (v.regime, v.rule) == ("chaotic", "C"), v.reasons
    assert v.budget["transient_periods"] == VerdictOptions().transient_periods
    w = _verdict(np.array([0.25, 0.4]), [1.0, 0.0], early_orbit_periods=0)
    strip = lambda d: {k: x for k, x in d.items() if k != "budget"}      # noqa: E731
    assert strip(v.to_dict()) == strip(w.to_dict())
    assert np.array_equal(v.final_state, w.final_state)
    # the samples' returns do not decay: the attempt stops after its first block
    assert v.budget["periods"] == w.budget["periods"] + VerdictOptions().early_orbit_periods


def test_a_transient_no_longer_than_one_block_has_no_early_attempt():
    v = _verdict(DUFFING_P1, [1.0, 0.0], transient_periods=50, early_orbit_periods=50)
    assert v.budget["transient_periods"] == 50
    assert (v.regime, v.period) == ("periodic", 1)
    # no attempt, so no lost block either: the same verdict and cost as without one
    w = _verdict(DUFFING_P1, [1.0, 0.0], transient_periods=50, early_orbit_periods=0)
    strip = lambda d: {k: x for k, x in d.items() if k != "budget"}      # noqa: E731
    assert strip(v.to_dict()) == strip(w.to_dict())
    assert v.budget["periods"] == w.budget["periods"]
