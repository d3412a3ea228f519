"""Continuation of gear periodic orbits in mesh frequency or sun torque.

The generic engine (:mod:`gearbif.continuation`) continues zeros of
``F(u, p) = (phi_k(x; p) - x) / s`` with ``x = s u`` the kernel state on the
orbit at tau = 0 (s: the static mesh deflection, so u is O(1)) and ``p`` the
parameter divided by its value at the start (also O(1)). The Jacobian is
``M - I`` from the monodromy (variational equations with saltation); dF/dp a
forward difference of flows. The problem, its monitor and its test functions
are :class:`~gearbif.bifurcation.gear_problem.GearOrbitProblem`.

Every point is monitored for

- its Floquet multipliers (fold = tangent turning point, period doubling,
  Neimark-Sacker are the engine's events on them);
- its RMS of ``sun.u`` (mean removed) over the orbit;
- the grazing margins: per mesh ``min (D - b)/b`` (contact loss starts or
  ends where it changes sign) and ``min (D + b)/b`` (back-side impacts start
  or end) — user test functions of the engine, located by bracketing.

A change of the orbit's contact signature is not a stop: the flow map is
continuous across grazing, and the corrector goes straight through.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..continuation import ContinuationOptions, continuation
from ..integrate.flow import check_var_basis
from ..integrate.simulate import as_model
from ..model.case import CaseError
from ..model.limits import check_rtol
from ..periodic import PeriodicOrbit, gear_periodic_orbit
from .gear_problem import PARAMETERS, GearOrbitProblem
from .stops import describe_stop, physical_stop

__all__ = ["OrbitContinuationOptions", "GearSpecialPoint", "GearBranch", "GearOrbitProblem",
           "continue_orbits", "gear_branch", "SPECIAL_POINT_KINDS", "VERTICAL_TANGENT",
           "REFERENCE_PATHS"]

VERTICAL_TANGENT = 1e-6
"""|t_p| of the unit tangent below which a branch counts as vertical (see GearSpecialPoint)."""

SPECIAL_POINT_KINDS = ("fold", "period_doubling", "neimark_sacker", "grazing", "branch_point")
"""Kinds of :class:`GearSpecialPoint`: the engine's multiplier events, fold, and grazing
(a sign change of a grazing margin). ``branch_point`` is a real multiplier through +1
away from a fold (symmetry-breaking pitchfork or transcritical point)."""

_PREVIOUS_PATH = {"predictor": "tangent", "extrapolate_derivatives": False,
                  "locate_method": "regula_falsi", "reuse_margin_brackets": False,
                  "monitor_with_residual": False, "var_basis": "physical"}
REFERENCE_PATHS = {"previous": _PREVIOUS_PATH,
                   "former": {**_PREVIOUS_PATH, "monodromy_rtol": None,
                              "dfdp_difference": "central"}}
"""Options of :class:`OrbitContinuationOptions` that trace a branch the earlier ways, for
comparisons of speed and results: ``"previous"`` (split monodromy, forward dF/df; tangent
predictor, the last point's derivatives, regula falsi location, two integrations per
grazing-margin evaluation, a separate integration of the monitor, the monodromy's
columns in the state's coordinates) and ``"former"``
(the same with the monodromy integrated with the state and a central dF/df)."""


@dataclass(frozen=True)
class OrbitContinuationOptions:
    """Options of a gear orbit branch (wraps the engine's ContinuationOptions).

    ``ds``, ``ds_min`` and ``ds_max`` are in the engine's scaled units (state in
    static deflections, parameter relative to its start value); ``rtol`` is the
    flow map's tolerance; ``samples_per_period`` the monitor's sampling;
    ``grazing`` switches the grazing test functions on. ``jacobian_update``
    is the correctors' use of the monodromy (:class:`~gearbif.continuation.
    ContinuationOptions`): ``"broyden"`` (default) and ``"chord"`` reuse the
    monodromy of the previous point and integrate plain periods for the
    residuals, ``"newton"`` integrates the monodromy at every iterate. Every
    accepted point gets a fresh monodromy either way (its tangent and
    multipliers). ``monodromy_rtol``: tolerance of the monodromy pass
    (:class:`~gearbif.periodic.GearFlowMap`; residuals and orbit samples stay
    at ``rtol``); None integrates the monodromy with the state at ``rtol``
    (one joint pass: slower, kept selectable for comparison). ``var_basis``: the
    coordinates of the monodromy's columns (:class:`~gearbif.periodic.GearFlowMap`):
    ``"auto"`` (default) the modes of the mean-stiffness model where the model
    has them (the same monodromy up to rounding, its Jacobian products about 0.6
    times as costly), ``"physical"`` the state's.
    ``dfdp_difference``: dF/df of the tangent by a ``"forward"`` difference
    (one flow: F at the point is its corrector's last residual) or a
    ``"central"`` one (two flows; the former default). ``predictor``,
    ``locate_method`` and ``extrapolate_derivatives`` are those of
    :class:`~gearbif.continuation.ContinuationOptions`; the defaults (cubic
    Hermite predictor, derivatives extrapolated to the predicted point,
    location by inverse quadratic interpolation with Hermite guesses) need
    fewer flows per point than the former ``"tangent"``, ``False`` and
    ``"regula_falsi"`` and find the same special points within the location
    tolerance. ``reuse_margin_brackets``: sample the grazing margins'
    refinement brackets of the last orbit with the coarse samples
    (:mod:`gearbif.periodic.grazing`: one integration per margin evaluation
    instead of two when the minima stay near the same samples; the margins
    are the same either way). ``monitor_with_residual``: the residual at an
    iterate the corrector expects to converge is integrated with the monitor's
    samples (orbit samples, margins and brackets), so that the monitor at the
    solution integrates nothing (same samples either way).
    """

    ds: float = 0.01
    ds_min: float = 1e-6
    ds_max: float = 0.05
    max_steps: int = 400
    newton_tol: float = 1e-8
    newton_max_iter: int = 8
    rtol: float = 1e-9
    samples_per_period: int = 64
    grazing: bool = True
    theta: float = 0.5
    jacobian_update: str = "broyden"
    monodromy_rtol: float | None = 1e-7
    predictor: str = "hermite"
    dfdp_difference: str = "forward"
    locate_method: str = "interpolation"
    extrapolate_derivatives: bool = True
    reuse_margin_brackets: bool = True
    monitor_with_residual: bool = True
    var_basis: str = "auto"

    def __post_init__(self):
        for name in ("ds", "ds_min", "ds_max", "newton_tol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise CaseError(f"options.{name}: must be a positive finite number, got {v!r}")
        if not self.ds_min <= self.ds <= self.ds_max:
            raise CaseError(f"options.ds: must satisfy ds_min <= ds <= ds_max, got "
                            f"{self.ds_min:g}, {self.ds:g}, {self.ds_max:g}")
        for name in ("max_steps", "newton_max_iter", "samples_per_period"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise CaseError(f"options.{name}: must be an integer >= 1, got {v!r}")
        check_rtol(self.rtol, "options.rtol")
        if self.monodromy_rtol is not None:
            check_rtol(self.monodromy_rtol, "options.monodromy_rtol")
            if self.monodromy_rtol < self.rtol:
                raise CaseError(f"options.monodromy_rtol: must be None or >= options.rtol "
                                f"({self.rtol:g}), got {self.monodromy_rtol:g}")
        if self.predictor not in ("tangent", "secant", "hermite"):
            raise CaseError(f"options.predictor: must be 'tangent', 'secant' or 'hermite', "
                            f"got {self.predictor!r}")
        if self.dfdp_difference not in ("central", "forward"):
            raise CaseError(f"options.dfdp_difference: must be 'central' or 'forward', got "
                            f"{self.dfdp_difference!r}")
        if self.locate_method not in ("regula_falsi", "interpolation"):
            raise CaseError(f"options.locate_method: must be 'regula_falsi' or 'interpolation', "
                            f"got {self.locate_method!r}")
        check_var_basis(self.var_basis, field="options.var_basis")
        if not (0 < self.theta < 1):
            raise CaseError(f"options.theta: must be in (0, 1), got {self.theta!r}")
        if self.jacobian_update not in ("newton", "chord", "broyden"):
            raise CaseError(f"options.jacobian_update: must be 'newton', 'chord' or 'broyden', "
                            f"got {self.jacobian_update!r}")

    def engine_options(self, direction: int) -> ContinuationOptions:
        return ContinuationOptions(ds=self.ds, ds_min=self.ds_min, ds_max=self.ds_max,
                                   max_steps=self.max_steps, direction=direction,
                                   newton_tol=self.newton_tol, newton_max_iter=self.newton_max_iter,
                                   theta=self.theta, jacobian_update=self.jacobian_update,
                                   target_newton_iterations=self.target_iterations(),
                                   predictor=self.predictor, locate_method=self.locate_method,
                                   extrapolate_derivatives=self.extrapolate_derivatives)

    def target_iterations(self) -> int:
        """Corrector iterations the step adaptation aims at: 4 Newton steps, or 6 iterations
        reusing a monodromy (each costs a plain period instead of a monodromy)."""
        return 4 if self.jacobian_update == "newton" else 6

    def to_dict(self) -> dict:
        from dataclasses import asdict

        return asdict(self)


@dataclass(frozen=True)
class GearSpecialPoint:
    """A located bifurcation on a gear branch, in physical units.

    Attributes
    ----------
    kind : one of :data:`SPECIAL_POINT_KINDS`.
    mesh_frequency_hz, torque : where it is [Hz], [N m].
    bracket : final parameter bracket of the location [Hz or N m].
    rms : RMS of ``sun.u`` (mean removed) of the orbit there [m].
    mesh, side : grazing only: the mesh and ``"contact_loss"`` or ``"back_contact"``.
    multiplier : the critical Floquet multiplier (fold: the one nearest +1).
    index : the point lies between branch rows ``index`` and ``index + 1``.
    x : kernel state on the orbit there.
    period_k : period of the branch it lies on (mesh periods).
    located : the location reached its tolerance.
    unstable_before, unstable_after : multipliers outside the unit circle on
        either side (multiplier events; None otherwise).
    entering : grazing only: True if, in the direction of the branch, the orbit
        enters the regime (teeth start to separate / back contact starts), False
        if it leaves it.
    degenerate : fold or branch point on a part of the branch that is vertical
        in the parameter (:math:`|dp/ds| <` :data:`VERTICAL_TANGENT` on the three
        rows before or after it):
        there the orbits form a family at one parameter value (e.g. the
        period-2 orbits of the gear in full contact, a linear system, at a
        period doubling) and the turning point or the multiplier at +1 is that
        degeneracy (or rounding noise), not a bifurcation.
    """

    kind: str
    mesh_frequency_hz: float
    torque: float
    bracket: tuple
    rms: float
    mesh: str | None = None
    side: str | None = None
    multiplier: complex | None = None
    index: int = 0
    x: np.ndarray | None = None
    period_k: int = 1
    located: bool = True
    unstable_before: int | None = None
    unstable_after: int | None = None
    entering: bool | None = None
    degenerate: bool = False

    def label(self) -> str:
        """Short text, e.g. ``fold 1780.83 Hz`` or ``grazing ring-planet1 1780.06 Hz``."""
        name = {"period_doubling": "PD", "neimark_sacker": "NS", "branch_point": "BP"}.get(
            self.kind, self.kind)
        mesh = f" {self.mesh}" if self.mesh else ""
        return f"{name}{mesh} {self.mesh_frequency_hz:.2f} Hz"

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "mesh_frequency_hz": self.mesh_frequency_hz, "torque": self.torque,
             "bracket": [float(b) for b in self.bracket], "rms": _num(self.rms),
             "index": self.index, "period": self.period_k, "located": bool(self.located)}
        if self.mesh is not None:
            d["mesh"] = self.mesh
            d["side"] = self.side
            d["entering"] = self.entering
        if self.multiplier is not None:
            d["multiplier"] = [float(np.real(self.multiplier)), float(np.imag(self.multiplier))]
        if self.degenerate:
            d["degenerate"] = True
        if self.unstable_before is not None:
            d["unstable_before"] = int(self.unstable_before)
            d["unstable_after"] = int(self.unstable_after)
        return d


def _num(x):
    """A float for strict JSON (NaN and infinities become None)."""
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class GearBranch:
    """A branch of period-k orbits with its stability and special points (struct of arrays).

    Attributes
    ----------
    case_name, parameter ("mesh_frequency" or "torque"), period_k.
    mesh_frequency_hz, torque, rms, stable, spectral_radius : (m,) per point.
    states : (m, 2n) kernel states on the orbits (tau = 0).
    special_points : GearSpecialPoint in order along the branch.
    status, stop_reason : how the run ended (``"start_failed"`` if the start
        orbit was not found, else the engine's status), the reason in physical
        units, e.g. ``stopped after 40 steps at 4693.27 Hz (raise options.max_steps)``.
    counters : continuation steps, flows, monodromies, seconds.
    engine_branch : the engine's :class:`~gearbif.continuation.Branch` (scaled units).
    stop : the stop record in physical units (:func:`~gearbif.bifurcation.stops.physical_stop`;
        empty for branches read from files that predate it).
    """

    case_name: str
    parameter: str
    period_k: int
    mesh_frequency_hz: np.ndarray
    torque: np.ndarray
    rms: np.ndarray
    stable: np.ndarray
    spectral_radius: np.ndarray
    states: np.ndarray               # (m, 2n) kernel states on the orbits
    special_points: tuple
    status: str
    stop_reason: str
    counters: dict = field(default_factory=dict)
    engine_branch: object = None
    stop: dict = field(default_factory=dict)

    def stop_message(self, names: dict | None = None) -> str:
        """:attr:`stop_reason` with the options named as the caller calls them.

        ``names``: e.g. ``{"max_steps": "--max-steps"}``
        (:func:`~gearbif.bifurcation.stops.describe_stop`).
        """
        return describe_stop(self.stop, names) if self.stop else self.stop_reason

    @property
    def parameter_values(self) -> np.ndarray:
        return self.mesh_frequency_hz if self.parameter == "mesh_frequency" else self.torque

    @property
    def label(self) -> str:
        return f"period-{self.period_k}"

    def __len__(self) -> int:
        return int(self.mesh_frequency_hz.size)

    def specials(self, kind: str | None = None) -> tuple:
        """Special points, optionally only those of one kind."""
        return tuple(sp for sp in self.special_points if kind is None or sp.kind == kind)

    def to_dict(self) -> dict:
        return {
            "case": self.case_name, "parameter": self.parameter, "period": self.period_k,
            "status": self.status, "stop_reason": self.stop_reason, "stop": dict(self.stop),
            "branch": [{"mesh_frequency_hz": float(f), "torque": float(t), "rms": _num(r),
                        "stable": bool(s), "spectral_radius": _num(q)}
                       for f, t, r, s, q in zip(self.mesh_frequency_hz, self.torque, self.rms,
                                                self.stable, self.spectral_radius)],
            "special_points": [sp.to_dict() for sp in self.special_points],
            "counters": self.counters,
        }


def _special_point(problem: GearOrbitProblem, sp, branch=None) -> GearSpecialPoint:
    f, T = problem.frequency_and_torque(sp.p)
    bracket = tuple(problem.physical(b) for b in sp.bracket)
    data = sp.data if isinstance(sp.data, dict) else {}
    mon = data.get("monitor") or {}
    if "rms" not in mon or sp.kind == "fold":
        # folds are located without the monitor: evaluate it once at the located point
        try:
            mon = problem.monitor(sp.u, sp.p)
        except Exception:  # the point is still reported, without rms
            mon = {}
    rms = float(mon.get("rms", np.nan))
    kind, mesh, side, entering = sp.kind, None, None, None
    if kind.startswith("grazing:"):
        _, side, mesh = kind.split(":", 2)
        if branch is not None and sp.kind in branch.test_names \
                and sp.index + 1 < branch.test_values.shape[0]:
            col = branch.test_names.index(sp.kind)
            entering = bool(branch.test_values[sp.index + 1, col] < 0)
        kind = "grazing"
    degenerate = False
    if kind in ("fold", "branch_point") and branch is not None \
            and sp.index + 1 < branch.tangent.shape[0]:
        # vertical on one side: |t_p| tiny on the (up to) three rows before or after it
        tp = np.abs(branch.tangent[:, -1])
        before = tp[max(sp.index - 2, 0):sp.index + 1]
        after = tp[sp.index + 1:sp.index + 4]
        degenerate = bool(before.max() < VERTICAL_TANGENT or after.max() < VERTICAL_TANGENT)
    mult = data.get("multiplier")
    if kind == "fold" and "multipliers" in mon:
        mu = np.asarray(mon["multipliers"])
        mult = complex(mu[int(np.argmin(np.abs(mu - 1.0)))])
    return GearSpecialPoint(kind=kind, mesh_frequency_hz=f, torque=T, bracket=bracket, rms=rms,
                            mesh=mesh, side=side, multiplier=mult, index=int(sp.index),
                            x=np.asarray(sp.u) * problem.scale, period_k=problem.period_k,
                            located=bool(sp.located),
                            unstable_before=data.get("unstable_left"),
                            unstable_after=data.get("unstable_right"), entering=entering,
                            degenerate=degenerate)


def _check_range(parameter, p_from, p_to):
    for name, val in (("from", p_from), ("to", p_to)):
        if isinstance(val, bool) or not isinstance(val, (int, float, np.floating)) \
                or not (np.isfinite(val) and val > 0):
            raise CaseError(f"{name}: must be a positive finite number, got {val!r}")
    if p_from == p_to:
        raise CaseError("from/to: the parameter range is empty")
    if parameter not in PARAMETERS:
        raise CaseError(f"parameter: must be one of {PARAMETERS}, got {parameter!r}")


def continue_orbits(case, p_from: float, p_to: float, *, parameter: str = "mesh_frequency",
                    torque: float | None = None, mesh_frequency_hz: float | None = None,
                    period: int = 1, initial=None, options: OrbitContinuationOptions | None = None,
                    progress=None, p_ref: float | None = None) -> GearBranch:
    """Trace a branch of period-k orbits from ``p_from`` towards ``p_to``.

    Parameters
    ----------
    case : Case, GearModel or str
    p_from, p_to : float
        Parameter range [Hz for mesh_frequency, N m for torque]; the branch
        starts at ``p_from`` and is bounded by the range (it may fold back).
    parameter : "mesh_frequency" or "torque"
    torque, mesh_frequency_hz : float
        The fixed other quantity (torque default: the case's; the mesh
        frequency is required for torque continuation).
    period : int
        k of the period-k orbits.
    initial : PeriodicOrbit, kernel state, or None
        Start orbit (None: shooting from a transient at ``p_from``). A
        PeriodicOrbit at another parameter value is corrected at ``p_from``.
    progress : callable ``(step, u, p, ds)``, optional
        Passed to the engine (scaled units).
    p_ref : float, optional
        Reference value of the scaled parameter (default ``p_from``).

    Returns
    -------
    GearBranch
        Never raises in the middle of a branch: failures end it with a status
        and a stop reason saying what the orbit was doing.
    """
    model = as_model(case)
    opts = options or OrbitContinuationOptions()
    _check_range(parameter, p_from, p_to)
    if parameter == "mesh_frequency":
        fixed = model.case.sun_torque if torque is None else float(torque)
        f0, T0 = p_from, fixed
    else:
        if mesh_frequency_hz is None:
            raise CaseError("mesh_frequency_hz: required for torque continuation")
        fixed = float(mesh_frequency_hz)
        f0, T0 = fixed, p_from
    model.par(f0, T0)                       # validates both
    wall = time.perf_counter()
    prob = GearOrbitProblem(model, period, parameter, fixed, p_from if p_ref is None else p_ref,
                            opts)
    if isinstance(initial, PeriodicOrbit):
        start = initial
    else:
        start = gear_periodic_orbit(model, f0, T0, period=period, initial=initial,
                                    rtol=opts.rtol, monodromy_rtol=opts.monodromy_rtol,
                                    var_basis=opts.var_basis)
    if not start.converged:
        return _empty_branch(model, prob, f"start orbit not found: {start.status}", wall)
    # the kernel state does not depend on which quantity is the parameter
    u0 = start.x0 / prob.scale
    direction = 1 if p_to > p_from else -1
    branch = continuation(prob.problem(p_from, p_to), u0, prob.scaled(p_from),
                          opts.engine_options(direction), progress=progress)
    return gear_branch(model, prob, branch, wall)


def _empty_branch(model, prob, reason, wall) -> GearBranch:
    e = np.empty(0)
    return GearBranch(model.case.name, prob.parameter, prob.period_k, e, e, e, np.empty(0, bool), e,
                      np.empty((0, 2 * model.n)), (), "start_failed", reason,
                      {"seconds": time.perf_counter() - wall},
                      stop={"kind": "start_failed", "steps": 0, "detail": reason})


def gear_branch(model, prob: GearOrbitProblem, branch, wall: float | None = None) -> GearBranch:
    """The GearBranch (physical units) of an engine branch computed on ``prob``.

    ``wall``: ``time.perf_counter()`` at the start of the run (for ``counters["seconds"]``).
    """
    branch = prob.finalize(branch)
    m = len(branch.p)
    fT = np.array([prob.frequency_and_torque(p) for p in branch.p]).reshape(m, 2)
    rms = (np.asarray(branch.monitor.get("rms", np.full(m, np.nan)), dtype=float) if m
           else np.empty(0))
    if m and "multipliers" in branch.monitor:
        mus = np.asarray(branch.monitor["multipliers"])
        srad = np.max(np.abs(mus), axis=1)
    else:
        srad = np.full(m, np.nan)
    stable = branch.stable if branch.stable is not None else srad < 1.0
    sps = tuple(_special_point(prob, sp, branch) for sp in branch.special_points)
    counters = {"points": m, "continuation_steps": branch.n_steps,
                "continuation_rejected": branch.n_rejected,
                "residual_evaluations": branch.n_residual_evals,
                "jacobian_evaluations": branch.n_jacobian_evals, **prob.cost()}
    if wall is not None:
        counters["seconds"] = time.perf_counter() - wall
    stop = physical_stop(branch.stop, prob.frequency_and_torque, prob.parameter)
    return GearBranch(model.case.name, prob.parameter, prob.period_k, fT[:, 0], fT[:, 1], rms,
                      np.asarray(stable, dtype=bool), srad, np.asarray(branch.u) * prob.scale,
                      sps, branch.status, describe_stop(stop), counters, branch, stop)
