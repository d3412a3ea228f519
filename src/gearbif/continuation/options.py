"""Options of the pseudo-arclength continuation algorithm (how to solve).

Arclength metric
----------------
Steps are measured in the weighted inner product of :math:`x = (u, p)` and
:math:`y = (v, q)` in :math:`\\mathbb{R}^{n+1}`

.. math::  \\langle x, y \\rangle_\\theta = \\frac{\\theta}{n} \\sum_{i=1}^n u_i v_i
           + (1 - \\theta)\\, p\\, q, \\qquad
           \\|x\\|_\\theta = \\sqrt{\\langle x, x\\rangle_\\theta},

so ``theta`` in (0, 1) weighs the (mean-square) state against the parameter:
theta -> 1 lets the step follow the state, theta -> 0 the parameter. ``ds``,
``ds_min``, ``ds_max`` and the location tolerance ``locate_tol_s`` are lengths in
this norm. Scale the problem (or choose theta) so that typical changes of u and
p per step are comparable.

Location accuracy
-----------------
Special points are bracketed in arclength to ``locate_tol_s`` (or in p to
``locate_tol_p``), but a point is never more accurate than its corrector: at a
fold a residual error delta moves p by about delta / |F_p|, so choose
``newton_tol`` accordingly.

Step adaptation
---------------
After a converged step that took k Newton iterations, with target k*:
``ds <- min(grow_factor * ds, ds_max)`` if k < k*, ``ds <- max(shrink_factor * ds,
ds_min)`` if k > k*. A failed corrector (or a tangent that turned by more than
``max_tangent_angle``) retries with ``shrink_factor * ds``; failing at ``ds_min``
stops the branch with status ``"corrector_failed"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ContinuationOptions"]


@dataclass(frozen=True)
class ContinuationOptions:
    """Frozen options of :func:`gearbif.continuation.continuation`.

    Parameters
    ----------
    ds : float
        Initial step length (theta-norm), > 0.
    ds_min, ds_max : float
        Bounds of the adapted step, 0 < ds_min <= ds <= ds_max.
    max_steps : int
        Maximum number of accepted steps (status ``"max_steps"``).
    direction : int
        +1 or -1: initial direction of the parameter (sign of the tangent
        p-component at the start).
    theta : float
        Weight of the state against the parameter in the arclength norm, in (0, 1).
    predictor : {"tangent", "secant", "hermite"}
        Tangent predictor (null vector of [F_u F_p], computed at every point
        anyway for fold detection), secant through the last two points, or the
        cubic Hermite extrapolation through the last two points and their
        tangents (error O(ds^3) instead of O(ds^2): fewer corrector
        iterations; the corrector still solves on the hyperplane normal to
        the tangent at distance ds, so the branch points are the tangent
        predictor's).
    newton_tol : float
        Convergence when max(|F|_inf, |N|) <= newton_tol (N: arclength equation).
    newton_max_iter : int
        Newton iterations per corrector call.
    jacobian_update : {"newton", "chord", "broyden"}
        How the correctors treat the derivatives between iterations
        (:func:`~gearbif.continuation.newton.newton_bordered`): ``"newton"``
        evaluates F_u and F_p at every iterate; ``"chord"`` and ``"broyden"``
        start from those of the previous branch point (evaluated there for
        its tangent) and reuse them (Broyden: with rank-one updates),
        refreshing them at the iterate when the residual contracts by less
        than ``refresh_ratio``. Every accepted point still gets fresh
        derivatives for its tangent, so folds and multipliers are unchanged.
    refresh_ratio : float
        Contraction factor below which a reused Jacobian is kept, in (0, 1).
    extrapolate_derivatives : bool
        With ``"chord"`` or ``"broyden"``: start the step's corrector from
        :math:`D_k + (ds / h_k)(D_k - D_{k-1})`, D = (F_u, F_p) at the last two
        points an arclength :math:`h_k` apart, the derivatives extrapolated to the
        predicted point (error :math:`O(ds^2)` instead of :math:`O(ds)`: fewer
        iterations where the branch is smooth), instead of :math:`D_k`.
    target_newton_iterations : int
        Target k* of the step adaptation.
    grow_factor, shrink_factor : float
        Step factors, grow_factor >= 1 > shrink_factor > 0.
    max_tangent_angle : float
        A step whose end tangent differs from the start tangent by more than
        this angle [rad] (theta-metric) is retried with a smaller ds (guards
        against jumping between nearby branches). Not applied at ds_min.
    detect_fold : bool
        Fold (turning point) = sign change of the tangent p-component.
    detect_bifurcations : bool
        Multiplier events from ``monitor()["multipliers"]``: real multiplier
        through -1 (``"period_doubling"``), complex pair through the unit
        circle (``"neimark_sacker"``), real multiplier through +1 not at a fold
        (``"branch_point"``).
    detect_events : bool
        Sign changes of the user test functions.
    locate_special_points : bool
        Locate special points by bracketing (else: reported at the first point
        past them with ``located=False``).
    locate_tol_s : float
        Location stops when the arclength bracket is below this (theta-norm).
    locate_tol_p : float
        ... or when the parameter bracket |p_right - p_left| is below this
        (not used for folds, where p is stationary).
    max_bisection_steps : int
        Maximum bracketing iterations per special point.
    locate_method : {"regula_falsi", "interpolation"}
        How the bracket shrinks (:func:`~gearbif.continuation.events.bracket_search`):
        Illinois regula falsi on the bracket ends, the probes' initial guesses on the
        chord between them; or inverse quadratic interpolation through the last three
        probes (the first through the point before the step), the guesses on the
        step's cubic Hermite curve (:class:`~gearbif.continuation.hermite.StepCurve`).
        Both stop at the same tolerances; the second needs fewer probes and fewer
        corrector iterations per probe on smooth test values.
    multiplier_tol : float
        A multiplier counts as outside the unit circle if |mu| > 1 + multiplier_tol.
    multiplier_real_tol : float
        A multiplier counts as real if |Im mu| <= multiplier_real_tol * max(1, |mu|).
    detect_loop : bool
        Stop with status ``"completed"`` when the branch returns to its start
        point (closed curve, isola).
    """

    ds: float = 1e-2
    ds_min: float = 1e-8
    ds_max: float = 1e-1
    max_steps: int = 500
    direction: int = 1
    theta: float = 0.5
    predictor: str = "tangent"
    newton_tol: float = 1e-10
    newton_max_iter: int = 10
    jacobian_update: str = "newton"
    refresh_ratio: float = 0.5
    extrapolate_derivatives: bool = False
    target_newton_iterations: int = 4
    grow_factor: float = 1.5
    shrink_factor: float = 0.5
    max_tangent_angle: float = 0.5
    detect_fold: bool = True
    detect_bifurcations: bool = True
    detect_events: bool = True
    locate_special_points: bool = True
    locate_tol_s: float = 1e-10
    locate_tol_p: float = 1e-10
    max_bisection_steps: int = 60
    locate_method: str = "regula_falsi"
    multiplier_tol: float = 0.0
    multiplier_real_tol: float = 1e-8
    detect_loop: bool = True

    def __post_init__(self) -> None:
        def positive(name: str) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name}: must be a positive finite number, got {value!r}")

        for name in ("ds", "ds_min", "ds_max", "newton_tol", "locate_tol_s", "locate_tol_p",
                     "max_tangent_angle", "multiplier_real_tol"):
            positive(name)
        if not self.ds_min <= self.ds <= self.ds_max:
            raise ValueError(f"ds: must satisfy ds_min <= ds <= ds_max, got ds_min={self.ds_min}, "
                             f"ds={self.ds}, ds_max={self.ds_max}")
        for name in ("max_steps", "newton_max_iter", "target_newton_iterations",
                     "max_bisection_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: must be a positive integer, got {value!r}")
        if self.direction not in (1, -1) or isinstance(self.direction, bool):
            raise ValueError(f"direction: must be +1 or -1, got {self.direction!r}")
        if not (isinstance(self.theta, (int, float)) and 0.0 < self.theta < 1.0):
            raise ValueError(f"theta: must be in (0, 1), got {self.theta!r}")
        if self.jacobian_update not in ("newton", "chord", "broyden"):
            raise ValueError(f"jacobian_update: must be 'newton', 'chord' or 'broyden', got "
                             f"{self.jacobian_update!r}")
        if not (isinstance(self.refresh_ratio, (int, float)) and 0.0 < self.refresh_ratio < 1.0):
            raise ValueError(f"refresh_ratio: must be in (0, 1), got {self.refresh_ratio!r}")
        if self.locate_method not in ("regula_falsi", "interpolation"):
            raise ValueError(f"locate_method: must be 'regula_falsi' or 'interpolation', got "
                             f"{self.locate_method!r}")
        if self.predictor not in ("tangent", "secant", "hermite"):
            raise ValueError(f"predictor: must be 'tangent', 'secant' or 'hermite', got "
                             f"{self.predictor!r}")
        if not (isinstance(self.grow_factor, (int, float)) and self.grow_factor >= 1.0):
            raise ValueError(f"grow_factor: must be >= 1, got {self.grow_factor!r}")
        if not (isinstance(self.shrink_factor, (int, float)) and 0.0 < self.shrink_factor < 1.0):
            raise ValueError(f"shrink_factor: must be in (0, 1), got {self.shrink_factor!r}")
        if not (isinstance(self.multiplier_tol, (int, float)) and self.multiplier_tol >= 0.0):
            raise ValueError(f"multiplier_tol: must be >= 0, got {self.multiplier_tol!r}")
