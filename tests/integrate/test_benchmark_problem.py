"""The benchmarks' baselines integrate the same vector field as gearbif.

``benchmarks/integrators.py`` freezes the model arrays into the compiled callables it
hands to scipy and numbalsoda; they must stay the gear kernels' field and Jacobian
(with the contact state taken from the deflections), whatever fields the arrays gain.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from gearbif.kernels import gear as gk

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import integrators  # noqa: E402


def test_the_baselines_callables_are_the_gear_kernels(rot_model):
    problem = integrators.Problem(rot_model, 1800.0)
    fun, jac = problem.scipy_callables()
    args = problem.args
    n2 = problem.n2
    y = problem.y0 + 1e-6 * np.random.default_rng(3).normal(size=n2)
    for tau in (0.0, 0.3, 0.77):
        mode = np.empty(rot_model.n_mesh, dtype=np.int64)
        f_ref = np.empty(n2)
        gk.rhs_of_state(tau, y, args, mode, f_ref)
        J_ref = np.empty((n2, n2))
        gk.jacobian_of_state(tau, y, args, mode, J_ref)
        np.testing.assert_array_equal(fun(tau, y), f_ref)
        np.testing.assert_array_equal(jac(tau, y), J_ref)
