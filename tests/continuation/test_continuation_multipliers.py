"""Multiplier events (period doubling, Neimark-Sacker, branch point) and user test functions."""

import math

import numpy as np
import pytest

from gearbif.continuation import (ContinuationOptions, ContinuationProblem, continuation,
                                  critical_multiplier, multiplier_counts)

OPTS = ContinuationOptions(ds=0.05, ds_max=0.15, newton_tol=1e-12)


def monotone(monitor, p_min, p_max, test_functions=None, test_names=()):
    """u^3 + u = p (one smooth branch, no fold) with a synthetic monitor."""
    return ContinuationProblem(residual=lambda u, p: np.array([u[0] ** 3 + u[0] - p]),
                               jacobian=lambda u, p: np.array([[3 * u[0] ** 2 + 1.0]]),
                               monitor=monitor, test_functions=test_functions,
                               test_names=test_names, p_min=p_min, p_max=p_max)


def test_multiplier_classification():
    mu = np.array([-1.5, 1.2, 0.3, 1.1 * np.exp(1j), 1.1 * np.exp(-1j), 0.5j, -0.5j])
    assert multiplier_counts(mu) == {"period_doubling": 1, "branch_point": 1,
                                     "neimark_sacker": 2, "unstable": 4}
    j, m, dist = critical_multiplier(mu, "neimark_sacker")
    assert j == 3 and abs(dist - 0.1) < 1e-12


def test_period_doubling_real_multiplier_through_minus_one():
    prob = monotone(lambda u, p: {"multipliers": np.array([p, 0.5]), "rms": abs(u[0])},
                    p_min=-2.0, p_max=0.2)
    br = continuation(prob, np.array([0.2]), 0.2, ContinuationOptions(
        ds=0.05, ds_max=0.15, newton_tol=1e-12, direction=-1))
    assert [sp.kind for sp in br.special_points] == ["period_doubling"]
    pd = br.special_points[0]
    assert abs(pd.p + 1.0) < 1e-9 and pd.located
    assert pd.data["multiplier_index"] == 0
    assert abs(pd.data["multiplier"] + 1.0) < 1e-9
    assert (pd.data["unstable_left"], pd.data["unstable_right"]) == (0, 1)
    lo, hi = sorted(pd.bracket)
    assert lo <= -1.0 <= hi and hi - lo < 1e-9
    np.testing.assert_array_equal(br.stable, br.p > -1.0)   # stable until the PD point
    assert br.monitor["multipliers"].shape == (br.n_points, 2)
    assert br.monitor["rms"].shape == (br.n_points,)


def test_neimark_sacker_complex_pair_through_unit_circle():
    theta = 1.0

    def monitor(u, p):
        r = 0.5 + 0.25 * p                 # |mu| = 1 at p = 2
        return {"multipliers": np.array([r * np.exp(1j * theta), r * np.exp(-1j * theta), 0.3])}

    br = continuation(monotone(monitor, 0.0, 3.0), np.array([0.0]), 0.0, OPTS)
    assert [sp.kind for sp in br.special_points] == ["neimark_sacker"]
    ns = br.special_points[0]
    assert abs(ns.p - 2.0) < 1e-9
    assert abs(np.angle(ns.data["multiplier"]) - theta) < 1e-12
    assert (ns.data["unstable_left"], ns.data["unstable_right"]) == (0, 2)
    assert br.status == "bound" and not br.stable[-1] and br.stable[0]


def test_branch_point_real_multiplier_through_plus_one_without_fold():
    br = continuation(monotone(lambda u, p: {"multipliers": np.array([math.exp(p - 1.0)])},
                               0.0, 2.0), np.array([0.0]), 0.0, OPTS)
    assert [sp.kind for sp in br.special_points] == ["branch_point"]
    assert abs(br.special_points[0].p - 1.0) < 1e-9


def test_multiplier_through_plus_one_at_a_fold_is_reported_as_fold_only():
    # u^2 + p = 0 viewed as a fixed point of u -> u + F(u, p): multiplier 1 + F_u = 1 + 2u
    prob = ContinuationProblem(residual=lambda u, p: np.array([u[0] ** 2 + p]),
                               jacobian=lambda u, p: np.array([[2.0 * u[0]]]),
                               monitor=lambda u, p: {"multipliers": np.array([1.0 + 2.0 * u[0]])},
                               p_min=-1.0, p_max=1.0)
    br = continuation(prob, np.array([-0.5]), -0.25, OPTS)
    assert [sp.kind for sp in br.special_points] == ["fold"]
    assert abs(br.special_points[0].p) < 1e-9
    np.testing.assert_array_equal(br.stable, br.u[:, 0] < 0)


