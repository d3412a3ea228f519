"""Periodic orbits by (single) shooting and their Floquet stability.

A periodic orbit of the flow map :math:`P(x; p) = \\varphi_{kT}(x; p)` (see
:mod:`gearbif.periodic.flowmap`) is a zero of

.. math::  F(x, p) = P(x; p) - x, \\qquad F_x(x, p) = M(x, p) - I,

with the monodromy M from the variational equations (with saltation at the
contact events), not from finite differences. Newton's method

.. math::  (M_j - I)\\, d_j = -F(x_j), \\qquad x_{j+1} = x_j + \\lambda_j d_j,

with a backtracking (Armijo) line search on :math:`\\|F\\|`, converges
quadratically near a hyperbolic orbit (no multiplier at +1) as long as the
sequence of contact events does not change; a damped step
(:math:`\\lambda_j < 1`) keeps it from jumping between branches far from it.
A monodromy costs several plain periods (the variational matrix has 2n
columns), so by default the matrix :math:`A_j \\approx M_j - I` is reused
between iterates and updated by Broyden's rank-one formula (superlinear
convergence, ``ShootingOptions.jacobian``), with a fresh monodromy when the
residual stops contracting and always at the converged point.
:class:`ShootingSystem` exposes F and F_x with a one-point cache, so that a
continuation engine pays one flow evaluation for both.

Floquet theory: the multipliers :math:`\\mu_i` are the eigenvalues of M (the
orbit is asymptotically stable iff all :math:`|\\mu_i| < 1`; an autonomous
orbit always has the trivial multiplier +1, which is left out). By Liouville's
formula :math:`\\det M = \\exp \\int_0^{kT} \\operatorname{tr} J\\, dt` times the
determinants of the saltation matrices.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .flowmap import FlowMap

__all__ = ["ShootingOptions", "PeriodicOrbit", "ShootingSystem", "find_periodic_orbit",
           "floquet", "stability_margin", "is_stable", "STABILITY_TOL"]

#: |mu| must be below 1 - STABILITY_TOL for "stable" (the "tiny" of the stability test)
STABILITY_TOL = 1e-9


@dataclass(frozen=True)
class ShootingOptions:
    """How Newton's method on F(x) = P(x) - x runs.

    Parameters
    ----------
    tol : float
        Converged when :math:`\\|F(x)\\|_2 \\le tol \\cdot \\max(\\|x\\|_2, s)` with
        s the flow map's ``state_scale``. It must stay above the integration
        error of the flow map (about its rtol times \\|x\\|).
    max_iter : int
        Maximum number of Newton steps.
    line_search : bool
        Backtracking on \\|F\\| (Armijo condition with ``armijo``); False takes
        full steps.
    max_halvings : int
        Step halvings before the line search gives up.
    armijo : float
        Sufficient decrease: accept lambda when
        :math:`\\|F(x + \\lambda d)\\| \\le (1 - armijo\\, \\lambda) \\|F(x)\\|`.
    divergence_factor : float
        Declared diverged when \\|F\\| exceeds this factor times the initial one.
    stability_tol : float
        The "tiny" of the stability test :math:`|\\mu| < 1 - tiny`.
    relaxation_periods : int
        When the line search fails, replace x by :math:`P^j(x)` for this many
        periods (plain simulation, which approaches a *stable* orbit) and
        resume Newton; 0 (default) disables it, so that Newton never leaves
        the neighbourhood of its start (continuation correctors).
    max_relaxations : int
        How many times the relaxation may be used in one solve.
    jacobian : {"broyden", "chord", "newton"}
        ``"newton"``: a monodromy at every iterate (quadratic convergence;
        every trial point of the line search integrates it). ``"chord"``:
        the monodromy of the first iterate is reused, the iterates and trial
        points are plain periods; ``"broyden"`` (default): the same with
        Broyden's rank-one update
        :math:`A \\leftarrow A + (\\Delta F - A \\Delta x) \\Delta x^T / \\Delta x^T \\Delta x`
        of A = M - I after every step (superlinear). Both take a fresh
        monodromy when \\|F\\| falls by less than ``refresh_ratio`` in a step
        or the line search fails, and always one at the converged point: the
        multipliers are exact, the orbit is the same to ``tol``.
    refresh_ratio : float
        Contraction per step below which a reused Jacobian is kept, in (0, 1).
    """

    tol: float = 1e-9
    max_iter: int = 25
    line_search: bool = True
    max_halvings: int = 12
    armijo: float = 1e-4
    divergence_factor: float = 1e8
    stability_tol: float = STABILITY_TOL
    relaxation_periods: int = 0
    max_relaxations: int = 3
    jacobian: str = "broyden"
    refresh_ratio: float = 0.5

    def __post_init__(self):
        if not (np.isfinite(self.tol) and 0 < self.tol < 1):
            raise ValueError(f"options.tol: must be in (0, 1), got {self.tol}")
        for name in ("max_iter", "max_halvings", "relaxation_periods", "max_relaxations"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 0:
                raise ValueError(f"options.{name}: must be a non-negative integer, got {v!r}")
        if not (0 < self.armijo < 1):
            raise ValueError(f"options.armijo: must be in (0, 1), got {self.armijo}")
        if not self.divergence_factor > 1:
            raise ValueError(f"options.divergence_factor: must exceed 1, got {self.divergence_factor}")
        if self.jacobian not in ("broyden", "chord", "newton"):
            raise ValueError(f"options.jacobian: must be 'broyden', 'chord' or 'newton', got "
                             f"{self.jacobian!r}")
        if not (isinstance(self.refresh_ratio, (int, float)) and 0 < self.refresh_ratio < 1):
            raise ValueError(f"options.refresh_ratio: must be in (0, 1), got {self.refresh_ratio!r}")
        if not (0 <= self.stability_tol < 1):
            raise ValueError(f"options.stability_tol: must be in [0, 1), got {self.stability_tol}")


def floquet(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Floquet multipliers and eigenvectors of the monodromy M.

    Returns
    -------
    multipliers : (n,) complex
        Eigenvalues of M sorted by modulus, largest first (ties: by argument).
    vectors : (n, n) complex
        Unit 2-norm eigenvectors (columns, same order), the Floquet vectors
        at the orbit's start point.
    """
    M = np.asarray(M, dtype=float)
    mu, vec = np.linalg.eig(M)
    order = np.lexsort((-np.angle(mu), -np.abs(mu)))
    mu = mu[order].astype(complex)
    vec = vec[:, order].astype(complex)
    vec /= np.linalg.norm(vec, axis=0, keepdims=True)
    return mu, vec


