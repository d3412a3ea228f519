"""Branches of periodic orbits of user systems, in the user's parameter units.

:func:`continue_system` follows the period-k orbits of a forced user system
(:mod:`gearbif.systems`) in one of its named parameters by pseudo-arclength
continuation of the shooting residual (:class:`~gearbif.bifurcation.orbit_problem.OrbitProblem`
on :class:`~gearbif.periodic.system_flowmap.SystemFlowMap`). The engine's
parameter is :math:`\\lambda = p / p_{ref}` with ``p_ref = 1`` by default, so
the engine branch is in the user's units too; :class:`SystemBranch` always
reports p in the user's units (``p = p_ref * lambda``) whatever ``p_ref``.

Special points are the engine's: folds (a multiplier through +1, located on
the tangent), period doublings (-1), Neimark-Sacker (a complex pair through
the unit circle), each with its parameter value in user units.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .._version import __version__
from ..continuation import Branch, ContinuationOptions, continuation
from ..model.case import CaseError
from ..periodic import ShootingOptions, find_periodic_orbit
from ..periodic.system_flowmap import SystemFlowMap
from ..systems import CompiledSystem, System, compile_system
from .orbit_problem import OrbitProblem

__all__ = ["SystemBranchOptions", "SystemSpecialPoint", "SystemBranch", "continue_system",
           "system_orbit"]


@dataclass(frozen=True)
class SystemBranchOptions:
    """How a user-system branch is computed.

    ``ds``, ``ds_min``, ``ds_max`` are arclength steps in the engine's units
    (state over ``state_scale``, parameter over ``p_ref``); ``rtol``/``atol``
    the flow map's tolerances; ``method`` the Runge-Kutta pair.
    """

    ds: float = 0.02
    ds_min: float = 1e-6
    ds_max: float = 0.1
    max_steps: int = 400
    newton_tol: float = 1e-9
    newton_max_iter: int = 8
    rtol: float = 1e-10
    atol: float = 1e-12
    method: str = "dp5"
    p_ref: float = 1.0
    state_scale: float = 1.0
    theta: float = 0.5

    def __post_init__(self):
        for name in ("ds", "ds_min", "ds_max", "newton_tol", "rtol", "atol", "state_scale"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise CaseError(f"options.{name}: must be a positive finite number, got {v!r}")
        if not self.ds_min <= self.ds <= self.ds_max:
            raise CaseError(f"options.ds: must satisfy ds_min <= ds <= ds_max, got "
                            f"{self.ds_min:g}, {self.ds:g}, {self.ds_max:g}")
        for name in ("max_steps", "newton_max_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise CaseError(f"options.{name}: must be an integer >= 1, got {v!r}")
        if not (isinstance(self.p_ref, (int, float)) and math.isfinite(self.p_ref)
                and self.p_ref != 0):
            raise CaseError(f"options.p_ref: must be a finite non-zero number, got {self.p_ref!r}")
        if not (0 < self.theta < 1):
            raise CaseError(f"options.theta: must be in (0, 1), got {self.theta!r}")

    def engine_options(self, direction: int) -> ContinuationOptions:
        return ContinuationOptions(ds=self.ds, ds_min=self.ds_min, ds_max=self.ds_max,
                                   max_steps=self.max_steps, direction=direction,
                                   newton_tol=self.newton_tol,
                                   newton_max_iter=self.newton_max_iter, theta=self.theta)

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class SystemSpecialPoint:
    """A special point of a user-system branch (parameter in user units).

    ``kind``: ``"fold"``, ``"period_doubling"``, ``"neimark_sacker"``,
    ``"branch_point"``; ``x`` the orbit's start state; ``multiplier`` the
    critical Floquet multiplier (None when unknown); ``bracket`` the final
    parameter bracket of its location; ``located`` whether it converged.
    """

    kind: str
    p: float
    x: np.ndarray
    multiplier: complex | None
    bracket: tuple[float, float]
    located: bool
    index: int

    def to_dict(self) -> dict:
        mu = self.multiplier
        return {"kind": self.kind, "p": float(self.p), "x": [float(v) for v in self.x],
                "multiplier": None if mu is None else [float(mu.real), float(mu.imag)],
                "bracket": [float(b) for b in self.bracket], "located": bool(self.located),
                "index": int(self.index)}


@dataclass(frozen=True)
class SystemBranch:
    """A branch of period-k orbits of a user system, in the user's units.

    Attributes
    ----------
    system : str
        The system's name; ``source_hash`` its generated module's hash.
    parameter, unit : str
        The continuation parameter and its unit ('' when not given).
    parameters : dict
        The fixed parameters (user units).
    p : (m,) the parameter along the branch [user units].
    x : (m, n) the orbits' start states; ``amplitude`` (m,) max-norm of x
        (a cheap orbit measure).
    multipliers : (m, n) complex Floquet multipliers; ``stable`` (m,) bool.
    special_points : tuple of SystemSpecialPoint
    status, stop_reason : how the run ended (the engine's).
    counters : dict, cost; ``options`` the SystemBranchOptions as a dict;
    ``gearbif_version``; ``engine`` the engine's Branch (lambda = p / p_ref).
    """

    system: str
    source_hash: str
    parameter: str
    unit: str
    parameters: dict
    period_k: int
    p: np.ndarray
    x: np.ndarray
    multipliers: np.ndarray
    stable: np.ndarray
    special_points: tuple
    status: str
    stop_reason: str
    counters: dict
    options: dict
    gearbif_version: str = __version__
    engine: Branch | None = field(default=None, repr=False)

    @property
    def folds(self) -> list[float]:
        """Parameter values of the located folds, ascending [user units]."""
        return sorted(float(sp.p) for sp in self.special_points if sp.kind == "fold")

    def points(self, kind: str) -> list[SystemSpecialPoint]:
        """The special points of one kind, in branch order."""
        return [sp for sp in self.special_points if sp.kind == kind]

    def to_dict(self) -> dict:
        """JSON-compatible summary with provenance (system, hash, options, version)."""
        return {"system": self.system, "source_hash": self.source_hash,
                "parameter": self.parameter, "unit": self.unit, "parameters": self.parameters,
                "period": self.period_k, "status": self.status, "stop_reason": self.stop_reason,
                "p": [float(v) for v in self.p],
                "stable": [bool(s) for s in self.stable],
                "special_points": [sp.to_dict() for sp in self.special_points],
                "counters": self.counters, "options": self.options,
                "gearbif_version": self.gearbif_version}


def _special_point(prob: OrbitProblem, sp) -> SystemSpecialPoint:
    data = sp.data if isinstance(sp.data, dict) else {}
    mult = data.get("multiplier")
    if sp.kind == "fold":
        try:
            mu = np.asarray(prob.monitor(sp.u, sp.p)["multipliers"])
            mult = complex(mu[int(np.argmin(np.abs(mu - 1.0)))])
        except Exception:  # the point is still reported, without its multiplier
            mult = None
    return SystemSpecialPoint(kind=sp.kind, p=prob.physical(sp.p),
                              x=np.asarray(sp.u, dtype=float) * prob.scale,
                              multiplier=None if mult is None else complex(mult),
                              bracket=tuple(prob.physical(b) for b in sp.bracket),
                              located=bool(sp.located), index=int(sp.index))


def _check_number(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
            or not math.isfinite(v):
        raise CaseError(f"{name}: must be a finite number, got {v!r}")
    return float(v)


def system_orbit(system: System | CompiledSystem, parameter: str, value: float, *,
                 values: dict | None = None, x0=None, period_k: int = 1, t0: float = 0.0,
                 rtol: float = 1e-11, atol: float = 1e-13, method: str = "dp5",
                 state_scale: float = 1.0, shooting: ShootingOptions | None = None):
    """A period-k orbit of a forced user system at ``parameter = value`` by shooting.

    Newton from ``x0`` (default zeros) with relaxation (plain periods, which approach a
    stable orbit) when it stalls: ``ShootingOptions(tol=1e-10, relaxation_periods=50,
    max_iter=40)`` unless ``shooting`` is given. Returns ``(flowmap, PeriodicOrbit)``;
    the orbit's ``status`` says whether it converged.
    """
    csys = system if isinstance(system, CompiledSystem) else compile_system(system)
    fm = SystemFlowMap(csys, parameter, values, period_k=period_k, t0=t0, rtol=rtol, atol=atol,
                       state_scale=state_scale, method=method)
    guess = np.zeros(csys.n) if x0 is None else np.asarray(x0, dtype=float)
    orbit = find_periodic_orbit(fm, guess, _check_number(parameter, value),
                                shooting or ShootingOptions(tol=1e-10, relaxation_periods=50,
                                                            max_iter=40))
    return fm, orbit


def continue_system(system: System | CompiledSystem, parameter: str, p_from: float,
                    p_to: float, *, values: dict | None = None, x0=None, period_k: int = 1,
                    t0: float = 0.0, options: SystemBranchOptions | None = None,
                    shooting: ShootingOptions | None = None, progress=None) -> SystemBranch:
    """Follow the period-k orbits of a forced user system from ``p_from`` towards ``p_to``.

    Parameters
    ----------
    system : System or CompiledSystem
    parameter : str
        Name of the continuation parameter (user units).
    p_from, p_to : float
        Start and bound of the parameter range (the branch may fold back).
    values : dict, optional
        Values of the other parameters (default: the system's).
    x0 : (n,) initial guess of the orbit's start state (default zeros); the
        start orbit is found by :func:`system_orbit` (shooting with relaxation).
    period_k, t0 : the orbits' period in forcing periods, the section's phase.
    options : SystemBranchOptions; shooting : ShootingOptions of the start orbit.
    progress : callable ``(step, u, lambda, ds)`` passed to the engine.
    """
    wall = time.perf_counter()
    csys = system if isinstance(system, CompiledSystem) else compile_system(system)
    opts = options or SystemBranchOptions()
    p_from = _check_number("from", p_from)
    p_to = _check_number("to", p_to)
    if p_from == p_to:
        raise CaseError("from/to: the parameter range is empty")
    fm, start = system_orbit(csys, parameter, p_from, values=values, x0=x0, period_k=period_k,
                             t0=t0, rtol=opts.rtol, atol=opts.atol, method=opts.method,
                             state_scale=opts.state_scale, shooting=shooting)
    prob = OrbitProblem(fm, opts.p_ref, name=f"period-{period_k} orbits of {csys.system.name}")
    fixed = {k: v for k, v in fm.parameters(p_from).items() if k != parameter}
    unit = csys.system.units.get(parameter, "")
    if not start.converged:
        e = np.empty(0)
        return SystemBranch(csys.system.name, csys.source_hash, parameter, unit, fixed,
                            int(period_k), e, np.empty((0, csys.n)), np.empty((0, csys.n), complex),
                            np.empty(0, bool), (), "start_failed",
                            f"start orbit not found at {parameter} = {p_from:g}: {start.status}",
                            {"seconds": time.perf_counter() - wall}, opts.to_dict())
    direction = 1 if (p_to - p_from) / opts.p_ref > 0 else -1
    br = continuation(prob.problem(p_from, p_to), start.x0 / prob.scale, prob.scaled(p_from),
                      opts.engine_options(direction), progress=progress)
    m = len(br.p)
    mus = (np.asarray(br.monitor["multipliers"]) if m and "multipliers" in br.monitor
           else np.full((m, csys.n), np.nan, complex))
    stable = (np.asarray(br.stable, dtype=bool) if br.stable is not None
              else np.max(np.abs(mus), axis=1) < 1.0)
    counters = {"points": m, "continuation_steps": br.n_steps,
                "continuation_rejected": br.n_rejected, **prob.cost(),
                "seconds": time.perf_counter() - wall}
    return SystemBranch(csys.system.name, csys.source_hash, parameter, unit, fixed,
                        int(period_k), np.asarray(br.p, dtype=float) * opts.p_ref,
                        np.asarray(br.u, dtype=float) * prob.scale, mus, stable,
                        tuple(_special_point(prob, sp) for sp in br.special_points),
                        br.status, br.stop_reason, counters, opts.to_dict(), engine=br)
