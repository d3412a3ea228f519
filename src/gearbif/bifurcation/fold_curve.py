"""Two-parameter continuation of folds and grazings of gear orbits (mesh frequency x torque).

Fold curves
-----------
A fold of period-k orbits is a zero of the standard augmented system of
:mod:`gearbif.continuation.twoparam`, in the scaled unknowns z = (u, v, lambda_f)
with the torque as the continuation parameter:

.. math::
    F(u, \\lambda_f, \\lambda_T) = 0, \\qquad (M - I)\\, v = 0, \\qquad \\ell \\cdot v = 1,

where :math:`F = (P_k(s u; f, T) - s u)/s` is the scaled shooting residual,
:math:`f = f_0 \\lambda_f`, :math:`T = T_0 \\lambda_T` (f_0, T_0: the start fold),
:math:`F_u = M - I` comes from the monodromy and the second derivatives from
differences of monodromies (:func:`~gearbif.continuation.continue_fold`).

Grazing curves
--------------
A grazing orbit of one mesh is a period-k orbit whose grazing margin
:math:`g = \\min_\\tau (D_m \\mp b_m) / b_m` (:func:`~gearbif.periodic.grazing_margins`)
is zero, the minimally augmented system in z = (u, lambda_f):

.. math::
    F(u, \\lambda_f, \\lambda_T) = 0, \\qquad g(u, \\lambda_f, \\lambda_T) = 0,

continued in :math:`\\lambda_T` with the generic engine; its Jacobian is
:math:`[[M - I, F_{\\lambda_f}], [g_u, g_{\\lambda_f}]]` with the margin's
derivatives by central differences (the margin is the minimum of a smooth
function of time, so by the envelope theorem it is differentiable while the
minimum is unique).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..continuation import ContinuationOptions, ContinuationProblem, continuation, continue_fold
from ..integrate.simulate import as_model
from ..model.case import CaseError
from ..model.limits import check_rtol
from ..periodic import GearFlowMap, PeriodicOrbit, grazing_margins
from .orbit_branch import GearSpecialPoint
from .stops import describe_stop, physical_stop

__all__ = ["FoldCurveOptions", "FoldCurve", "fold_curve", "grazing_curve"]


@dataclass(frozen=True)
class FoldCurveOptions:
    """Options of :func:`fold_curve` and :func:`grazing_curve`.

    ``ds``, ``ds_min``, ``ds_max`` are arclengths in the engine's scaled units
    (torque relative to the start torque, state in static deflections);
    ``rtol`` is the flow map's tolerance.
    """

    ds: float = 0.02
    ds_min: float = 1e-6
    ds_max: float = 0.05
    max_steps: int = 60
    newton_tol: float = 1e-7
    newton_max_iter: int = 8
    rtol: float = 1e-9
    theta: float = 0.5
    detect_cusp: bool = False
    fd_rel_step: float = 1e-5

    def __post_init__(self):
        for name in ("ds", "ds_min", "ds_max", "newton_tol", "rtol", "fd_rel_step"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) \
                    or not (math.isfinite(v) and v > 0):
                raise CaseError(f"options.{name}: must be a positive finite number, got {v!r}")
        if not self.ds_min <= self.ds <= self.ds_max:
            raise CaseError("options.ds: must satisfy ds_min <= ds <= ds_max")
        check_rtol(self.rtol, "options.rtol")
        for name in ("max_steps", "newton_max_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise CaseError(f"options.{name}: must be an integer >= 1, got {v!r}")

    def engine_options(self, direction: int) -> ContinuationOptions:
        return ContinuationOptions(ds=self.ds, ds_min=self.ds_min, ds_max=self.ds_max,
                                   max_steps=self.max_steps, direction=direction,
                                   newton_tol=self.newton_tol,
                                   newton_max_iter=self.newton_max_iter, theta=self.theta,
                                   detect_bifurcations=False)


@dataclass(frozen=True)
class FoldCurve:
    """A curve of folds (or grazings) in the (mesh frequency, torque) plane.

    Attributes
    ----------
    case_name : str
    kind : ``"fold"`` or ``"grazing"``; ``mesh``, ``side`` for grazing.
    period_k : period of the orbits [mesh periods].
    mesh_frequency_hz, torque : (m,) the curve [Hz], [N m].
    states : (m, 2n) kernel states of the orbits on the curve.
    turning_points : tuple of (mesh_frequency_hz, torque): extrema of the torque
        along the curve (for folds: cusps, where two fold curves meet).
    status, stop_reason : how the run ended (engine statuses), the reason in physical units
        (e.g. ``stopped after 60 steps at 1300 N m (1852.1 Hz) (raise options.max_steps)``).
    counters : flows, monodromies, seconds.
    engine_branch : the engine Branch (scaled units).
    """

    case_name: str
    kind: str
    period_k: int
    mesh_frequency_hz: np.ndarray
    torque: np.ndarray
    states: np.ndarray
    turning_points: tuple
    status: str
    stop_reason: str
    mesh: str | None = None
    side: str | None = None
    counters: dict = field(default_factory=dict)
    engine_branch: object = None
    stop: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.torque.size)

    def stop_message(self, names: dict | None = None) -> str:
        """:attr:`stop_reason` naming the options as the caller does (see ``describe_stop``)."""
        return describe_stop(self.stop, names) if self.stop else self.stop_reason

    def frequency_at(self, torque: float) -> float:
        """Mesh frequency of the curve at ``torque`` (linear interpolation; nan outside)."""
        T, f = self.torque, self.mesh_frequency_hz
        for i in range(len(T) - 1):
            lo, hi = sorted((T[i], T[i + 1]))
            if lo <= torque <= hi and hi > lo:
                w = (torque - T[i]) / (T[i + 1] - T[i])
                return float(f[i] + w * (f[i + 1] - f[i]))
        hits = np.flatnonzero(T == torque)
        return float(f[hits[0]]) if hits.size else math.nan

    def to_dict(self) -> dict:
        return {"case": self.case_name, "kind": self.kind, "mesh": self.mesh, "side": self.side,
                "period": self.period_k, "status": self.status, "stop_reason": self.stop_reason,
                "mesh_frequency_hz": [float(v) for v in self.mesh_frequency_hz],
                "torque": [float(v) for v in self.torque],
                "turning_points": [{"mesh_frequency_hz": float(a), "torque": float(b)}
                                   for a, b in self.turning_points],
                "counters": self.counters}


class _PlaneFlowMap(GearFlowMap):
    """Gear flow map with p = (f_m [Hz], T [N m])."""

    def frequency_and_torque(self, p) -> tuple[float, float]:
        return float(p[0]), float(p[1])


class _PlaneShooting:
    """Scaled residual, Jacobian and parameter derivatives in (u, lambda_f, lambda_T)."""

    def __init__(self, model, period_k: int, f_ref: float, T_ref: float, rtol: float,
                 fd_rel_step: float):
        self.model = model
        self.flowmap = _PlaneFlowMap(model, period_k, "mesh_frequency", {"torque": T_ref},
                                     rtol=rtol)
        self.scale = float(self.flowmap.state_scale)
        self.f_ref, self.T_ref = float(f_ref), float(T_ref)
        self.period_k = int(period_k)
        self.step = float(fd_rel_step)
        self._key = None
        self._val = None

    def physical(self, l1, l2) -> tuple[float, float]:
        return float(l1) * self.f_ref, float(l2) * self.T_ref

    def flow(self, u, l1, l2, with_monodromy: bool):
        x = np.ascontiguousarray(u, dtype=float) * self.scale
        key = (x.tobytes(), float(l1), float(l2))
        if self._key == key and (self._val[1] is not None or not with_monodromy):
            return self._val
        x_end, M, info = self.flowmap(x, self.physical(l1, l2), with_monodromy)
        if not info.ok:
            raise FloatingPointError(f"flow map failed: {info.message}")
        self._key, self._val = key, (x_end, M, x)
        return self._val

    def residual(self, u, l1, l2):
        x_end, _, x = self.flow(u, l1, l2, True)
        return (x_end - x) / self.scale

    def jacobian(self, u, l1, l2):
        _, M, _ = self.flow(u, l1, l2, True)
        return M - np.eye(M.shape[0])

    def _dp(self, u, l1, l2, which: int):
        lam = (l1, l2)
        h = self.step * max(1.0, abs(lam[which]))
        ends = []
        for sgn in (1.0, -1.0):
            q = list(lam)
            q[which] += sgn * h
            x = np.ascontiguousarray(u, dtype=float) * self.scale
            x_end, _, info = self.flowmap(x, self.physical(*q), False)
            if not info.ok:
                raise FloatingPointError(f"flow map failed: {info.message}")
            ends.append(x_end)
        return (ends[0] - ends[1]) / (2.0 * h * self.scale)

    def dfdp1(self, u, l1, l2):
        return self._dp(u, l1, l2, 0)

    def dfdp2(self, u, l1, l2):
        return self._dp(u, l1, l2, 1)

    def margin(self, u, l1, l2, mesh: int, side: str) -> float:
        f, T = self.physical(l1, l2)
        x = np.ascontiguousarray(u, dtype=float) * self.scale
        orbit = _orbit_stub(x, f, T, self.period_k, self.flowmap.tolerances())
        gm = grazing_margins(self.model, orbit)
        gm.require_success("grazing margin")
        b = gm.half_backlash[mesh]
        value = gm.loss[mesh] if side == "contact_loss" else gm.back[mesh]
        return float(value / b)


def _orbit_stub(x, f, T, k, tolerances) -> PeriodicOrbit:
    """A PeriodicOrbit carrying only what orbit sampling needs (state, parameters, period)."""
    nan = np.full(x.size, np.nan + 0j)
    return PeriodicOrbit(x0=x, p=f, parameter="mesh_frequency",
                         parameters={"mesh_frequency": f, "torque": T}, period_k=k,
                         period=k / f, multipliers=nan, floquet_vectors=np.diag(nan),
                         monodromy=np.full((x.size, x.size), np.nan), residual_norm=math.nan,
                         residual_history=(), iterations=0, status="converged", stable=False,
                         stability_margin=math.nan, tolerances=tolerances)


def _start(case, point, torque_to, options, kind):
    model = as_model(case)
    if not isinstance(point, GearSpecialPoint):
        raise CaseError(f"{kind}: expected a GearSpecialPoint, got {type(point).__name__}")
    if point.kind != kind:
        raise CaseError(f"{kind}: the special point is a {point.kind}, not a {kind}")
    if point.x is None:
        raise CaseError(f"{kind}: the special point carries no state")
    if not (isinstance(torque_to, (int, float)) and math.isfinite(torque_to)):
        raise CaseError(f"torque_to: must be a finite number of N m, got {torque_to!r}")
    if torque_to == point.torque:
        raise CaseError("torque_to: must differ from the torque of the start point")
    opts = options or FoldCurveOptions()
    T_ref = point.torque if point.torque != 0 else 1.0
    sh = _PlaneShooting(model, point.period_k, point.mesh_frequency_hz, T_ref, opts.rtol,
                        opts.fd_rel_step)
    u0 = np.asarray(point.x, dtype=float) / sh.scale
    l2_0, l2_1 = point.torque / T_ref, torque_to / T_ref
    lo, hi = sorted((l2_0, l2_1))
    direction = 1 if l2_1 > l2_0 else -1
    return model, opts, sh, u0, l2_0, lo, hi, direction


def _curve(model, sh, branch, kind, mesh, side, wall, n_state) -> FoldCurve:
    m = branch.n_points
    l1 = branch.u[:, n_state] if m else np.empty(0)
    f = l1 * sh.f_ref
    T = branch.p * sh.T_ref
    turning = tuple((float(sp.u[n_state] * sh.f_ref), float(sp.p * sh.T_ref))
                    for sp in branch.special_points if sp.kind == "fold")
    counters = {"points": m, "continuation_steps": branch.n_steps,
                "residual_evaluations": branch.n_residual_evals,
                "jacobian_evaluations": branch.n_jacobian_evals,
                **sh.flowmap.counters.snapshot(), "seconds": time.perf_counter() - wall}
    f_last = float(f[-1]) if m else sh.f_ref     # the stop is at the last point of the curve
    stop = physical_stop(branch.stop, lambda p: (f_last, p * sh.T_ref), "torque")
    return FoldCurve(model.case.name, kind, sh.period_k, f, T,
                     branch.u[:, :sh.flowmap.n] * sh.scale if m else np.empty((0, sh.flowmap.n)),
                     turning, branch.status, describe_stop(stop), mesh, side, counters, branch,
                     stop)


def fold_curve(case, fold: GearSpecialPoint, torque_to: float, *,
               options: FoldCurveOptions | None = None) -> FoldCurve:
    """Continue a located fold of a GearBranch in the (mesh frequency, torque) plane.

    Parameters
    ----------
    case : Case, GearModel or str (the case the branch was computed on)
    fold : GearSpecialPoint of kind ``"fold"`` (e.g. ``branch.specials("fold")[0]``)
    torque_to : float
        The curve runs from the fold's torque towards this one [N m] (bounded by it).
    options : FoldCurveOptions

    Returns
    -------
    FoldCurve
        ``mesh_frequency_hz[i]`` is the fold frequency at ``torque[i]``.
    """
    wall = time.perf_counter()
    model, opts, sh, u0, l2_0, lo, hi, direction = _start(case, fold, torque_to, options, "fold")
    br = continue_fold(sh.residual, sh.jacobian, u0, 1.0, l2_0, opts.engine_options(direction),
                       dfdp1=sh.dfdp1, dfdp2=sh.dfdp2, p2_min=lo, p2_max=hi,
                       detect_cusp=opts.detect_cusp)
    # z = (u, v, lambda_f): lambda_f is column 2n
    return _curve(model, sh, br, "fold", None, None, wall, 2 * sh.flowmap.n)


def grazing_curve(case, grazing: GearSpecialPoint, torque_to: float, *,
                  options: FoldCurveOptions | None = None) -> FoldCurve:
    """Continue a located grazing of a GearBranch in the (mesh frequency, torque) plane.

    The curve is where the orbit of ``grazing.mesh`` just touches its contact
    limit (``grazing.side``: contact loss or back contact).
    """
    wall = time.perf_counter()
    model, opts, sh, u0, l2_0, lo, hi, direction = _start(case, grazing, torque_to, options,
                                                          "grazing")
    if grazing.mesh not in model.mesh_names:
        raise CaseError(f"grazing.mesh: unknown mesh {grazing.mesh!r}")
    mesh = model.mesh_names.index(grazing.mesh)
    side = grazing.side
    n = sh.flowmap.n
    eps = opts.fd_rel_step

    def g(z, l2):
        return sh.margin(z[:n], z[n], l2, mesh, side)

    def residual(z, l2):
        return np.concatenate([sh.residual(z[:n], z[n], l2), [g(z, l2)]])

    def jacobian(z, l2):
        u, l1 = z[:n], z[n]
        out = np.empty((n + 1, n + 1))
        out[:n, :n] = sh.jacobian(u, l1, l2)
        out[:n, n] = sh.dfdp1(u, l1, l2)
        for j in range(n + 1):
            h = eps * max(1.0, abs(z[j]))
            zp, zm = z.copy(), z.copy()
            zp[j] += h
            zm[j] -= h
            out[n, j] = (g(zp, l2) - g(zm, l2)) / (2.0 * h)
        return out

    def dfdp(z, l2):
        h = eps * max(1.0, abs(l2))
        return np.concatenate([sh.dfdp2(z[:n], z[n], l2),
                               [(g(z, l2 + h) - g(z, l2 - h)) / (2.0 * h)]])

    problem = ContinuationProblem(residual=residual, jacobian=jacobian, dfdp=dfdp,
                                  p_min=lo, p_max=hi, name="grazing curve")
    z0 = np.concatenate([u0, [1.0]])
    br = continuation(problem, z0, l2_0, opts.engine_options(direction))
    return _curve(model, sh, br, "grazing", grazing.mesh, side, wall, n)