def _nontrivial(multipliers: np.ndarray, autonomous: bool) -> np.ndarray:
    mu = np.asarray(multipliers, dtype=complex)
    if autonomous and mu.size:
        mu = np.delete(mu, int(np.argmin(np.abs(mu - 1.0))))
    return mu


def stability_margin(multipliers: np.ndarray, autonomous: bool = False) -> float:
    """1 - max |mu| over the non-trivial multipliers (> 0: asymptotically stable)."""
    mu = _nontrivial(multipliers, autonomous)
    return float(1.0 - np.max(np.abs(mu))) if mu.size else 1.0


def is_stable(multipliers: np.ndarray, autonomous: bool = False, tiny: float = STABILITY_TOL) -> bool:
    """All non-trivial multipliers strictly inside the unit circle: |mu| < 1 - tiny."""
    return stability_margin(multipliers, autonomous) > tiny


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic orbit found by shooting, with its Floquet stability.

    Attributes
    ----------
    x0 : (n,) ndarray
        Initial state on the orbit (the flow map's state: for the gear the
        kernel state [z, dz/dtau] at tau = 0; :meth:`to_si` converts).
    p : float
        Parameter value; ``parameter`` its name; ``parameters`` every parameter
        (for the gear ``{"mesh_frequency": Hz, "torque": N m}``).
    period_k : int
        Period in forcing periods (mesh periods for the gear).
    period : float
        Period in physical time (seconds for the gear: k / f_m).
    multipliers : (n,) complex
        Floquet multipliers, largest modulus first.
    floquet_vectors : (n, n) complex
        Eigenvectors of the monodromy (columns, same order).
    monodromy : (n, n) ndarray
        M at x0.
    residual_norm : float
        \\|P(x0) - x0\\|_2.
    residual_history : tuple of float
        \\|F\\| at every Newton iterate (the first at the initial guess).
    iterations : int
        Newton steps taken.
    status : str
        ``"converged"`` or ``"not converged: <reason>"``.
    stable : bool
        Converged and all non-trivial |mu| < 1 - tiny.
    stability_margin : float
        1 - max non-trivial |mu|.
    contact_signature : dict
        Per mesh, contact changes over the period (``{}`` without contacts),
        e.g. ``{"sun-planet1": {"separations": 1, "back_contacts": 0, ...}}``.
    counters : dict
        Flow evaluations, monodromy evaluations, rhs evaluations, steps,
        events, seconds.
    autonomous : bool
        Whether the trivial multiplier +1 was left out of the stability test.
    tolerances : dict
        Integration tolerances of the flow map.
    """

    x0: np.ndarray
    p: float
    parameter: str
    parameters: dict
    period_k: int
    period: float
    multipliers: np.ndarray
    floquet_vectors: np.ndarray
    monodromy: np.ndarray
    residual_norm: float
    residual_history: tuple
    iterations: int
    status: str
    stable: bool
    stability_margin: float
    contact_signature: dict = field(default_factory=dict)
    counters: dict = field(default_factory=dict)
    autonomous: bool = False
    tolerances: dict = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def spectral_radius(self) -> float:
        """max |mu| (all multipliers)."""
        return float(np.max(np.abs(self.multipliers)))

    def to_si(self, model) -> tuple[np.ndarray, np.ndarray]:
        """Initial (q [m], v [m/s]) of a gear orbit (absolute q, SI velocity)."""
        if "mesh_frequency" not in self.parameters:
            raise ValueError("to_si: not a gear orbit (no mesh_frequency parameter)")
        return model.from_kernel_state(self.x0, self.parameters["mesh_frequency"])


class ShootingSystem:
    """F(x, p) = P(x; p) - x and F_x = M - I of a flow map, one-point cache.

    ``residual(x, p)`` and ``jacobian(x, p)`` at the same point cost one flow
    evaluation with the monodromy (for a continuation engine). ``evaluate``
    returns everything: ``(F, M or None, info)``.
    """

    def __init__(self, flowmap: FlowMap):
        self.flowmap = flowmap
        self._key = None
        self._value = None

    def evaluate(self, x, p, with_monodromy: bool = True):
        x = np.ascontiguousarray(x, dtype=float)
        key = (x.tobytes(), float(p))
        if self._key == key and (self._value[1] is not None or not with_monodromy):
            return self._value
        x_end, M, info = self.flowmap(x, p, with_monodromy)
        val = (x_end - x, M, info)
        self._key, self._value = key, val
        return val

    def store(self, x, p, x_end, info) -> None:
        """Take ``x_end = P(x; p)`` (computed elsewhere, e.g. with dense output) as the
        cached plain evaluation at (x, p)."""
        x = np.ascontiguousarray(x, dtype=float)
        self._key, self._value = (x.tobytes(), float(p)), (x_end - x, None, info)

    def residual(self, x, p) -> np.ndarray:
        F, _, info = self.evaluate(x, p, with_monodromy=True)
        if not info.ok:
            raise FloatingPointError(f"flow map failed: {info.message}")
        return F

    def jacobian(self, x, p) -> np.ndarray:
        _, M, info = self.evaluate(x, p, with_monodromy=True)
        if not info.ok:
            raise FloatingPointError(f"flow map failed: {info.message}")
        return M - np.eye(M.shape[0])

    def monodromy(self, x, p) -> np.ndarray:
        return self.jacobian(x, p) + np.eye(self.flowmap.n)


def _norm(v) -> float:
    return float(np.linalg.norm(v))


def _refresh(sys: ShootingSystem, x, p, eye) -> np.ndarray:
    """M - I from a fresh monodromy at x (raises nothing: NaN when the flow fails)."""
    _, M, info = sys.evaluate(x, p, with_monodromy=True)
    return M - eye if info.ok else np.full_like(eye, np.nan)


def find_periodic_orbit(flowmap: FlowMap, x0, p: float,
                        options: ShootingOptions | None = None) -> PeriodicOrbit:
    """Newton shooting for the periodic orbit through (near) x0 at parameter p.

    Parameters
    ----------
    flowmap : FlowMap
        :class:`~gearbif.periodic.flowmap.GearFlowMap` or
        :class:`~gearbif.periodic.flowmap.OdeFlowMap`.
    x0 : (n,) array
        Initial guess (e.g. the end state of a transient simulation).
    p : float
        Parameter value.
    options : ShootingOptions

    Returns
    -------
    PeriodicOrbit
        ``status == "converged"`` on success; otherwise the last iterate with
        ``"not converged: <reason>"`` (maximum iterations, diverged, line
        search failed, stagnated, singular Jacobian, integrator failure). Multipliers are
        those of the returned x0 (NaN when no monodromy is available).
    """
    opts = options or ShootingOptions()
    if flowmap.autonomous:
        raise NotImplementedError("find_periodic_orbit: autonomous systems need a phase "
                                  "condition and the period as unknown: use "
                                  "gearbif.periodic.find_limit_cycle")
    sys = ShootingSystem(flowmap)
    before = flowmap.counters.snapshot()
    wall = time.perf_counter()
    n = flowmap.n
    eye = np.eye(n)
    x = np.ascontiguousarray(x0, dtype=float).copy()
    if x.shape != (n,):
        raise ValueError(f"x0: expected shape ({n},), got {x.shape}")
    scale = float(flowmap.state_scale)

    def threshold(xv):
        return opts.tol * max(_norm(xv), scale)

    reuse = opts.jacobian != "newton"
    F, M, info = sys.evaluate(x, p)
    A = None if M is None else M - eye      # the Newton matrix; fresh: at the current x
    fresh = True
    history = []
    status = None
    iterations = 0
    relaxations = 0
    refreshes = 0
    if not info.ok:
        status = f"not converged: integrator failure ({info.message})"
    else:
        r = _norm(F)
        r0 = r
        history.append(r)
        while True:
            if r <= threshold(x):
                status = "converged"
                break
            if iterations >= opts.max_iter:
                status = f"not converged: maximum iterations ({opts.max_iter}) reached"
                break
            try:
                d = np.linalg.solve(A, -F)
            except np.linalg.LinAlgError:
                d = np.full(n, np.nan)
            if not np.all(np.isfinite(d)):
                if not fresh:
                    A, fresh = _refresh(sys, x, p, eye), True
                    refreshes += 1
                    continue
                status = "not converged: singular Jacobian M - I (a multiplier at +1)"
                break
            lam = 1.0
            accepted = False
            last_fail = None
            for _ in range(opts.max_halvings + 1):
                xt = x + lam * d
                Ft, Mt, it = sys.evaluate(xt, p, with_monodromy=not reuse)
                if it.ok:
                    rt = _norm(Ft)
                    if not opts.line_search or rt <= (1.0 - opts.armijo * lam) * r \
                            or rt <= threshold(xt):
                        accepted = True
                        break
                else:
                    last_fail = it.message
                    if not opts.line_search:
                        break
                lam *= 0.5
            if not accepted and not fresh:
                # a reused Jacobian may be what failed: retry from x with a fresh one
                A, fresh = _refresh(sys, x, p, eye), True
                refreshes += 1
                continue
            iterations += 1
            if not accepted and relaxations < opts.max_relaxations and opts.relaxation_periods > 0 \
                    and r > 1e3 * threshold(x):
                relaxations += 1
                xr, ok = x, True
                for _ in range(opts.relaxation_periods):
                    xr, _, ir = flowmap(xr, p, False)
                    if not ir.ok:
                        ok = False
                        break
                if ok:
                    Ft, Mt, it = sys.evaluate(xr, p)
                    if it.ok:
                        xt, rt, accepted = xr, _norm(Ft), True
            if not accepted:
                if last_fail is not None and not opts.line_search:
                    status = f"not converged: integrator failure ({last_fail})"
                elif r <= 1e3 * threshold(x):
                    status = (f"not converged: stagnated at residual {r:.3g} (integration "
                              f"noise: tighten the flow map's rtol or loosen tol)")
                else:
                    status = "not converged: line search failed" + (
                        f" (integrator: {last_fail})" if last_fail is not None else "")
                break
            if Mt is not None:
                A, fresh = Mt - eye, True
            elif opts.jacobian == "broyden":
                # good Broyden: A += (dF - A dx) dx^T / (dx^T dx)
                dx = xt - x
                A = A + np.outer(Ft - F - A @ dx, dx / float(dx @ dx))
                fresh = False
            else:
                fresh = False
            if reuse and rt > opts.refresh_ratio * r and rt > threshold(xt):
                A, fresh = _refresh(sys, xt, p, eye), True      # slow: fresh monodromy
                refreshes += 1
            x, F, M, info, r = xt, Ft, Mt, it, rt
            history.append(r)
            if not math.isfinite(r) or r > opts.divergence_factor * max(r0, threshold(x)):
                status = "not converged: diverged"
                break
    if M is None and info.ok:
        # the multipliers are those of the returned x0: a fresh monodromy there
        F, M, info = sys.evaluate(x, p, with_monodromy=True)
    counters = flowmap.counters.since(before)
    counters["newton_seconds"] = time.perf_counter() - wall
    counters["relaxations"] = relaxations
    counters["jacobian_refreshes"] = refreshes
    if M is not None and np.all(np.isfinite(M)):
        mu, vec = floquet(M)
        margin = stability_margin(mu, flowmap.autonomous)
        stable = status == "converged" and margin > opts.stability_tol
    else:
        mu = np.full(n, np.nan + 0j)
        vec = np.full((n, n), np.nan + 0j)
        M = np.full((n, n), np.nan)
        margin, stable = float("nan"), False
    sig = flowmap.contact_signature(info) if info.ok else {}
    return PeriodicOrbit(
        x0=x, p=float(p), parameter=flowmap.parameter, parameters=flowmap.parameters(p),
        period_k=flowmap.period_k, period=flowmap.period(p), multipliers=mu,
        floquet_vectors=vec, monodromy=M, residual_norm=history[-1] if history else float("nan"),
        residual_history=tuple(history), iterations=iterations, status=status, stable=bool(stable),
        stability_margin=margin, contact_signature=sig, counters=counters,
        autonomous=flowmap.autonomous, tolerances=flowmap.tolerances())
