"""Which periods the verdict shoots for: the periods the stroboscopic samples return after.

Synthetic samples with a known structure (``gearbif.analysis.verdict._candidates``):
a trajectory converging to a period-k orbit returns near itself after k periods and
after every multiple of k; chaotic samples return after none; a near-return at one lag
that is not repeated at its multiples (a circle rotation close to 1/11) is no period.
"""

from __future__ import annotations

import numpy as np
import pytest

from gearbif.analysis.verdict import VerdictOptions, _candidates


class _Scale:
    """The one thing _candidates asks of the dynamics: a length of reference."""

    def scale(self, x):
        return 1.0


def _converging(period: int, n: int = 50, mu: float = 0.97, dim: int = 6, seed: int = 1):
    """x_i = p_(i mod k) + mu^i b: a trajectory approaching a period-k orbit."""
    rng = np.random.default_rng(seed)
    points = rng.standard_normal((period, dim))
    b = 0.05 * rng.standard_normal(dim)
    i = np.arange(n)
    return points[i % period] + (mu ** i)[:, None] * b[None, :]


@pytest.mark.parametrize("period, expected", [(1, [1]), (2, [2, 1]), (3, [3, 1]), (5, [5, 1])])
def test_a_converging_period_k_trajectory_gives_k_then_one(period, expected):
    assert _candidates(_converging(period), _Scale(), VerdictOptions()) == expected


def test_chaotic_like_samples_give_period_one_only():
    x = np.random.default_rng(3).standard_normal((50, 6))
    assert _candidates(x, _Scale(), VerdictOptions()) == [1]


def test_a_near_return_that_its_multiples_do_not_repeat_is_no_period():
    # rotation by 2 pi (1/11 + 0.025/11): after 11 steps 0.16 of the radius away (below 0.2 of
    # the spread), after 22 steps 0.31 (above): an accidental near-return, not a period
    w = (1 + 0.025) / 11
    i = np.arange(50)
    x = np.stack([np.cos(2 * np.pi * w * i), np.sin(2 * np.pi * w * i)], axis=1)
    d = lambda k: np.median(np.linalg.norm(x[k:] - x[:-k], axis=1))   # noqa: E731
    assert d(11) < 0.2 < d(22)
    assert _candidates(x, _Scale(), VerdictOptions()) == [1]


def test_the_number_of_candidates_is_bounded_and_period_one_stays():
    x = _converging(2)
    assert _candidates(x, _Scale(), VerdictOptions(max_candidates=1)) == [1]
    assert _candidates(x, _Scale(), VerdictOptions(max_candidates=0)) == []
