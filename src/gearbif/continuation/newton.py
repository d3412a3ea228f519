"""Newton correctors: natural-parameter and pseudo-arclength (bordered) systems.

Pseudo-arclength corrector
--------------------------
Given a reference point :math:`x_0 = (u_0, p_0)` on the branch, a unit
direction :math:`t = (t_u, t_p)` (``||t||_theta = 1``) and a step ds, the next
point solves the square (n+1) system

.. math::
    F(u, p) = 0, \\qquad
    N(u, p) = \\frac{\\theta}{n}\\, t_u \\cdot (u - u_0)
              + (1 - \\theta)\\, t_p (p - p_0) - ds = 0,

i.e. F = 0 intersected with the hyperplane orthogonal (in the theta inner
product, see :mod:`gearbif.continuation.options`) to t at distance ds from
x_0. Newton's iteration solves the bordered linear system

.. math::
    \\begin{pmatrix} F_u & F_p \\\\ \\tfrac{\\theta}{n} t_u^T & (1-\\theta) t_p \\end{pmatrix}
    \\begin{pmatrix} \\delta u \\\\ \\delta p \\end{pmatrix}
    = - \\begin{pmatrix} F \\\\ N \\end{pmatrix},

which stays regular at simple folds (F_u singular, F_p not in its range), so
the corrector passes turning points where natural continuation fails.

Convergence is declared when :math:`\\max(\\|F\\|_\\infty, |N|) \\le` ``tol``.
The correctors never raise: every failure (no convergence, two consecutive
residual increases, singular matrix, non-finite values, an exception inside a
user function) is returned as ``converged=False`` with a ``reason``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import ContinuationProblem, EvaluationCounter

__all__ = ["NewtonResult", "JACOBIAN_UPDATES", "arclength_weights", "weighted_dot", "weighted_norm",
           "newton_fixed_parameter", "newton_bordered"]


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of one corrector call.

    Attributes
    ----------
    u : ndarray (n,)
        Last iterate of the state.
    p : float
        Last iterate of the parameter.
    converged : bool
        Tolerance reached.
    iterations : int
        Newton updates performed (0 if the guess already satisfied the tolerance).
    residual_norm : float
        max(|F|_inf, |N|) at the last iterate (inf if not evaluable).
    reason : str
        "converged" or what went wrong.
    n_residual_evals, n_jacobian_evals : int
        Cost of the call.
    """

    u: np.ndarray
    p: float
    converged: bool
    iterations: int
    residual_norm: float
    reason: str
    n_residual_evals: int = 0
    n_jacobian_evals: int = 0

    @property
    def status(self) -> str:
        """'converged' or 'failed'."""
        return "converged" if self.converged else "failed"


def arclength_weights(n: int, theta: float) -> np.ndarray:
    """Weights w of the theta inner product, <x, y> = sum(w * x * y), shape (n+1,)."""
    w = np.full(n + 1, theta / max(n, 1))
    w[-1] = 1.0 - theta
    return w


def weighted_dot(x: np.ndarray, y: np.ndarray, weights: np.ndarray) -> float:
    """Theta inner product <x, y>_theta of two (n+1,) vectors."""
    return float(np.sum(weights * x * y))


def weighted_norm(x: np.ndarray, weights: np.ndarray) -> float:
    """Theta norm ||x||_theta of an (n+1,) vector."""
    return float(np.sqrt(np.sum(weights * x * x)))


JACOBIAN_UPDATES = ("newton", "chord", "broyden")
"""How the correctors treat the Jacobian between iterations (see :func:`newton_bordered`)."""


def _step_matrix(problem, u, p, counter, border):
    """Fresh (n or n+1 square) matrix of the Newton step at (u, p), and (F_u, F_p)."""
    n = u.size
    jac = problem.evaluate_jacobian(u, p, counter)
    fp = problem.evaluate_dfdp(u, p, counter) if border is not None else None
    return _assemble(jac, fp, border, n), (jac, fp)


def _assemble(jac, fp, border, n):
    if border is None:
        return np.array(jac, dtype=float, copy=True)
    mat = np.empty((n + 1, n + 1))
    mat[:n, :n] = jac
    mat[:n, n] = fp
    mat[n, :] = border[0]
    return mat


ANTICIPATION = 10.0
"""An iterate is expected to be the last when its predicted residual is below this times tol."""


