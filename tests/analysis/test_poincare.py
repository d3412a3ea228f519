"""Poincaré sections: period detection, clustering, correlation dimension, events."""

import numpy as np
import pytest

from gearbif.analysis import (
    correlation_dimension,
    count_distinct_points,
    event_section,
    is_closed_curve,
    stroboscopic_period,
    transient_drift,
)
from gearbif.model.case import CaseError


def _henon(n, n_transient=1000):
    x, y = 0.1, 0.1
    out = np.empty((n, 2))
    for i in range(n_transient + n):
        x, y = 1.0 - 1.4 * x * x + y, 0.3 * x
        if i >= n_transient:
            out[i - n_transient] = (x, y)
    return out


def _circle_map_curve(n, omega=(np.sqrt(5) - 1) / 2, k=0.5, n_transient=500):
    """Quasiperiodic circle-map orbit drawn on a deformed closed curve in 3-D."""
    th = 0.1
    out = np.empty(n)
    for i in range(n_transient + n):
        th = (th + omega - k / (2 * np.pi) * np.sin(2 * np.pi * th)) % 1.0
        if i >= n_transient:
            out[i - n_transient] = th
    a = 2 * np.pi * out
    return np.c_[(1 + 0.3 * np.cos(a)) * np.cos(a), np.sin(a), 0.4 * np.sin(2 * a)]


