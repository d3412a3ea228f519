"""Jacobian reuse in the correctors, shared location probes and the probe monitor.

The reused-Jacobian correctors (chord, Broyden) must find the solution Newton
finds (the tolerance is on the residual) and the special points at the same
places; simultaneous test-function events on one step must be located once;
probes of test-function events use the cheaper probe monitor and the located
point the full one.
"""

import math

import numpy as np
import pytest

from gearbif.continuation import (ContinuationOptions, ContinuationProblem, continuation,
                                  newton_bordered, newton_fixed_parameter)


from fold_system import P_FOLD, U2_FOLD, X_STAR, f2, fp2, j2  # noqa: E402,F401


@pytest.mark.parametrize("update", ["chord", "broyden"])
def test_reused_jacobian_reaches_newtons_solution(update):
    prob = ContinuationProblem(residual=f2, jacobian=j2, dfdp=fp2)
    u0, p0 = np.array([1.2, 1.1]), 0.2
    newton = newton_fixed_parameter(prob, u0, p0, tol=1e-13)
    res = newton_fixed_parameter(prob, u0, p0, tol=1e-13, update=update, max_iter=40)
    assert newton.converged and res.converged
    np.testing.assert_allclose(res.u, newton.u, rtol=0, atol=1e-12)
    # one Jacobian for the whole solve unless the contraction stalls
    assert res.n_jacobian_evals < res.iterations and newton.n_jacobian_evals == newton.iterations
    # with the derivatives of a nearby point given, the first iterate needs none
    near = np.array([1.1, 1.05])
    given = newton_fixed_parameter(prob, u0, p0, tol=1e-13, update=update, max_iter=40,
                                   derivatives=(j2(near, p0), None))
    assert given.converged and given.n_jacobian_evals < res.n_jacobian_evals + 1
    np.testing.assert_allclose(given.u, newton.u, rtol=0, atol=1e-12)


def test_broyden_is_superlinear_chord_linear():
    """Residual contraction per step: Broyden's falls towards 0, chord's stays bounded below."""
    norms = {}
    for update in ("chord", "broyden"):
        calls = []

        def residual(u, p):
            r = f2(u, p)
            calls.append(float(np.max(np.abs(r))))
            return r

        prob = ContinuationProblem(residual=residual, jacobian=j2, dfdp=fp2)
        res = newton_fixed_parameter(prob, np.array([1.3, 1.15]), 0.2, tol=1e-12, update=update,
                                     max_iter=60, refresh_ratio=0.9)
        assert res.converged
        norms[update] = np.array(calls)
    rc = norms["chord"][1:] / norms["chord"][:-1]
    rb = norms["broyden"][1:] / norms["broyden"][:-1]
    big_c = rc[norms["chord"][1:] > 1e-11]
    assert big_c[-3:].min() > 1e-2                       # linear
    assert rb[norms["broyden"][1:] > 1e-12][-2:].min() < 1e-2    # superlinear
    assert norms["broyden"].size < norms["chord"].size


def test_stalled_reuse_refreshes_instead_of_failing():
    """From far away the old Jacobian does not contract: a fresh one is taken at the iterate."""
    prob = ContinuationProblem(residual=f2, jacobian=j2, dfdp=fp2)
    far = (j2(np.array([5.0, -3.0]), 0.2), None)       # derivatives of an unrelated point
    res = newton_fixed_parameter(prob, np.array([1.2, 1.1]), 0.2, tol=1e-13, update="chord",
                                 derivatives=far, max_iter=40)
    newton = newton_fixed_parameter(prob, np.array([1.2, 1.1]), 0.2, tol=1e-13)
    assert res.converged and res.n_jacobian_evals >= 1
    np.testing.assert_allclose(res.u, newton.u, rtol=0, atol=1e-12)


@pytest.mark.parametrize("update", ["chord", "broyden"])
def test_folds_located_at_the_same_place_with_reuse(update):
    prob = ContinuationProblem(residual=f2, jacobian=j2, dfdp=fp2, p_min=-1.0, p_max=1.0)
    runs = {}
    for mode in ("newton", update):
        # reused-Jacobian iterations are cheaper: the step adaptation aims at more of them
        opts = ContinuationOptions(ds=0.05, ds_max=0.1, newton_tol=1e-12, jacobian_update=mode,
                                   newton_max_iter=20,
                                   target_newton_iterations=4 if mode == "newton" else 8)
        runs[mode] = continuation(prob, np.array([1.7, 1.3]), -1.0, opts)
    a, b = runs["newton"].specials("fold"), runs[update].specials("fold")
    assert len(a) == len(b) == 2
    for fa, fb in zip(a, b):
        assert abs(fb.p - fa.p) < 1e-9 and abs(abs(fb.p) - P_FOLD) < 1e-8
    assert runs[update].n_jacobian_evals < runs["newton"].n_jacobian_evals
    res = np.array([f2(u, p) for u, p in zip(runs[update].u, runs[update].p)])
    assert np.max(np.abs(res)) < 1e-11