def expect_converged(norms: list, tol: float) -> bool:
    """Whether the next iterate is expected to meet ``tol``, from the residual norms so far.

    After two or more residuals: the last contraction repeated,
    :math:`r_k^2 / r_{k-1} \\le` ``ANTICIPATION`` tol. After one: :math:`r_0 \\le 10^3` tol
    (a first step contracts by 1e-2 to 1e-3 with reused derivatives). Before any: False.
    A wrong guess costs only what the problem's ``final_residual`` adds.
    """
    if not norms:
        return False
    if len(norms) == 1:
        return norms[0] <= 1e3 * tol
    rate = norms[-1] / norms[-2] if norms[-2] > 0 else 0.0
    return rate < 1.0 and norms[-1] * rate <= ANTICIPATION * tol


def _newton(problem: ContinuationProblem, u: np.ndarray, p: float, tol: float, max_iter: int,
            border: tuple[np.ndarray, np.ndarray, float] | None, update: str = "newton",
            derivatives: tuple | None = None, refresh_ratio: float = 0.5,
            anticipate: bool = False) -> NewtonResult:
    """Shared Newton loop; ``border = (row, x_ref, ds)`` adds N = row.(x - x_ref) - ds.

    ``update``: ``"newton"`` evaluates the derivatives at every iterate;
    ``"chord"`` keeps the matrix of the first evaluation (``derivatives`` =
    (F_u, F_p) from a nearby point, e.g. the previous branch point, if given);
    ``"broyden"`` updates the state rows of that matrix by Broyden's rank-one
    formula after every step. Both refresh the derivatives at the current
    iterate when the residual contracts by less than ``refresh_ratio`` or grows.
    ``anticipate``: evaluate the residual at an iterate expected to converge
    (:func:`expect_converged`) as the problem's final residual.
    """
    counter = EvaluationCounter()
    u = np.array(u, dtype=float, copy=True)
    p = float(p)
    n = u.size
    norms: list[float] = []
    mat = None
    used_fresh = False       # the last step was taken with derivatives at its start
    prev = None              # (residual, step) of the last step, for Broyden
    if update != "newton" and derivatives is not None:
        jac0, fp0 = derivatives
        if border is None or fp0 is not None:
            mat = _assemble(jac0, fp0, border, n)

    def result(converged: bool, it: int, norm: float, reason: str) -> NewtonResult:
        return NewtonResult(u=u, p=p, converged=converged, iterations=it, residual_norm=norm,
                            reason=reason, n_residual_evals=counter.residual,
                            n_jacobian_evals=counter.jacobian)

    for it in range(max_iter + 1):
        try:
            res = problem.evaluate_residual(u, p, counter,
                                            anticipate and expect_converged(norms, tol))
        except Exception as exc:
            return result(False, it, np.inf,
                          f"residual raised {type(exc).__name__}: {exc} at p={p:.10g}")
        if not np.all(np.isfinite(res)):
            return result(False, it, np.inf, f"non-finite residual at p={p:.10g}")
        if border is not None:
            row, x_ref, ds = border
            arc = float(row[:n] @ (u - x_ref[:n]) + row[n] * (p - x_ref[n]) - ds)
            norm = max(float(np.max(np.abs(res), initial=0.0)), abs(arc))
        else:
            norm = float(np.max(np.abs(res), initial=0.0))
        norms.append(norm)
        if norm <= tol:
            return result(True, it, norm, "converged")
        if it == max_iter:
            return result(False, it, norm, f"no convergence in {max_iter} iterations "
                                           f"(residual {norm:.3e} > tol {tol:.1e})")
        if len(norms) >= 3 and norms[-1] > norms[-2] > norms[-3] and used_fresh:
            return result(False, it, norm, f"diverging (residual grew twice, {norm:.3e})")
        slow = len(norms) >= 2 and norms[-1] > refresh_ratio * norms[-2]
        if update == "newton" or mat is None or slow:
            try:
                mat, _ = _step_matrix(problem, u, p, counter, border)
            except Exception as exc:
                return result(False, it, norm,
                              f"derivative raised {type(exc).__name__}: {exc} at p={p:.10g}")
            used_fresh = True
        else:
            if update == "broyden" and prev is not None:
                # good Broyden on the rows of F: A += (dF - A dx) dx^T / (dx^T dx)
                res_old, step = prev
                denom = float(step @ step)
                if denom > 0.0:
                    mat[:n, :] += np.outer(res - res_old - mat[:n, :] @ step, step / denom)
            used_fresh = False
        rhs = -np.concatenate([res, [arc]]) if border is not None else -res
        if not np.all(np.isfinite(mat)):
            return result(False, it, norm, f"non-finite Jacobian at p={p:.10g}")
        try:
            delta = np.linalg.solve(mat, rhs)
        except np.linalg.LinAlgError:
            return result(False, it, norm, f"singular Jacobian at p={p:.10g}")
        if not np.all(np.isfinite(delta)):
            return result(False, it, norm, f"non-finite Newton step at p={p:.10g}")
        prev = (res, delta)
        u = u + delta[:n]
        if border is not None:
            p = p + float(delta[n])
    raise AssertionError("unreachable")  # pragma: no cover


