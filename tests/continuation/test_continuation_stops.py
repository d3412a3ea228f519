"""How runs end: bounds, max_steps, corrector failure, callback errors - never an exception."""

import json

import numpy as np
import pytest

from gearbif.continuation import ContinuationOptions, ContinuationProblem, continuation

OPTS = ContinuationOptions(ds=0.05, ds_max=0.1)


def line(**kw):
    return ContinuationProblem(residual=lambda u, p: np.array([u[0] - 2.0 * p]),
                               jacobian=lambda u, p: np.array([[1.0]]), **kw)


def test_bound_stop_lands_exactly_on_the_bound():
    br = continuation(line(p_max=1.0), np.array([0.0]), 0.0, OPTS)
    assert br.status == "bound" and "p_max" in br.stop_reason
    assert br.p[-1] == 1.0 and abs(br.u[-1, 0] - 2.0) < 1e-12
    assert np.all(np.diff(br.p) > 0)
    assert br.stop["kind"] == "bound" and br.stop["bound"] == "p_max"
    assert br.stop["value"] == 1.0 and br.stop["p"] == 1.0 and br.stop["steps"] == br.n_steps


def test_max_steps():
    br = continuation(line(), np.array([0.0]), 0.0, ContinuationOptions(ds=0.05, max_steps=7))
    assert br.status == "max_steps" and br.n_steps == 7 and br.n_points == 8
    assert "max_steps=7" in br.stop_reason
    # the machine-readable record: a layer that knows what p is can say it in its own terms
    assert br.stop == {"kind": "max_steps", "steps": 7, "p": br.p[-1], "detail": "",
                       "option": "max_steps", "value": 7, "state": ""}


def test_corrector_failure_where_no_solution_exists():
    # the residual is not defined (NaN, e.g. a failed simulation) beyond p = 1
    def residual(u, p):
        return np.array([u[0] - 2.0 * p]) if p <= 1.0 else np.array([np.nan])

    prob = ContinuationProblem(residual=residual, jacobian=lambda u, p: np.array([[1.0]]),
                               dfdp=lambda u, p: np.array([-2.0]),
                               describe=lambda u, p: f"orbit with amplitude {u[0]:.3f}")
    opts = ContinuationOptions(ds=0.05, ds_max=0.1, ds_min=1e-6)
    br = continuation(prob, np.array([0.0]), 0.0, opts)
    assert br.status == "corrector_failed"
    assert "ds_min" in br.stop_reason and "non-finite" in br.stop_reason
    assert "orbit with amplitude" in br.stop_reason           # the describe() hook
    assert br.stop["kind"] == "corrector_failed" and br.stop["option"] == "ds_min"
    assert br.stop["value"] == 1e-6 and br.stop["p"] == br.p[-1]
    assert br.stop["state"].startswith("orbit with amplitude") and "non-finite" in br.stop["detail"]
    assert br.p[-1] <= 1.0 and br.p[-1] > 1.0 - 1e-4          # got as close as ds_min allows
    assert br.n_rejected > 0


def test_residual_exception_becomes_a_stop_reason():
    def residual(u, p):
        if p > 0.5:
            raise RuntimeError("integrator step size underflow")
        return np.array([u[0] - 2.0 * p])

    br = continuation(ContinuationProblem(residual=residual), np.array([0.0]), 0.0, OPTS)
    assert br.status == "corrector_failed"
    assert "RuntimeError" in br.stop_reason and "underflow" in br.stop_reason
    assert br.p[-1] <= 0.5


def test_monitor_and_progress_exceptions_become_error_status():
    def monitor(u, p):
        if p > 0.3:
            raise ValueError("Floquet solver failed")
        return {"rms": abs(u[0])}

    br = continuation(line(monitor=monitor), np.array([0.0]), 0.0, OPTS)
    assert br.status == "error" and "monitor raised ValueError" in br.stop_reason
    assert br.p[-1] <= 0.3 and br.n_points >= 2

    def progress(step, u, p, ds):
        if step == 3:
            raise KeyError("display closed")

    br = continuation(line(), np.array([0.0]), 0.0, OPTS, progress=progress)
    assert br.status == "error" and "progress callback raised KeyError" in br.stop_reason
    assert br.n_steps == 3

    calls = []
    br = continuation(line(), np.array([0.0]), 0.0, OPTS,
                      progress=lambda step, u, p, ds: calls.append(p) or step < 4)
    assert br.status == "completed" and "progress" in br.stop_reason
    assert br.n_steps == 4 and calls == list(br.p[1:])


def test_initial_point_failure_gives_an_empty_branch():
    prob = ContinuationProblem(residual=lambda u, p: np.array([u[0] ** 2 + 1.0 + p]),
                               jacobian=lambda u, p: np.array([[2.0 * u[0]]]))
    br = continuation(prob, np.array([0.5]), 0.0, OPTS)   # u^2 = -1 has no real solution
    assert br.status == "corrector_failed" and "initial point" in br.stop_reason
    assert br.n_points == 0 and br.u.shape == (0, 1)
    assert br.stop["kind"] == "initial_not_converged" and br.stop["p"] == 0.0
    json.dumps(br.to_dict(), allow_nan=False)
    assert type(br).from_dict(br.to_dict()).stop == br.stop


def test_invalid_input_raises_value_error():
    with pytest.raises(ValueError, match="p0"):
        continuation(line(p_max=1.0), np.array([0.0]), 2.0, OPTS)
    with pytest.raises(ValueError, match="u0"):
        continuation(line(), np.array([np.nan]), 0.0, OPTS)
    with pytest.raises(ValueError, match="tangent"):
        continuation(line(), np.array([0.0]), 0.0, OPTS, tangent=np.zeros(3))
    with pytest.raises(ValueError, match="ds"):
        ContinuationOptions(ds=1.0, ds_max=0.1)
    with pytest.raises(ValueError, match="direction"):
        ContinuationOptions(direction=0)
    with pytest.raises(ValueError, match="test_names"):
        ContinuationProblem(residual=lambda u, p: u, test_functions=lambda u, p, i: u)
    with pytest.raises(ValueError, match="p_min"):
        ContinuationProblem(residual=lambda u, p: u, p_min=1.0, p_max=0.0)


def test_user_tangent_sets_the_direction():
    br = continuation(line(p_min=-1.0), np.array([0.0]), 0.0, OPTS, tangent=np.array([-1.0, -0.5]))
    assert br.status == "bound" and br.p[-1] == -1.0