def test_simultaneous_test_events_share_probes_and_use_the_probe_monitor():
    """Three test functions cross zero together (symmetric copies), a fourth elsewhere on
    the same step: the copies are located by one search, at the analytic crossing."""
    calls = {"monitor": 0, "probe": 0}

    def monitor(u, p):
        calls["monitor"] += 1
        return {"value": u[0], "full": 1.0}

    def probe_monitor(u, p, need):
        assert need == "test_functions"
        calls["probe"] += 1
        return {"value": u[0]}

    def tests(u, p, info):
        v = float(info["value"])
        return np.array([v - 0.5, v - 0.5, v - 0.5, v - 0.55])

    prob = ContinuationProblem(residual=lambda u, p: np.array([u[0] - p ** 3 - p]),
                               jacobian=lambda u, p: np.array([[1.0]]),
                               dfdp=lambda u, p: np.array([-3 * p * p - 1.0]),
                               monitor=monitor, probe_monitor=probe_monitor,
                               test_functions=tests, test_names=("a", "b", "c", "d"),
                               p_min=0.0, p_max=1.0)
    opts = ContinuationOptions(ds=0.3, ds_max=0.3, newton_tol=1e-13, locate_tol_p=1e-11)
    br = continuation(prob, np.array([0.0]), 0.0, opts)
    sps = {sp.kind: sp for sp in br.special_points}
    assert set(sps) == {"a", "b", "c", "d"}
    root = np.roots([1.0, 0.0, 1.0, -0.5]).real[np.abs(np.roots([1.0, 0.0, 1.0, -0.5]).imag) < 1e-12][0]
    for k in ("a", "b", "c"):
        assert abs(sps[k].p - root) < 1e-10
        assert sps[k].index == sps["a"].index
    assert sps["b"].p == sps["a"].p and sps["c"].p == sps["a"].p
    assert sps["a"].data["locate_iterations"] > 0
    assert sps["b"].data["locate_iterations"] == 0 and sps["c"].data["locate_iterations"] == 0
    # located points carry the full monitor; probes only ever evaluated the probe monitor
    assert all("full" in sp.data["monitor"] for sp in br.special_points)
    located = sum(sp.data["locate_iterations"] > 0 for sp in br.special_points)
    assert calls["probe"] >= sum(sp.data["locate_iterations"] for sp in br.special_points)
    assert calls["monitor"] <= br.n_points + len(br.special_points)
    assert located >= 2


def test_options_validation():
    with pytest.raises(ValueError, match="jacobian_update"):
        ContinuationOptions(jacobian_update="secant")
    with pytest.raises(ValueError, match="refresh_ratio"):
        ContinuationOptions(refresh_ratio=0.0)
    prob = ContinuationProblem(residual=f2, jacobian=j2)
    with pytest.raises(ValueError, match="update"):
        newton_bordered(prob, np.ones(2), 0.1, np.ones(2), 0.1, np.array([0.0, 0.0, 1.0]), 0.01,
                        theta=0.5, update="secant")
    with pytest.raises(ValueError, match="probe_monitor"):
        ContinuationProblem(residual=f2, probe_monitor=3)


def test_multiplier_event_probes_use_the_multiplier_probe_monitor():
    """A real multiplier -(1/2 + p) through -1 at p = 1/2 (a period doubling): the probes ask
    the probe monitor for the multipliers only, the located point gets the full monitor."""
    needs = []

    def monitor(u, p):
        return {"multipliers": np.array([-(0.5 + p) + 0j]), "full": 1.0}

    def probe_monitor(u, p, need):
        needs.append(need)
        return {"multipliers": np.array([-(0.5 + p) + 0j])}

    prob = ContinuationProblem(residual=lambda u, p: np.array([u[0] - p]),
                               jacobian=lambda u, p: np.array([[1.0]]),
                               dfdp=lambda u, p: np.array([-1.0]), monitor=monitor,
                               probe_monitor=probe_monitor, p_min=0.0, p_max=1.0)
    br = continuation(prob, np.array([0.0]), 0.0,
                      ContinuationOptions(ds=0.2, ds_max=0.2, locate_tol_p=1e-12))
    pd = br.specials("period_doubling")
    assert len(pd) == 1 and abs(pd[0].p - 0.5) < 1e-9
    assert "full" in pd[0].data["monitor"]
    assert needs and set(needs) == {"multipliers"}