def newton_fixed_parameter(problem: ContinuationProblem, u_guess: np.ndarray, p: float, *,
                           tol: float = 1e-10, max_iter: int = 10, update: str = "newton",
                           derivatives: tuple | None = None, refresh_ratio: float = 0.5,
                           anticipate: bool = False) -> NewtonResult:
    """Solve F(u, p) = 0 for u at fixed p (Newton on F_u du = -F).

    Parameters
    ----------
    problem : ContinuationProblem
    u_guess : ndarray (n,)
    p : float
    tol, max_iter : float, int
        Tolerance on |F|_inf and maximum number of updates.
    update, derivatives, refresh_ratio, anticipate :
        Jacobian reuse and final residuals, as for :func:`newton_bordered`
        (``derivatives`` = (F_u, None) here).

    Returns
    -------
    NewtonResult
        Never raises; see ``converged`` and ``reason``.
    """
    return _newton(problem, np.asarray(u_guess, dtype=float), float(p), tol, max_iter, None,
                   _check_update(update), derivatives, refresh_ratio, anticipate)


def newton_bordered(problem: ContinuationProblem, u_guess: np.ndarray, p_guess: float,
                    u_ref: np.ndarray, p_ref: float, direction: np.ndarray, ds: float, *,
                    theta: float, tol: float = 1e-10, max_iter: int = 10,
                    update: str = "newton", derivatives: tuple | None = None,
                    refresh_ratio: float = 0.5, anticipate: bool = False) -> NewtonResult:
    """Pseudo-arclength corrector: solve F = 0, <t, x - x_ref>_theta = ds.

    Parameters
    ----------
    problem : ContinuationProblem
    u_guess, p_guess : ndarray (n,), float
        Predicted point (e.g. x_ref + ds t).
    u_ref, p_ref : ndarray (n,), float
        Reference point x_0 of the arclength equation.
    direction : ndarray (n+1,)
        Direction t = (t_u, t_p) defining the hyperplane (unit theta-norm for
        ds to be an arclength).
    ds : float
        Distance of the hyperplane from x_0 along t.
    theta : float
        State/parameter weight of the inner product.
    tol, max_iter : float, int
    update : {"newton", "chord", "broyden"}
        ``"newton"``: fresh F_u and F_p at every iterate (quadratic
        convergence). ``"chord"``: the step matrix is assembled once, from
        ``derivatives`` = (F_u, F_p) of a nearby point when given (e.g. the
        reference point, where the branch tangent needed them anyway), else at
        the first iterate, and reused; ``"broyden"``: the same with Broyden's
        rank-one update :math:`A \\leftarrow A + (\\Delta F - A \\Delta x)\\,
        \\Delta x^T / \\Delta x^T \\Delta x` of its F rows after every step
        (superlinear). Both evaluate fresh derivatives at the current iterate
        when the residual norm falls by less than a factor ``refresh_ratio``
        (or grows), so they are never worse than a few Newton steps; they
        converge to the same solution (the tolerance is on the residual).
        Reuse pays when a residual costs much less than the derivatives (a
        flow map without its monodromy).
    derivatives : (F_u, F_p), optional
    refresh_ratio : float in (0, 1)
    anticipate : bool
        At an iterate expected to converge (:func:`expect_converged`: from the
        contraction of the residuals so far) evaluate the problem's
        ``final_residual`` (if it has one) instead of ``residual``: for a
        caller that evaluates the monitor at the solution. The iterates do not
        change.

    Returns
    -------
    NewtonResult
        Never raises; see ``converged`` and ``reason``.
    """
    u_ref = np.asarray(u_ref, dtype=float)
    direction = np.asarray(direction, dtype=float)
    weights = arclength_weights(u_ref.size, theta)
    x_ref = np.concatenate([u_ref, [float(p_ref)]])
    border = (weights * direction, x_ref, float(ds))
    return _newton(problem, np.asarray(u_guess, dtype=float), float(p_guess), tol, max_iter, border,
                   _check_update(update), derivatives, refresh_ratio, anticipate)


def _check_update(update: str) -> str:
    if update not in JACOBIAN_UPDATES:
        raise ValueError(f"update: must be one of {JACOBIAN_UPDATES}, got {update!r}")
    return update
