"""Faster corrector and location: interpolated bracketing, Hermite guesses, extrapolated
derivatives, final residuals.

Each must find what the former path finds (the tolerances are the same): roots inside
brackets below the tolerance, special points at their analytic places, branch points with
residuals below newton_tol; and the counts they save are deterministic (no timing).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gearbif.continuation import ContinuationOptions, ContinuationProblem, continuation
from gearbif.continuation.events import Probe, bracket_search, inverse_quadratic_root
from gearbif.continuation.hermite import StepCurve

from fold_system import P_FOLD, f2, fp2, j2  # noqa: E402


def test_inverse_quadratic_root_is_exact_when_s_is_quadratic_in_g():
    g = np.array([-0.1, 0.05, 0.2])
    s = 0.3 + 2.0 * g - 5.0 * g ** 2
    pts = [Probe(si, 0.0, gi, gi > 0) for si, gi in zip(s, g)]
    assert inverse_quadratic_root(pts) == pytest.approx(0.3, abs=1e-15)
    assert inverse_quadratic_root(pts[:2]) == pytest.approx(
        s[0] - g[0] * (s[1] - s[0]) / (g[1] - g[0]), abs=1e-15)      # the secant
    assert inverse_quadratic_root([pts[0], pts[0]]) is None
    assert inverse_quadratic_root([pts[0], Probe(1.0, 0.0, math.nan, True)]) is None


def _search(method, history=(), use_p=False, tol_s=1e-12, tol_p=1e-12, slope=0.1):
    def g(s):
        return math.exp(s) - 1.5 - 0.3 * s ** 3

    def probe(s, a, b):
        return Probe(s, slope * s, g(s), g(s) > 0)

    hist = tuple(probe(s, None, None) for s in history)
    res = bracket_search(probe, probe(0.0, None, None), probe(1.0, None, None), tol_s=tol_s,
                         tol_p=tol_p, use_p=use_p, max_iter=60, method=method, history=hist)
    return res, brentq(g, 0.0, 1.0, xtol=1e-15)


def test_interpolation_brackets_the_root_in_fewer_probes_than_regula_falsi():
    probes = {}
    for method, history in (("regula_falsi", ()), ("interpolation", ()),
                            ("interpolation", (-0.3,))):
        res, root = _search(method, history)
        assert res.converged and res.left.s - 1e-15 <= root <= res.right.s + 1e-15
        assert res.right.s - res.left.s <= 1e-12
        probes[method, history] = res.iterations
    assert probes["interpolation", ()] < probes["regula_falsi", ()]
    assert probes["interpolation", (-0.3,)] <= probes["interpolation", ()] <= 6


def test_parameter_tolerance_closes_the_bracket_with_a_step_past_the_root():
    """With use_p the bracket closes when |p_b - p_a| <= tol_p: with p = 0.01 s that is an
    arclength bracket of 1e-10, so the last probe steps that far past the estimate."""
    res, root = _search("interpolation", use_p=True, tol_s=1e-14, tol_p=1e-12, slope=0.01)
    assert res.converged and res.left.s - 1e-15 <= root <= res.right.s + 1e-15
    assert abs(res.right.p - res.left.p) <= 1e-12
    assert res.iterations <= _search("regula_falsi", use_p=True, tol_s=1e-14, tol_p=1e-12,
                                     slope=0.01)[0].iterations
    with pytest.raises(ValueError, match="method"):
        _search("bisection")


def _arc(phi, w):
    """Point and unit tangent (theta-norm) of the unit circle in the scaled coordinates."""
    r = np.sqrt(w)
    return np.array([math.cos(phi), math.sin(phi)]) / r, np.array([-math.sin(phi),
                                                                   math.cos(phi)]) / r


def test_step_curve_is_fourth_order_and_keeps_the_chord_coordinate():
    w = np.array([0.5, 0.5])
    errors = {}
    for h in (0.4, 0.2, 0.1):
        x0, t0 = _arc(0.0, w)
        x1, t1 = _arc(h, w)
        curve = StepCurve(x0, t0, x1, t1, w)
        worst_curve = worst_chord = 0.0
        for s in np.linspace(0.0, curve.length, 11):
            x = curve.at(s)
            # two fixed-point iterations on sigma: the chord coordinate to O(h^6)
            assert float(np.sum(w * curve.direction * (x - x0))) == pytest.approx(s, abs=1e-6 * h)
            worst_curve = max(worst_curve, abs(np.linalg.norm(np.sqrt(w) * x) - 1.0))
            chord = x0 + s / curve.length * (x1 - x0)
            worst_chord = max(worst_chord, abs(np.linalg.norm(np.sqrt(w) * chord) - 1.0))
        errors[h] = (worst_curve, worst_chord)
    for h in (0.4, 0.2):
        assert errors[h][0] / errors[h / 2][0] > 12          # O(h^4): 16 per halving
        assert 3.5 < errors[h][1] / errors[h / 2][1] < 4.5    # the chord: O(h^2)
    # a guess between corrected points reproduces them
    x0, t0 = _arc(0.0, w)
    x1, t1 = _arc(0.4, w)
    curve = StepCurve(x0, t0, x1, t1, w)
    xa, xb = _arc(0.1, w)[0], _arc(0.3, w)[0]
    sa, sb = (float(np.sum(w * curve.direction * (x - x0))) for x in (xa, xb))
    np.testing.assert_allclose(curve.guess(sa, sa, xa, sb, xb), xa, atol=1e-15)
    np.testing.assert_allclose(curve.guess(sb, sa, xa, sb, xb), xb, atol=1e-15)


def _sine_problem(calls):
    """u = sin(p): test functions u - 1/2 and u^2 - 0.7 cross at asin(1/2), asin(sqrt 0.7)."""
    def residual(u, p):
        calls.append(1)
        return np.array([u[0] - math.sin(p)])

    return ContinuationProblem(
        residual=residual, jacobian=lambda u, p: np.array([[1.0]]),
        dfdp=lambda u, p: np.array([-math.cos(p)]),
        test_functions=lambda u, p, info: np.array([u[0] - 0.5, u[0] ** 2 - 0.7]),
        test_names=("half", "square"), p_min=0.0, p_max=1.4)


def test_both_location_methods_find_the_analytic_events_interpolation_with_fewer_residuals():
    found, cost = {}, {}
    for method in ("regula_falsi", "interpolation"):
        calls = []
        opts = ContinuationOptions(ds=0.1, ds_max=0.1, newton_tol=1e-13, locate_tol_p=1e-12,
                                   locate_tol_s=1e-13, locate_method=method,
                                   jacobian_update="broyden")
        br = continuation(_sine_problem(calls), np.array([0.0]), 0.0, opts)
        found[method] = {sp.kind: sp.p for sp in br.special_points}
        cost[method] = len(calls)
    for method in found:
        assert found[method]["half"] == pytest.approx(math.asin(0.5), abs=1e-11)
        assert found[method]["square"] == pytest.approx(math.asin(math.sqrt(0.7)), abs=1e-11)
    assert cost["interpolation"] < cost["regula_falsi"]


@pytest.mark.parametrize("method", ["regula_falsi", "interpolation"])
def test_folds_are_located_by_both_methods(method):
    prob = ContinuationProblem(residual=f2, jacobian=j2, dfdp=fp2, p_min=-1.0, p_max=1.0)
    opts = ContinuationOptions(ds=0.05, ds_max=0.1, newton_tol=1e-12, locate_method=method)
    folds = continuation(prob, np.array([1.7, 1.3]), -1.0, opts).specials("fold")
    assert len(folds) == 2
    assert all(abs(abs(sp.p) - P_FOLD) < 1e-8 for sp in folds)


def test_extrapolated_derivatives_need_fewer_residuals_on_the_same_branch():
    runs, calls = {}, {}
    for extrapolate in (False, True):
        count = []

        def residual(u, p):
            count.append(1)
            return f2(u, p)

        prob = ContinuationProblem(residual=residual, jacobian=j2, dfdp=fp2, p_min=-1.0,
                                   p_max=1.0)
        opts = ContinuationOptions(ds=0.05, ds_max=0.05, newton_tol=1e-12,
                                   jacobian_update="broyden", extrapolate_derivatives=extrapolate,
                                   newton_max_iter=20, target_newton_iterations=8)
        runs[extrapolate] = continuation(prob, np.array([1.7, 1.3]), -1.0, opts)
        calls[extrapolate] = len(count)
    a, b = runs[False], runs[True]
    assert a.status == b.status == "bound"
    for fa, fb in zip(a.specials("fold"), b.specials("fold")):
        assert abs(fa.p - fb.p) < 1e-9
    assert np.max(np.abs([f2(u, p) for u, p in zip(b.u, b.p)])) < 1e-11
    assert calls[True] < calls[False]


def test_final_residual_is_used_at_the_converged_iterates_and_changes_nothing():
    final_calls, plain_calls = [], []

    def residual(u, p):
        plain_calls.append(1)
        return f2(u, p)

    def final_residual(u, p):
        final_calls.append((np.array(u), float(p)))
        return f2(u, p)

    opts = ContinuationOptions(ds=0.05, ds_max=0.05, newton_tol=1e-12, jacobian_update="broyden")
    base = continuation(ContinuationProblem(residual=f2, jacobian=j2, dfdp=fp2, p_min=-1.0,
                                            p_max=1.0), np.array([1.7, 1.3]), -1.0, opts)
    prob = ContinuationProblem(residual=residual, jacobian=j2, dfdp=fp2, p_min=-1.0, p_max=1.0,
                               final_residual=final_residual)
    br = continuation(prob, np.array([1.7, 1.3]), -1.0, opts)
    np.testing.assert_array_equal(br.u, base.u)
    np.testing.assert_array_equal(br.p, base.p)
    hit = sum(any(np.array_equal(u, fu) and p == fp for fu, fp in final_calls)
              for u, p in zip(br.u[1:], br.p[1:]))
    assert hit >= 0.8 * (len(br.p) - 1)
    assert len(final_calls) < len(plain_calls)
