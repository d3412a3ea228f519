"""Pseudo-arclength continuation driver: predictor, corrector, adaptation, events.

Algorithm
---------
Starting from (u0, p0), corrected at fixed p0, the branch
:math:`x(s) = (u(s), p(s))` of F(x) = 0 is followed in arclength s (theta-norm,
see :mod:`gearbif.continuation.options`):

1. **Tangent.** The unit tangent t spans the null space of the n x (n+1)
   matrix :math:`[F_u\\; F_p]`. At the start it is the last right singular
   vector (oriented by ``direction`` in p, or refined from a user tangent);
   afterwards it solves

   .. math:: \\begin{pmatrix} F_u & F_p \\\\ w \\circ t_{prev} \\end{pmatrix} z
             = \\begin{pmatrix} 0 \\\\ 1 \\end{pmatrix}, \\qquad t = z / \\|z\\|_\\theta,

   which keeps the orientation (:math:`\\langle t, t_{prev}\\rangle_\\theta > 0`).
2. **Predictor.** :math:`x^{(0)} = x_k + ds\\, d` with d the tangent or the
   normalized secant :math:`x_k - x_{k-1}`, or the cubic Hermite extrapolation
   through the last two points and their tangents (``predictor``).
3. **Corrector.** :func:`~gearbif.continuation.newton.newton_bordered` on
   F = 0, :math:`\\langle d, x - x_k\\rangle_\\theta = ds`, reusing (F_u, F_p) of
   :math:`x_k` (``jacobian_update``), or extrapolated from :math:`x_{k-1}, x_k` to the
   predicted point (``extrapolate_derivatives``).
4. **Acceptance / adaptation.** Failure or a tangent turn larger than
   ``max_tangent_angle`` multiplies ds by ``shrink_factor`` and retries; failing
   at ``ds_min`` stops with ``"corrector_failed"``. Otherwise ds grows or
   shrinks by the Newton iteration count.
5. **Bounds.** A step that leaves [p_min, p_max] is replaced by the point
   corrected at p = bound (natural parameter, initial guess interpolated on the
   chord), and the run stops with ``"bound"``.
6. **Events** between x_k and x_{k+1}: fold (sign of :math:`t_p`), multiplier
   counts, user test functions; each is located by
   :func:`~gearbif.continuation.events.bracket_search` (``locate_method``), the
   probes starting on the chord or on the step's cubic Hermite curve
   (:class:`~gearbif.continuation.hermite.StepCurve`).

The driver never raises once the input is validated: every failure (user
callback exceptions included) ends the run with a ``status`` and ``stop_reason``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .branch import Branch, SpecialPoint
from .events import MULTIPLIER_KINDS, Probe, bracket_search, critical_multiplier, multiplier_counts
from .hermite import StepCurve, hermite_extrapolation
from .newton import (NewtonResult, arclength_weights, newton_bordered, newton_fixed_parameter,
                     weighted_dot, weighted_norm)
from .options import ContinuationOptions
from .problem import ContinuationProblem, EvaluationCounter

__all__ = ["continuation", "branch_tangent"]

ProgressCallback = Callable[[int, np.ndarray, float, float], object]


def _complete(derivs) -> bool:
    """Both F_u and F_p are known."""
    return derivs is not None and all(v is not None for v in derivs)


class _CallbackError(Exception):
    """A user monitor/test/progress callback raised; the message is the stop reason."""


@dataclass(frozen=True)
class _Point:
    u: np.ndarray
    p: float
    tangent: np.ndarray | None
    monitor: dict = field(default_factory=dict)
    tests: np.ndarray = field(default_factory=lambda: np.zeros(0))
    counts: dict | None = None
    newton_iterations: int = 0
    ds: float = 0.0
    derivs: tuple | None = None        # (F_u, F_p) at the point (chord Jacobian of the next step)

    @property
    def x(self) -> np.ndarray:
        return np.concatenate([self.u, [self.p]])


def branch_tangent(problem: ContinuationProblem, u: np.ndarray, p: float, theta: float,
                   reference: np.ndarray | None = None,
                   counter: EvaluationCounter | None = None) -> np.ndarray:
    """Unit tangent (t_u, t_p) of the branch at a solution (u, p).

    Parameters
    ----------
    problem : ContinuationProblem
    u, p : ndarray (n,), float
        A solution of F(u, p) = 0.
    theta : float
        Weight of the theta norm used to normalize.
    reference : ndarray (n+1,), optional
        Orientation: the result satisfies <t, reference>_theta > 0 (bordered
        solve). Without it the last right singular vector of [F_u F_p].
    counter : EvaluationCounter, optional

    Returns
    -------
    ndarray (n+1,)
        Tangent with ||t||_theta = 1. Raises if the derivatives cannot be evaluated.
    """
    return _tangent_and_derivatives(problem, u, p, theta, reference, counter)[0]


def _tangent_and_derivatives(problem, u, p, theta, reference, counter):
    """(unit tangent, (F_u, F_p)) at a solution (see :func:`branch_tangent`)."""
    u = np.asarray(u, dtype=float)
    n = u.size
    w = arclength_weights(n, theta)
    jac = problem.evaluate_jacobian(u, p, counter)
    fp = problem.evaluate_dfdp(u, p, counter)
    a = np.column_stack([jac, fp])
    if not np.all(np.isfinite(a)):
        raise FloatingPointError(f"non-finite derivatives at p={p:.10g}")
    z = None
    if reference is not None:
        mat = np.vstack([a, w * reference])
        rhs = np.zeros(n + 1)
        rhs[n] = 1.0
        try:
            z = np.linalg.solve(mat, rhs)
        except np.linalg.LinAlgError:
            z = None
        if z is not None and (not np.all(np.isfinite(z)) or weighted_norm(z, w) == 0.0):
            z = None
    if z is None:
        z = np.linalg.svd(a)[2][-1]
        if reference is not None and weighted_dot(z, reference, w) < 0:
            z = -z
    return z / weighted_norm(z, w), (jac, fp)


def continuation(problem: ContinuationProblem, u0: np.ndarray, p0: float,
                 options: ContinuationOptions | None = None, tangent: np.ndarray | None = None,
                 progress: ProgressCallback | None = None) -> Branch:
    """Follow the solution branch of F(u, p) = 0 through (u0, p0).

    Parameters
    ----------
    problem : ContinuationProblem
    u0 : array_like (n,)
        Initial guess of the state at p0 (corrected at fixed p0 first).
    p0 : float
        Initial parameter, p_min <= p0 <= p_max.
    options : ContinuationOptions, optional
    tangent : array_like (n+1,), optional
        Initial direction (u, p), e.g. to start along a bifurcating branch;
        refined to the exact tangent with the same orientation. Overrides
        ``options.direction``.
    progress : callable ``(step, u, p, ds) -> None or bool``, optional
        Called after every accepted point; returning ``False`` stops the run
        with status ``"completed"``.

    Returns
    -------
    Branch
        Always returned (status/stop_reason tell how the run ended).

    Raises
    ------
    ValueError
        Only for invalid input (shapes, non-finite values, p0 out of bounds).
    """
    options = ContinuationOptions() if options is None else options
    if not isinstance(problem, ContinuationProblem):
        raise ValueError(f"problem: must be a ContinuationProblem, got {type(problem).__name__}")
    if not isinstance(options, ContinuationOptions):
        raise ValueError(f"options: must be ContinuationOptions, got {type(options).__name__}")
    u0 = np.array(u0, dtype=float, copy=True)
    if u0.ndim != 1 or u0.size == 0 or not np.all(np.isfinite(u0)):
        raise ValueError(f"u0: must be a non-empty finite 1-D array, got shape {u0.shape}")
    p0 = float(p0)
    if not math.isfinite(p0) or not problem.p_min <= p0 <= problem.p_max:
        raise ValueError(f"p0: must be finite and in [p_min, p_max] = [{problem.p_min}, "
                         f"{problem.p_max}], got {p0}")
    if tangent is not None:
        tangent = np.array(tangent, dtype=float, copy=True)
        if tangent.shape != (u0.size + 1,) or not np.all(np.isfinite(tangent)) \
                or not np.any(tangent):
            raise ValueError(f"tangent: must be a finite non-zero array of shape "
                             f"({u0.size + 1},), got shape {tangent.shape}")
    if progress is not None and not callable(progress):
        raise ValueError("progress: must be callable")
    return _Run(problem, options, progress).execute(u0, p0, tangent)


class _Run:
    """State of one continuation run (internal)."""

    def __init__(self, problem: ContinuationProblem, options: ContinuationOptions,
                 progress: ProgressCallback | None) -> None:
        self.problem = problem
        self.opt = options
        self.progress = progress
        self.counter = EvaluationCounter()
        self.points: list[_Point] = []
        self.specials: list[SpecialPoint] = []
        self.n_steps = 0
        self.n_rejected = 0
        self.n = 0
        self.w = np.zeros(0)

    # ------------------------------------------------------------ helpers
    def _count(self, res: NewtonResult) -> NewtonResult:
        self.counter.add(res.n_residual_evals, res.n_jacobian_evals)
        return res

    def _tangent(self, u: np.ndarray, p: float, reference: np.ndarray | None) -> tuple:
        """(unit tangent, (F_u, F_p)) at a corrected point."""
        return _tangent_and_derivatives(self.problem, u, p, self.opt.theta, reference,
                                        self.counter)

    def _newton_options(self, derivs, anticipate: bool = False) -> dict:
        """Corrector options; ``anticipate``: a monitor is evaluated at the solution."""
        opt = self.opt
        return dict(tol=opt.newton_tol, max_iter=opt.newton_max_iter, update=opt.jacobian_update,
                    derivatives=derivs, refresh_ratio=opt.refresh_ratio, anticipate=anticipate)

    def _make_point(self, u: np.ndarray, p: float, tangent: np.ndarray | None,
                    iterations: int, ds: float, derivs: tuple | None = None,
                    probe: str = "") -> _Point:
        """Evaluate monitor and test functions at a corrected point.

        ``probe``: ``"test_functions"`` or ``"multipliers"``, the cheaper probe monitor
        of a location (no test functions are evaluated for "multipliers").
        """
        try:
            if probe:
                monitor = self.problem.evaluate_probe_monitor(u, p, probe, self.counter)
            else:
                monitor = self.problem.evaluate_monitor(u, p, self.counter)
        except Exception as exc:
            raise _CallbackError(
                f"monitor raised {type(exc).__name__}: {exc} at p={p:.10g}") from exc
        try:
            tests = (np.full(len(self.problem.test_names), np.nan) if probe == "multipliers"
                     else self.problem.evaluate_test_functions(u, p, monitor))
        except Exception as exc:
            raise _CallbackError(
                f"test_functions raised {type(exc).__name__}: {exc} at p={p:.10g}") from exc
        counts = None
        if "multipliers" in monitor:
            counts = multiplier_counts(monitor["multipliers"], self.opt.multiplier_tol,
                                       self.opt.multiplier_real_tol)
        return _Point(u=u, p=float(p), tangent=tangent, monitor=monitor, tests=tests,
                      counts=counts, newton_iterations=int(iterations), ds=float(ds),
                      derivs=derivs)

    # ------------------------------------------------------------ main loop
    def execute(self, u0: np.ndarray, p0: float, tangent: np.ndarray | None) -> Branch:
        self.n = u0.size
        self.w = arclength_weights(self.n, self.opt.theta)
        try:
            status, reason, stop = self._run(u0, p0, tangent)
        except _CallbackError as exc:
            status, reason, stop = "error", str(exc), self._stop("callback_error", str(exc))
        except Exception as exc:  # safety net: never raise mid-branch
            text = f"internal error {type(exc).__name__}: {exc}"
            status, reason, stop = "error", text, self._stop("internal_error", text)
        return self._build(status, reason, stop)

    def _stop(self, kind: str, detail: str = "", **info) -> dict:
        """The machine-readable stop record (see :class:`~gearbif.continuation.branch.Branch`)."""
        point = self.points[-1] if self.points else None
        return {"kind": kind, "steps": int(self.n_steps),
                "p": None if point is None else float(point.p), "detail": detail, **info}

    def _run(self, u0: np.ndarray, p0: float,
             tangent: np.ndarray | None) -> tuple[str, str, dict]:
        opt, prob = self.opt, self.problem
        res = self._count(newton_fixed_parameter(prob, u0, p0, **self._newton_options(None)))
        if not res.converged:
            text = prob.describe_point(res.u, p0)
            return ("corrector_failed",
                    f"initial point not converged at p={p0:.10g}: {res.reason}"
                    + (f"; state: {text}" if text else ""),
                    {"kind": "initial_not_converged", "steps": 0, "p": float(p0),
                     "detail": res.reason, "state": text})
        try:
            t0, derivs = self._tangent(res.u, p0, tangent)
        except Exception as exc:
            detail = f"{type(exc).__name__}: {exc}"
            return ("error", f"tangent at the initial point failed: {detail}",
                    {"kind": "initial_tangent_failed", "steps": 0, "p": float(p0),
                     "detail": detail})
        if tangent is None and t0[-1] * opt.direction < 0:
            t0 = -t0
        self.points.append(self._make_point(res.u, p0, t0, res.iterations, 0.0, derivs))

        ds = opt.ds
        cos_max = math.cos(opt.max_tangent_angle)
        while True:
            if self.n_steps >= opt.max_steps:
                cur = self.points[-1]
                state = self.problem.describe_point(cur.u, cur.p)
                return ("max_steps", (f"reached max_steps={opt.max_steps} at p={cur.p:.10g}"
                                      + (f"; state: {state}" if state else "")),
                        self._stop("max_steps", option="max_steps", value=opt.max_steps,
                                   state=state))
            cur = self.points[-1]
            prev = self.points[-2] if len(self.points) >= 2 else None
            if opt.predictor == "secant" and prev is not None:
                chord = cur.x - prev.x
                d = chord / weighted_norm(chord, self.w)
            else:
                d = cur.tangent
            # --- predictor-corrector with step reduction
            while True:
                guess = None
                if opt.predictor == "hermite" and prev is not None and cur.ds > 0.0:
                    guess = hermite_extrapolation(prev.x, prev.tangent, cur.x, cur.tangent,
                                                  cur.ds, ds)
                trial, why = self._attempt(cur, d, ds, cos_max, guess)
                if trial is not None:
                    break
                self.n_rejected += 1
                if ds <= opt.ds_min * (1.0 + 1e-12):
                    state = self.problem.describe_point(cur.u, cur.p)
                    where = f"; state: {state}" if state else ""
                    return ("corrector_failed", (
                        f"corrector failed at ds_min={opt.ds_min:.3g} after {self.n_steps} steps, "
                        f"last point p={cur.p:.10g}: {why}{where}"),
                        self._stop("corrector_failed", why, option="ds_min", value=opt.ds_min,
                                   state=state))
                ds = max(ds * opt.shrink_factor, opt.ds_min)
            u_new, p_new, t_new, iters, derivs = trial
            # --- parameter bounds
            hit = None
            if p_new > prob.p_max or p_new < prob.p_min:
                bound = prob.p_max if p_new > prob.p_max else prob.p_min
                name = "p_max" if bound == prob.p_max else "p_min"
                if cur.p == bound:
                    return ("bound", f"reached {name}={bound:.10g} after {self.n_steps} steps",
                            self._stop("bound", bound=name, value=float(bound)))
                lam = (bound - cur.p) / (p_new - cur.p)
                guess = cur.u + lam * (u_new - cur.u)
                chord = (cur.derivs[0], None) if cur.derivs is not None else None
                res = self._count(newton_fixed_parameter(prob, guess, bound,
                                                         **self._newton_options(chord, True)))
                if not res.converged:
                    return ("bound", (f"step crossed {name}={bound:.10g} but the point on the "
                                      f"bound did not converge ({res.reason}); last point "
                                      f"p={cur.p:.10g}"),
                            self._stop("bound_not_converged", res.reason, bound=name,
                                       value=float(bound)))
                try:
                    t_new, derivs = self._tangent(res.u, bound, cur.tangent)
                except Exception as exc:
                    detail = f"{type(exc).__name__}: {exc}"
                    return ("error", f"tangent on the bound failed: {detail}",
                            self._stop("bound_tangent_failed", detail, bound=name,
                                       value=float(bound)))
                u_new, p_new, iters, hit = res.u, bound, res.iterations, name
            step = weighted_norm(np.concatenate([u_new, [p_new]]) - cur.x, self.w)
            new = self._make_point(u_new, p_new, t_new, iters, step, derivs)
            self._detect(cur, new, len(self.points) - 1)
            self.points.append(new)
            if len(self.points) >= 3 and self.points[-3].derivs is not None:
                # only the last points' derivatives can serve as chord Jacobians
                self.points[-3] = dataclasses.replace(self.points[-3], derivs=None)
            self.n_steps += 1
            if self.progress is not None:
                try:
                    keep_going = self.progress(self.n_steps, new.u, new.p, step)
                except Exception as exc:
                    detail = f"progress callback raised {type(exc).__name__}: {exc}"
                    return "error", detail, self._stop("callback_error", detail)
                if keep_going is False:
                    return ("completed", f"stopped by the progress callback at p={new.p:.10g}",
                            self._stop("progress_stop"))
            if hit is not None:
                return ("bound", f"reached {hit}={p_new:.10g} after {self.n_steps} steps",
                        self._stop("bound", bound=hit, value=float(p_new)))
            if opt.detect_loop and self._closed_loop(cur, new):
                return ("completed", (f"branch closed into a loop (returned to the start point) "
                                      f"after {self.n_steps} steps"), self._stop("loop"))
            if iters < opt.target_newton_iterations:
                ds = min(ds * opt.grow_factor, opt.ds_max)
            elif iters > opt.target_newton_iterations:
                ds = max(ds * opt.shrink_factor, opt.ds_min)

    def _attempt(self, cur: _Point, d: np.ndarray, ds: float, cos_max: float,
                 guess: np.ndarray | None = None):
        """One predictor-corrector attempt: ((u, p, tangent, iterations), '') or (None, reason).

        ``guess``: the corrector's start (default the predictor x + ds d).
        """
        opt = self.opt
        pred = cur.x + ds * d if guess is None else guess
        derivs = cur.derivs
        prev = self.points[-2] if len(self.points) >= 2 else None
        if opt.extrapolate_derivatives and prev is not None and cur.ds > 0.0 \
                and _complete(cur.derivs) and _complete(prev.derivs):
            # (F_u, F_p) at the predicted point, linear in the arclength through the last two
            c = ds / cur.ds
            derivs = tuple(a + c * (a - b) for a, b in zip(cur.derivs, prev.derivs))
        res = self._count(newton_bordered(self.problem, pred[:-1], pred[-1], cur.u, cur.p, d, ds,
                                          theta=opt.theta, **self._newton_options(derivs, True)))
        if not res.converged:
            return None, f"Newton {res.reason} (ds={ds:.3g})"
        try:
            t_new, derivs = self._tangent(res.u, res.p, cur.tangent)
        except Exception as exc:
            return None, f"tangent failed: {type(exc).__name__}: {exc}"
        cos = weighted_dot(t_new, cur.tangent, self.w)
        if cos < cos_max and ds > opt.ds_min * (1.0 + 1e-12):
            angle = math.acos(max(-1.0, min(1.0, cos)))
            return None, f"tangent turned by {angle:.3g} rad > max_tangent_angle (ds={ds:.3g})"
        return (res.u, res.p, t_new, res.iterations, derivs), ""

    def _closed_loop(self, cur: _Point, new: _Point) -> bool:
        """The last chord passed (within 10 % of its length) through the start point."""
        if len(self.points) < 5:
            return False
        start = self.points[0]
        seg = new.x - cur.x
        length2 = weighted_dot(seg, seg, self.w)
        if length2 <= 0.0:
            return False
        lam = weighted_dot(start.x - cur.x, seg, self.w) / length2
        if not 0.0 <= lam <= 1.0:
            return False
        dist = weighted_norm(cur.x + lam * seg - start.x, self.w)
        return dist <= 0.1 * math.sqrt(length2) and weighted_dot(seg, start.tangent, self.w) > 0

    # ------------------------------------------------------------ events
    def _detect(self, left: _Point, right: _Point, index: int) -> None:
        opt = self.opt
        events: list[tuple[str, int]] = []
        fold = (left.tangent[-1] > 0) != (right.tangent[-1] > 0)
        if opt.detect_fold and fold:
            events.append(("fold", -1))
        if opt.detect_bifurcations and left.counts is not None and right.counts is not None:
            for kind in MULTIPLIER_KINDS:
                at_fold = kind == "branch_point" and fold   # mu = +1 at a fold is the fold
                if left.counts[kind] != right.counts[kind] and not at_fold:
                    events.append((kind, -1))
        if opt.detect_events:
            for i, name in enumerate(self.problem.test_names):
                a, b = left.tests[i], right.tests[i]
                if math.isfinite(a) and math.isfinite(b) and (a > 0) != (b > 0):
                    events.append((name, i))
        found = []
        shared: list[_Point] = []     # probes of test-function searches on this chord
        for kind, i in events:
            start = left
            for _ in range(np.size(right.monitor.get("multipliers", ())) + 1):  # one per multiplier
                sp, end = self._locate(start, right, index, kind, i, shared)
                if sp is not None:
                    if start is not left:   # chord coordinate from the step's left end
                        sp.data["s"] += weighted_norm(start.x - left.x, self.w)
                    found.append(sp)
                # several multipliers of one class may cross within one step (e.g. two nearly
                # equal pairs): locate the next one between the first probe past this crossing
                # and the right end, while their counts still differ
                if kind not in MULTIPLIER_KINDS or i >= 0 or end is right or end.counts is None \
                        or end.counts[kind] == right.counts[kind]:
                    break
                start = end
        found.sort(key=lambda sp: sp.data.get("s", 0.0))
        self.specials.extend(found)

    def _value(self, point: _Point, kind: str, i: int) -> float:
        if kind == "fold":
            return float(point.tangent[-1])
        if kind in MULTIPLIER_KINDS and i < 0:
            return critical_multiplier(point.monitor["multipliers"], kind,
                                       self.opt.multiplier_real_tol)[2]
        return float(point.tests[i])

    def _side(self, left: _Point, point: _Point, kind: str, i: int) -> bool:
        if kind == "fold":
            return (point.tangent[-1] > 0) != (left.tangent[-1] > 0)
        if kind in MULTIPLIER_KINDS and i < 0:
            return point.counts is not None and point.counts[kind] != left.counts[kind]
        return (point.tests[i] > 0) != (left.tests[i] > 0)

    def _start_bracket(self, left: _Point, right: _Point, s_right: float, kind: str, i: int,
                       shared: list) -> tuple[Probe, Probe]:
        """Initial bracket: the ends of the step, or for a test function the narrowest
        bracket among the probes already corrected on this chord (simultaneous events,
        e.g. the same mesh event on symmetric planets, then cost no new probes)."""
        a = Probe(0.0, left.p, self._value(left, kind, i), False, left)
        b = Probe(s_right, right.p, self._value(right, kind, i), True, right)
        if i < 0 or not shared:
            return a, b
        probes = sorted([a, b] + [Probe(pt.ds, pt.p, self._value(pt, kind, i),
                                        self._side(left, pt, kind, i), pt) for pt in shared],
                        key=lambda q: q.s)
        pairs = [(q, r) for q, r in zip(probes[:-1], probes[1:]) if not q.right and r.right]
        return min(pairs, key=lambda qr: qr[1].s - qr[0].s) if pairs else (a, b)

    def _history(self, left: _Point, index: int, d: np.ndarray, kind: str, i: int) -> tuple:
        """The branch point before the step's left end as a probe at its chord coordinate
        (s < 0), for the first interpolation estimate; () if there is none."""
        if index < 1 or self.points[index] is not left:
            return ()
        before = self.points[index - 1]
        s = weighted_dot(d, before.x - left.x, self.w)
        value = self._value(before, kind, i)
        if not (s < 0.0 and math.isfinite(value)):
            return ()
        return (Probe(s, before.p, value, False, before),)

    def _locate(self, left: _Point, right: _Point, index: int, kind: str, i: int,
                shared: list):
        """(the special point or None, the bracket's end past the event)."""
        opt, prob = self.opt, self.problem
        chord = right.x - left.x
        s_right = weighted_norm(chord, self.w)
        d = chord / s_right
        a0, b0 = self._start_bracket(left, right, s_right, kind, i, shared)
        need_monitor = kind != "fold"
        test_kind = i >= 0
        interpolation = opt.locate_method == "interpolation"
        curve = None
        if interpolation and left.tangent is not None and right.tangent is not None:
            curve = StepCurve(left.x, left.tangent, right.x, right.tangent, self.w)

        def probe(s: float, a: Probe, b: Probe) -> Probe | None:
            if curve is not None:
                guess = curve.guess(s, a.s, a.payload.x, b.s, b.payload.x)
            else:
                lam = (s - a.s) / (b.s - a.s)
                guess = a.payload.x + lam * (b.payload.x - a.payload.x)
            # chord Jacobian: that of the nearer bracket end that has one (interpolation:
            # interpolated between the ends when both have one)
            ends = (a.payload, b.payload) if s - a.s <= b.s - s else (b.payload, a.payload)
            derivs = next((q.derivs for q in ends if q.derivs is not None), left.derivs)
            if interpolation and a.payload.derivs is not None and b.payload.derivs is not None:
                lam = (s - a.s) / (b.s - a.s)
                derivs = tuple(None if da is None or db is None else (1.0 - lam) * da + lam * db
                               for da, db in zip(a.payload.derivs, b.payload.derivs))
            res = self._count(newton_bordered(prob, guess[:-1], guess[-1], left.u, left.p, d, s,
                                              theta=opt.theta,
                                              **self._newton_options(derivs, test_kind)))
            if not res.converged:
                return None
            tangent = None
            derivs = None
            if kind == "fold":
                try:
                    tangent, derivs = self._tangent(res.u, res.p, left.tangent)
                except Exception:
                    return None
            if need_monitor:
                point = self._make_point(res.u, res.p, tangent, res.iterations, s, derivs,
                                         probe="test_functions" if test_kind else "multipliers")
            else:
                point = _Point(u=res.u, p=res.p, tangent=tangent, newton_iterations=res.iterations,
                               ds=s, derivs=derivs)
            # (a probe's ds holds its chord coordinate s: _start_bracket reads it)
            if test_kind:
                shared.append(point)
            return Probe(s, res.p, self._value(point, kind, i), self._side(left, point, kind, i),
                         point)

        if opt.locate_special_points:
            unnarrowed = a0.payload is left and b0.payload is right
            history = self._history(left, index, d, kind, i) if interpolation and unnarrowed \
                else ()
            result = bracket_search(probe, a0, b0, tol_s=opt.locate_tol_s, tol_p=opt.locate_tol_p,
                                    use_p=kind != "fold", max_iter=opt.max_bisection_steps,
                                    method=opt.locate_method, history=history)
            a, b = result.left, result.right
            located, iterations = result.converged, result.iterations
            best = result.best()
        else:
            a, b, located, iterations, best = a0, b0, False, 0, b0
        point: _Point = best.payload
        if need_monitor and prob.probe_monitor is not None and point is not left \
                and point is not right:
            # the probes carried the cheaper monitor: the located point gets the full one
            point = self._make_point(point.u, point.p, point.tangent, point.newton_iterations,
                                     point.ds, point.derivs)
        data: dict = {"s": float(best.s), "locate_iterations": int(iterations)}
        if kind in MULTIPLIER_KINDS and i < 0:
            if a.payload.counts["unstable"] == b.payload.counts["unstable"]:
                return None, b.payload  # multipliers collided on the real axis outside the circle
            j, mu, _ = critical_multiplier(point.monitor["multipliers"], kind,
                                           opt.multiplier_real_tol)
            data.update(multiplier=mu, multiplier_index=j,
                        unstable_left=a.payload.counts["unstable"],
                        unstable_right=b.payload.counts["unstable"])
        if kind == "fold":
            data["tangent_p"] = float(point.tangent[-1])
        if point.monitor:
            data["monitor"] = dict(point.monitor)
        return SpecialPoint(kind=kind, index=index, p=float(point.p), u=np.array(point.u),
                            bracket=(float(a.p), float(b.p)), value=float(best.value),
                            located=bool(located), data=data), b.payload

    # ------------------------------------------------------------ result
    def _build(self, status: str, reason: str, stop: dict) -> Branch:
        pts = self.points
        m, n = len(pts), self.n
        names = self.problem.test_names
        monitor: dict = {}
        if pts:
            for key in pts[0].monitor:
                values = [pt.monitor.get(key) for pt in pts]
                try:
                    monitor[key] = np.stack([np.asarray(v) for v in values])
                except (ValueError, TypeError):
                    arr = np.empty(m, dtype=object)
                    arr[:] = values
                    monitor[key] = arr
        stable = None
        if pts and all(pt.counts is not None for pt in pts):
            stable = np.array([pt.counts["unstable"] == 0 for pt in pts], dtype=bool)
        return Branch(
            p=np.array([pt.p for pt in pts], dtype=float),
            u=np.array([pt.u for pt in pts], dtype=float).reshape(m, n),
            ds=np.array([pt.ds for pt in pts], dtype=float),
            newton_iterations=np.array([pt.newton_iterations for pt in pts], dtype=np.int64),
            tangent=np.array([pt.tangent for pt in pts], dtype=float).reshape(m, n + 1),
            stable=stable,
            monitor=monitor,
            test_values=np.array([pt.tests for pt in pts], dtype=float).reshape(m, len(names)),
            test_names=names,
            special_points=tuple(self.specials),
            status=status,
            stop_reason=reason,
            stop=stop,
            n_residual_evals=self.counter.residual,
            n_jacobian_evals=self.counter.jacobian,
            n_monitor_evals=self.counter.monitor,
            n_steps=self.n_steps,
            n_rejected=self.n_rejected,
        )
