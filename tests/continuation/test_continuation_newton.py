"""Correctors and derivatives: bordered Newton at a fold, failures as status, FD vs analytic."""

import math

import numpy as np
import pytest

from gearbif.continuation import (ContinuationOptions, ContinuationProblem, continuation,
                                  newton_bordered, newton_fixed_parameter)


def test_bordered_newton_converges_at_a_fold_where_natural_newton_cannot():
    prob = ContinuationProblem(residual=lambda u, p: np.array([u[0] ** 2 + p]),
                               jacobian=lambda u, p: np.array([[2.0 * u[0]]]))
    # unit (theta = 1/2) direction t = (sqrt 2, 0) at the fold (0, 0): the constraint
    # 0.5 * sqrt(2) * u = ds with ds = 0.05 / sqrt(2) is the hyperplane u = 0.05
    res = newton_bordered(prob, np.array([0.05]), 0.01, np.array([0.0]), 0.0,
                          np.array([math.sqrt(2.0), 0.0]), 0.05 / math.sqrt(2.0),
                          theta=0.5, tol=1e-13)
    assert res.converged and res.reason == "converged"
    assert abs(res.u[0] - 0.05) < 1e-13 and abs(res.p + 0.0025) < 1e-13
    # natural-parameter Newton beyond the fold (no real solution) reports failure, no exception
    bad = newton_fixed_parameter(prob, np.array([0.1]), 0.1, tol=1e-12, max_iter=8)
    assert not bad.converged and bad.reason != "converged" and bad.status == "failed"


def test_newton_reports_singular_and_exceptions_as_reasons():
    singular = ContinuationProblem(residual=lambda u, p: np.array([1.0 + 0.0 * u[0]]),
                                   jacobian=lambda u, p: np.array([[0.0]]))
    res = newton_fixed_parameter(singular, np.array([0.0]), 0.0)
    assert not res.converged and "singular" in res.reason

    def boom(u, p):
        raise RuntimeError("integrator blew up")
    res = newton_fixed_parameter(ContinuationProblem(residual=boom), np.array([0.0]), 0.0)
    assert not res.converged and "RuntimeError" in res.reason and "blew up" in res.reason
    nan = ContinuationProblem(residual=lambda u, p: np.array([np.nan]))
    res = newton_fixed_parameter(nan, np.array([0.0]), 0.0)
    assert not res.converged and "non-finite" in res.reason


def test_newton_converges_quadratically():
    prob = ContinuationProblem(residual=lambda u, p: np.array([math.exp(u[0]) - 2.0 - p]),
                               jacobian=lambda u, p: np.array([[math.exp(u[0])]]))
    res = newton_fixed_parameter(prob, np.array([1.0]), 0.0, tol=1e-14)
    assert res.converged and abs(res.u[0] - math.log(2.0)) < 1e-14
    assert res.iterations <= 5 and res.n_residual_evals == res.iterations + 1
    assert res.n_jacobian_evals == res.iterations


from fold_system import P_FOLD, U2_FOLD, X_STAR, f2, fp2, j2  # noqa: E402,F401


def test_finite_difference_derivatives_match_analytic():
    rng = np.random.default_rng(1)
    fd = ContinuationProblem(residual=f2)
    for _ in range(5):
        u, p = rng.normal(size=2), float(rng.normal())
        np.testing.assert_allclose(fd.evaluate_dfdp(u, p), fp2(u, p), rtol=0, atol=1e-9)
        np.testing.assert_allclose(fd.evaluate_jacobian(u, p), j2(u, p), rtol=0, atol=1e-8)


@pytest.mark.parametrize("jac,dfdp", [(j2, fp2), (j2, None), (None, None)])
def test_2d_fold_with_analytic_and_fd_derivatives(jac, dfdp):
    prob = ContinuationProblem(residual=f2, jacobian=jac, dfdp=dfdp, p_min=-1.0, p_max=1.0)
    opts = ContinuationOptions(ds=0.05, ds_max=0.1, newton_tol=1e-12)
    br = continuation(prob, np.array([1.7, 1.3]), -1.0, opts)
    folds = br.specials("fold")
    assert len(folds) == 2
    assert abs(folds[0].p - P_FOLD) < 1e-8 and abs(folds[1].p + P_FOLD) < 1e-8
    assert abs(folds[0].u[1] - U2_FOLD) < 1e-6 and abs(folds[1].u[1] + U2_FOLD) < 1e-6
    for f in folds:  # fold condition: F_u singular
        assert abs(np.linalg.det(j2(f.u, f.p))) < 1e-6
    res = np.array([f2(u, p) for u, p in zip(br.u, br.p)])
    assert np.max(np.abs(res)) < 1e-11
    assert br.status == "bound"
    if jac is not None:
        assert br.n_jacobian_evals > 0
    if dfdp is None:  # the FD path costs residual evaluations, the analytic one does not
        assert br.n_residual_evals > 2 * br.n_jacobian_evals