def test_collision_of_unstable_multipliers_is_not_a_bifurcation():
    # eigenvalues of [[2, 1], [p - 1, 2]]: complex 2 +- i sqrt(1-p) for p < 1, real 2 +- sqrt(p-1)
    # beyond; both stay outside the unit circle, the class counts change but nothing crosses
    def monitor(u, p):
        return {"multipliers": np.linalg.eigvals(np.array([[2.0, 1.0], [p - 1.0, 2.0]]))}
    br = continuation(monotone(monitor, 0.0, 1.5), np.array([0.0]), 0.0, OPTS)
    first, last = br.monitor["multipliers"][0], br.monitor["multipliers"][-1]
    assert multiplier_counts(first)["neimark_sacker"] == 2
    assert multiplier_counts(last)["branch_point"] == 2
    assert br.special_points == ()
    assert not np.any(br.stable)


def test_user_test_function_event_uses_monitor_info():
    # grazing margin 0.3 - rms with rms = |u| from the monitor: event at u = 0.3, p = 0.3 + 0.027
    prob = monotone(lambda u, p: {"rms": abs(u[0])}, -1.0, 1.0,
                    test_functions=lambda u, p, info: np.array([0.3 - float(info["rms"]), p - 0.8]),
                    test_names=("grazing", "p_marker"))
    br = continuation(prob, np.array([-0.5]), -0.625, OPTS)
    kinds = [sp.kind for sp in br.special_points]
    assert kinds == ["grazing", "grazing", "p_marker"]   # rms = 0.3 at u = -0.3 and u = +0.3
    g1, g2, mark = br.special_points
    assert abs(g1.u[0] + 0.3) < 1e-9 and abs(g2.u[0] - 0.3) < 1e-9
    assert abs(g2.p - 0.327) < 1e-9 and abs(mark.p - 0.8) < 1e-9
    assert abs(g2.value) < 1e-9
    assert br.test_values.shape == (br.n_points, 2)
    assert br.test_names == ("grazing", "p_marker")


def test_complex_monitor_and_special_point_data_survive_json():
    import json

    from gearbif.continuation import Branch

    def monitor(u, p):
        r = 0.5 + 0.25 * p
        return {"multipliers": np.array([r * np.exp(1j), r * np.exp(-1j)]), "rms": abs(u[0])}

    br = continuation(monotone(monitor, 0.0, 3.0), np.array([0.0]), 0.0, OPTS)
    back = Branch.from_dict(json.loads(json.dumps(br.to_dict(), allow_nan=False)))
    np.testing.assert_array_equal(back.monitor["multipliers"], br.monitor["multipliers"])
    assert back.monitor["multipliers"].dtype.kind == "c"
    np.testing.assert_array_equal(back.stable, br.stable)
    sp, sp_back = br.special_points[0], back.special_points[0]
    assert sp_back.data["multiplier"] == sp.data["multiplier"]
    assert isinstance(sp_back.data["multiplier"], complex)
    np.testing.assert_array_equal(sp_back.data["monitor"]["multipliers"],
                                  sp.data["monitor"]["multipliers"])
    assert sp_back.bracket == sp.bracket and sp_back.kind == "neimark_sacker"


def test_two_pairs_crossing_within_one_step_are_two_neimark_sacker_points():
    """Two complex pairs leave the unit circle at p = 2.00 and p = 2.01, closer than one step
    (ds_max = 0.15): both crossings are located, each with its own multiplier, and the counts
    of unstable multipliers go 0 -> 2 -> 4 (a located point of one pair is not mistaken for
    the other; the second is no longer hidden behind the first)."""
    a, b = 1.0, 2.2                               # arguments of the two pairs

    def monitor(u, p):
        r1, r2 = 0.5 + 0.25 * p, 1.0 + 0.25 * (p - 2.01)
        return {"multipliers": np.array([r1 * np.exp(1j * a), r1 * np.exp(-1j * a),
                                         r2 * np.exp(1j * b), r2 * np.exp(-1j * b), 0.3])}

    br = continuation(monotone(monitor, 0.0, 3.0), np.array([0.0]), 0.0, OPTS)
    ns = [sp for sp in br.special_points if sp.kind == "neimark_sacker"]
    assert [round(sp.p, 6) for sp in ns] == [2.0, 2.01]
    assert [abs(np.angle(sp.data["multiplier"])) for sp in ns] == pytest.approx([a, b], abs=1e-9)
    assert [(sp.data["unstable_left"], sp.data["unstable_right"]) for sp in ns] == [(0, 2), (2, 4)]
    assert all(abs(abs(sp.data["multiplier"]) - 1.0) < 1e-9 for sp in ns)
    # the two crossings fall in one step of the branch (else this tests nothing new)
    assert ns[0].index == ns[1].index