def _periodic_sequence(k, n, noise, seed=0):
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(k, 3))
    return np.tile(base, (n // k + 1, 1))[:n] + noise * rng.normal(size=(n, 3))


@pytest.mark.parametrize("k", [1, 2, 3, 7])
def test_period_of_noisy_periodic_sequences(k):
    x = _periodic_sequence(k, 300, noise=1e-8, seed=k)
    res = stroboscopic_period(x)
    assert res.period == k
    assert res.residual <= res.tolerance
    assert count_distinct_points(x, 1e-5) == k
    assert res.to_dict()["period"] == k


def test_period_one_relies_on_absolute_floor():
    x = _periodic_sequence(1, 200, noise=1e-8)
    res = stroboscopic_period(x, atol=0.0)  # tolerance relative to the spread (~noise) only
    assert res.period is None
    assert stroboscopic_period(x, atol=1e-6).period == 1


def test_noise_above_tolerance_is_not_periodic():
    x = _periodic_sequence(2, 300, noise=1e-2)
    assert stroboscopic_period(x).period is None
    assert stroboscopic_period(x, rtol=0.5).period == 2


def test_period_beyond_k_max_not_reported():
    x = _periodic_sequence(5, 300, noise=0.0)
    assert stroboscopic_period(x, k_max=4).period is None
    assert stroboscopic_period(x, k_max=5).period == 5


def test_long_period_beyond_k_max_is_counted_as_clusters():
    """A period-20 sequence: no period <= 8, but 20 distinct points, and period 20 when allowed."""
    base = np.random.default_rng(5).normal(size=(20, 2))
    x = np.tile(base, (25, 1))
    assert stroboscopic_period(x, k_max=8).period is None
    assert count_distinct_points(x, 1e-6) == 20
    assert stroboscopic_period(x, k_max=20).period == 20


def test_transient_drift_of_a_decaying_spiral_and_of_stationary_samples():
    """delta ~ 1 for a decaying transient; -> 0 like 1/N for samples of a stationary orbit."""
    n = np.arange(400)
    r = np.exp(-0.01 * n)
    spiral = np.c_[r * np.cos(0.9 * n), r * np.sin(0.9 * n)]
    assert transient_drift(spiral) > 0.5
    # a rotation by an irrational angle: the halves' means and spreads agree to O(1/N)
    drifts = []
    for m in (400, 4000):
        a = 2 * np.pi * (np.sqrt(5) - 1) / 2 * np.arange(m)
        drifts.append(transient_drift(np.c_[np.cos(a), np.sin(a)]))
    assert drifts[0] < 0.02 and drifts[1] < drifts[0] / 5
    assert transient_drift(np.ones((10, 2))) == 0.0
    with pytest.raises(CaseError, match="samples"):
        transient_drift(np.ones((3, 2)))


def test_henon_correlation_dimension():
    res = correlation_dimension(_henon(3000))
    assert res.dimension == pytest.approx(1.22, abs=0.1)  # Grassberger-Procaccia: 1.21-1.26
    assert res.status == "ok"
    assert np.all(np.diff(res.correlation_sums) >= 0)
    assert res.n_points == 2500  # evenly spaced subsample of the 3000 points
    assert res.to_dict()["c_range"] == pytest.approx([0.008, 0.1])


def test_uniform_square_and_cube_dimensions():
    rng = np.random.default_rng(3)
    assert correlation_dimension(rng.uniform(size=(2000, 2))).dimension == pytest.approx(2.0, abs=0.15)
    assert correlation_dimension(rng.uniform(size=(2000, 3))).dimension == pytest.approx(3.0, abs=0.3)


def test_periodic_points_have_dimension_zero():
    res = correlation_dimension(_periodic_sequence(4, 400, noise=0.0))
    assert res.dimension == 0.0 and res.status == "repeating_points"


def test_quasiperiodic_circle_is_a_closed_curve():
    x = _circle_map_curve(2000)
    assert stroboscopic_period(x).period is None
    assert correlation_dimension(x).dimension == pytest.approx(1.0, abs=0.05)
    res = is_closed_curve(x)
    assert res.is_curve, res.reasons
    assert res.end_gap_ratio < 2.0


def test_two_frequency_torus_sampled_stroboscopically_is_a_closed_curve():
    # x(t) on a 2-torus with frequencies 1 and sqrt(2): sampling at t = 2 pi n leaves the
    # phase 2 pi sqrt(2) n of the second frequency, which fills an invariant circle.
    def state(t):
        a, b = t, np.sqrt(2.0) * t
        return np.c_[np.cos(a) * (1 + 0.4 * np.cos(b)), np.sin(a) * (1 + 0.4 * np.cos(b)), 0.4 * np.sin(b)]

    x = state(2 * np.pi * np.arange(1500))
    res = is_closed_curve(x)
    assert res.is_curve, res.reasons
    assert res.dimension == pytest.approx(1.0, abs=0.05)


def test_henon_arc_and_points_are_not_closed_curves():
    henon = is_closed_curve(_henon(2000))
    assert not henon.is_curve and henon.local_linearity > 0.2
    s = np.linspace(0.0, 3.0, 1000)
    arc = is_closed_curve(np.c_[np.cos(s), np.sin(s)])
    assert not arc.is_curve and arc.end_gap_ratio > 100
    assert abs(arc.dimension - 1.0) < 0.05 and arc.local_linearity < 0.01
    pts = is_closed_curve(_periodic_sequence(3, 300, noise=1e-9))
    assert not pts.is_curve and pts.distinct_fraction == pytest.approx(0.01)


def test_event_section_of_harmonic_motion():
    # y = (sin t, cos t): upward zero crossings of y0 at t = 2 pi k, where y1 = 1.
    t = np.linspace(0.0, 20 * np.pi + 0.1, 401)
    y = np.c_[np.sin(t), np.cos(t)]
    errors = {}
    for method in ("linear", "cubic"):
        sec = event_section(t, y, 0, 0.0, 1, method)
        exact = 2 * np.pi * np.arange(1, 11)
        assert sec.times.size == 10
        errors[method] = np.max(np.abs(sec.times - exact))
        assert np.all(sec.states[:, 0] == 0.0)
        assert np.max(np.abs(sec.states[:, 1] - 1.0)) < (1e-2 if method == "linear" else 1e-4)
    assert errors["cubic"] < 1e-5 < errors["linear"] < 1e-2
    down = event_section(t, y, 0, 0.0, -1)
    assert down.times == pytest.approx(np.pi + 2 * np.pi * np.arange(10), abs=1e-5)
    both = event_section(t, y, 0, 0.5, 0)
    assert both.times[:2] == pytest.approx([np.pi / 6, 5 * np.pi / 6], abs=1e-5)
    assert both.to_dict()["direction"] == 0


def test_event_section_cubic_converges_fourth_order():
    errs = []
    for n in (101, 201):
        t = np.linspace(0.0, 10.0, n)
        y = np.c_[np.sin(3 * t + 0.2), t]
        sec = event_section(t, y, 0, 0.0, 1)
        exact = (2 * np.pi * np.arange(1, 5) - 0.2) / 3
        assert sec.times.size == exact.size
        errs.append(np.max(np.abs(sec.times - exact)))
    assert errs[0] / errs[1] > 10  # ~16 for O(h^4)


def test_event_section_rejects_bad_input():
    t = np.linspace(0, 1, 10)
    with pytest.raises(CaseError, match="index"):
        event_section(t, np.zeros((10, 2)), 5)
    with pytest.raises(CaseError, match="increasing"):
        event_section(t[::-1], np.zeros((10, 2)), 0)
