"""Flow maps: the stroboscopic map of a periodically forced system and its monodromy.

A periodic orbit of period k (k forcing periods) is a fixed point of the flow map

.. math::  P(x; p) = \\varphi_{kT}(x; p), \\qquad F(x, p) = P(x; p) - x = 0,

and the derivative of the flow map is the monodromy matrix
:math:`M = \\partial \\varphi_{kT} / \\partial x`, the solution at ``kT`` of the
variational equations :math:`\\dot V = J(t, \\varphi_t(x)) V`, :math:`V(0) = I`,
with the saltation matrix applied at every contact event (kernel
:mod:`gearbif.kernels.rk`). So :math:`F_x = M - I`: Newton (shooting) and the
continuation of periodic orbits use the same residual and Jacobian, as in
BifurcationKit.jl.

Two implementations:

* :class:`GearFlowMap` -- the gear model on :func:`gearbif.integrate.gear_flow`.
  The state is the kernel state ``x = [z, dz/dtau]`` (z = q - q_ref) and time is
  in mesh cycles tau = f_m t, so the period is exactly ``k`` for every mesh
  frequency; the continuation parameter is the mesh frequency [Hz] or the sun
  torque [N m].
* :class:`OdeFlowMap` -- any jitted system ``rhs(t, y, mode, args, out)`` on
  :func:`gearbif.integrate.generic.ode_flow` (textbook checks).

Time scaling of :class:`OdeFlowMap`: for a system forced with period T(p)
(e.g. :math:`T = 2\\pi/\\Omega`) the flow map integrates the user's equations in
their own time over :math:`[t_0, t_0 + kT(p)]`. This is the same map as the
time-scaled system :math:`dx/ds = T f(t_0 + sT, x)` over :math:`s \\in [0, k]`,
whose period is k for every p; the state keeps the user's units (velocities
per unit of t), and the monodromy (hence every multiplier) is identical.

The map is called as ``x_end, M, info = flowmap(x, p, with_monodromy)``; cost
counters accumulate on ``flowmap.counters``.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field

import numpy as np

from ..integrate.flow import (check_var_basis, default_atol, gear_flow, initial_mode,
                              static_deflection)
from ..integrate.generic import ode_flow
from ..kernels import rk
from ..model.case import CaseError
from ..model.limits import check_rtol

__all__ = ["FlowMap", "FlowInfo", "FlowCounters", "GearFlowMap", "OdeFlowMap",
           "contact_signature"]


@dataclass
class FlowCounters:
    """Accumulated cost of the flow-map evaluations (mutable tally of one flow map)."""

    flow_evaluations: int = 0
    monodromy_evaluations: int = 0
    rhs_evaluations: int = 0
    jacobian_products: int = 0
    steps: int = 0
    rejected_steps: int = 0
    events: int = 0
    seconds: float = 0.0
    monodromy_fallbacks: int = 0

    def add(self, cnt: np.ndarray, with_monodromy: bool, seconds: float) -> None:
        """Add the kernel counters ``cnt`` of one evaluation."""
        self.flow_evaluations += 1
        self.monodromy_evaluations += int(with_monodromy)
        self.rhs_evaluations += int(cnt[rk.C_NFEV])
        self.jacobian_products += int(cnt[rk.C_NJVP])
        self.steps += int(cnt[rk.C_NSTEP])
        self.rejected_steps += int(cnt[rk.C_NREJECT])
        self.events += int(cnt[rk.C_NEVENT])
        self.seconds += float(seconds)

    def snapshot(self) -> dict:
        """The counters as a plain dict."""
        return asdict(self)

    def since(self, before: dict) -> dict:
        """Counters accumulated after ``before`` (a :meth:`snapshot`)."""
        now = self.snapshot()
        return {k: now[k] - before[k] for k in now}


@dataclass(frozen=True)
class FlowInfo:
    """What one flow-map evaluation reports besides the end state.

    Attributes
    ----------
    ok : bool
        The integration reached the end of the period.
    message : str
        ``"ok"`` or the integrator's failure text.
    event_time, event_index, event_sign : np.ndarray
        Located events over the period (time in the map's time unit: mesh
        cycles for the gear), the event function index and the crossing
        direction (+1 rising, -1 falling). Empty for systems without events.
    mode_start, mode_end : np.ndarray
        Discrete state (contact state per mesh) at both ends.
    counters : dict
        Cost of this evaluation (rhs evaluations, steps, ...).
    """

    ok: bool
    message: str
    event_time: np.ndarray
    event_index: np.ndarray
    event_sign: np.ndarray
    mode_start: np.ndarray
    mode_end: np.ndarray
    counters: dict = field(default_factory=dict)


def _kernel_counts(cnt: np.ndarray) -> dict:
    return {"rhs_evaluations": int(cnt[rk.C_NFEV]), "jacobian_products": int(cnt[rk.C_NJVP]),
            "steps": int(cnt[rk.C_NSTEP]), "rejected_steps": int(cnt[rk.C_NREJECT]),
            "events": int(cnt[rk.C_NEVENT])}


def _message(ok: bool, fr) -> str:
    if ok:
        return "ok"
    if not fr.ok:
        return fr.message
    return "the integration stopped before the end of the period or the state is not finite"


class FlowMap(ABC):
    """Stroboscopic map x -> phi_{kT}(x; p) over ``period_k`` forcing periods.

    Subclasses set ``n`` (state dimension), ``period_k``, ``parameter`` (name of
    the scalar parameter p), ``autonomous`` (False: forced, the period is
    known) and ``state_scale`` (a typical state magnitude for tolerances).
    """

    n: int
    period_k: int
    parameter: str
    autonomous: bool = False
    state_scale: float = 1.0

    def __init__(self):
        self.counters = FlowCounters()

    @abstractmethod
    def __call__(self, x: np.ndarray, p: float, with_monodromy: bool = False):
        """Return ``(x_end, M or None, FlowInfo)`` for one pass of the map."""

    @abstractmethod
    def period(self, p: float) -> float:
        """Duration of ``period_k`` forcing periods in physical time [s for the gear]."""

    def parameters(self, p: float) -> dict:
        """All parameter values at p (the continuation parameter and the fixed ones)."""
        return {self.parameter: float(p)}

    def contact_signature(self, info: FlowInfo) -> dict:
        """Per-mesh count of contact changes over the period ({} without contacts)."""
        return {}

    def tolerances(self) -> dict:
        """Integration tolerances of the map (for provenance and re-integration)."""
        return {}

    def _check_state(self, x) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"state: expected shape ({self.n},), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("state: contains NaN or inf")
        return x


def contact_signature(mesh_names, event_index, event_sign) -> dict:
    """Number of contact losses and back contacts per mesh from an event log.

    Event ``2m`` is ``D_m - b_m`` (falling: drive contact lost, a
    *separation*); event ``2m + 1`` is ``D_m + b_m`` (falling: back-side
    contact begins, a *back contact*). Also counted: ``drive_contacts``
    (re-engagement on the drive side) and ``back_releases``.
    """
    out = {name: {"separations": 0, "back_contacts": 0, "drive_contacts": 0, "back_releases": 0}
           for name in mesh_names}
    for i, s in zip(np.asarray(event_index), np.asarray(event_sign)):
        m, which = divmod(int(i), 2)
        key = (("drive_contacts" if s > 0 else "separations") if which == 0
               else ("back_releases" if s > 0 else "back_contacts"))
        out[mesh_names[m]][key] += 1
    return out


class GearFlowMap(FlowMap):
    """Flow map of the gear model over ``period_k`` mesh cycles.

    Parameters
    ----------
    model : GearModel
    period_k : int
        Number of mesh periods (the orbit's period in mesh cycles).
    parameter : {"mesh_frequency", "torque"}
        Which quantity is p: the mesh frequency f_m [Hz] or the sun torque [N m].
    fixed : dict, optional
        The other quantity: ``{"torque": T}`` (default: the case's torque) or
        ``{"mesh_frequency": f}`` (required when p is the torque).
    rtol, atol : float
        Integration tolerances (atol in metres; default 1e-2 rtol times the
        static mesh deflection, :func:`gearbif.integrate.flow.default_atol`).
    monodromy_rtol : float, optional
        None (default): the monodromy is integrated with the state at ``rtol``
        (one pass, 2n variational columns on the state's steps). A float
        looser than ``rtol``: the end state comes from a plain pass at
        ``rtol`` (reused when the same (x, p) was just mapped without the
        monodromy), the monodromy from a second pass at ``monodromy_rtol``
        (atol scaled alike), whose steps are fewer (DOP853: about
        rtol^(-1/8)). The variational equations are linear, so their
        relative error follows the looser tolerance: measured on both paper
        cases, max |d mu| about 1e-5 at 1e-7 (tests/periodic/test_split_monodromy.py).
        The two passes must see the same contact events (index and direction,
        in order); otherwise (a grazing decided differently) the monodromy
        is recomputed on the joint pass at ``rtol``
        (``counters.monodromy_fallbacks``).
    var_basis : {"auto", "modal", "physical"}
        Coordinates the monodromy's columns are integrated in
        (:func:`gearbif.integrate.flow.gear_flow`): by default the modes of
        the mean-stiffness model where the model has them (a Jacobian product
        about 0.6 times as costly, the same monodromy up to rounding);
        ``"physical"`` the state's coordinates, as before.

    Notes
    -----
    The state is the kernel state ``x = [z, dz/dtau]``: ``z = q - q_ref``
    [m] and ``dz/dtau = v / f_m`` [m per mesh cycle]; tau runs over
    ``[0, period_k]`` so the period is fixed whatever f_m. The contact state at
    the start is derived from x (:func:`gearbif.integrate.flow.initial_mode`).
    The monodromy is the variational matrix from ``V0 = I`` (2n columns).
    """

    def __init__(self, model, period_k: int = 1, parameter: str = "mesh_frequency",
                 fixed: dict | None = None, *, rtol: float = 1e-10, atol: float | None = None,
                 max_steps: int = 10_000_000, max_events: int = 100_000,
                 monodromy_rtol: float | None = None, var_basis: str = "auto"):
        super().__init__()
        if not isinstance(period_k, (int, np.integer)) or isinstance(period_k, bool) or period_k < 1:
            raise CaseError(f"period: must be a positive integer number of mesh periods, got {period_k!r}")
        if parameter not in ("mesh_frequency", "torque"):
            raise CaseError(f"parameter: must be 'mesh_frequency' or 'torque', got {parameter!r}")
        fixed = dict(fixed or {})
        unknown = set(fixed) - {"mesh_frequency", "torque"} - {parameter}
        if unknown or parameter in fixed:
            raise CaseError(f"fixed: unexpected keys {sorted(unknown | ({parameter} & set(fixed)))} "
                            f"(p is '{parameter}')")
        if parameter == "torque":
            if "mesh_frequency" not in fixed:
                raise CaseError("fixed.mesh_frequency: required when the parameter is the torque")
            model.par(fixed["mesh_frequency"])       # validates
        else:
            fixed.setdefault("torque", model.case.sun_torque)
        check_rtol(rtol, "rtol")
        self.model = model
        self.n = 2 * model.n
        self.period_k = int(period_k)
        self.parameter = parameter
        self.fixed = {k: float(v) for k, v in fixed.items()}
        self.rtol = float(rtol)
        self.atol = float(atol) if atol is not None else default_atol(model, rtol)
        if monodromy_rtol is not None:
            check_rtol(monodromy_rtol, "monodromy_rtol")
            if monodromy_rtol < rtol:
                raise CaseError(f"monodromy_rtol: must be >= rtol ({rtol:g}), got "
                                f"{monodromy_rtol:g}")
        self.monodromy_rtol = None if monodromy_rtol is None else float(monodromy_rtol)
        self.var_basis = check_var_basis(var_basis, model.arrays)
        self._last_plain = None        # (key, x_end, info) of the last pass without monodromy
        self.max_steps = int(max_steps)
        self.max_events = int(max_events)
        self.state_scale = static_deflection(model)   # largest static mesh deflection [m]

    def frequency_and_torque(self, p: float) -> tuple[float, float]:
        """(f_m [Hz], T [N m]) at parameter value p."""
        if self.parameter == "mesh_frequency":
            return float(p), self.fixed["torque"]
        return self.fixed["mesh_frequency"], float(p)

    def parameters(self, p: float) -> dict:
        f, T = self.frequency_and_torque(p)
        return {"mesh_frequency": f, "torque": T}

    def args(self, p: float):
        """Kernel ``args`` at p."""
        f, T = self.frequency_and_torque(p)
        return self.model.args(f, T)

    def period(self, p: float) -> float:
        """k / f_m [s]."""
        return self.period_k / self.frequency_and_torque(p)[0]

    def tolerances(self) -> dict:
        out = {"rtol": self.rtol, "atol": self.atol}
        if self.monodromy_rtol is not None:
            out["monodromy_rtol"] = self.monodromy_rtol
        return out

    def initial_mode(self, x: np.ndarray, p: float) -> np.ndarray:
        """Contact state of every mesh at tau = 0 from the state x."""
        return initial_mode(self.model, self.args(p), 0.0, np.ascontiguousarray(x, dtype=float))

    def __call__(self, x, p, with_monodromy: bool = False):
        x = self._check_state(x)
        if with_monodromy and self.monodromy_rtol is not None \
                and self.monodromy_rtol > self.rtol:
            return self._split_monodromy(x, p)
        x_end, M, info = self._pass(x, p, with_monodromy, self.rtol, self.atol)
        if not with_monodromy:
            self._last_plain = (self._key(x, p), x_end, info)
        return x_end.copy(), M, info

    def _key(self, x: np.ndarray, p: float) -> tuple:
        return (x.tobytes(), self.frequency_and_torque(p), self.period_k)

    def sampled(self, x, p, tau_out):
        """The plain map at ``rtol`` with dense output at ``tau_out`` (sorted, in
        [0, period_k]): ``(x_end, info, flow)``, ``flow`` the integration's
        :class:`~gearbif.integrate.flow.FlowResult` (``y_out``, ``mode_out``). Its end
        state is that of ``self(x, p)`` (the steps do not depend on the output), and it
        counts as that evaluation: the split monodromy at (x, p) reuses it."""
        x = self._check_state(x)
        x_end, _, info, fr = self._pass(x, p, False, self.rtol, self.atol, tau_out, True)
        self._last_plain = (self._key(x, p), x_end, info)
        return x_end.copy(), info, fr

    def _pass(self, x, p, with_monodromy: bool, rtol: float, atol: float, tau_out=None,
              with_flow: bool = False):
        """One integration over the period: (x_end, M or None, FlowInfo), counted
        (``with_flow``: and the FlowResult, sampled at ``tau_out``)."""
        args = self.args(p)
        mode0 = initial_mode(self.model, args, 0.0, x)
        # zero columns: no variational equations (same compiled kernel either way)
        V0 = np.eye(self.n) if with_monodromy else np.empty((self.n, 0))
        cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
        wall = time.perf_counter()
        fr = gear_flow(self.model, args, x, 0.0, float(self.period_k), rtol=rtol,
                       atol=atol, mode0=mode0, V0=V0, tau_out=tau_out,
                       max_steps=self.max_steps, max_events=self.max_events, counters=cnt,
                       var_basis=self.var_basis)
        seconds = time.perf_counter() - wall
        self.counters.add(cnt, with_monodromy, seconds)
        ok = fr.ok and fr.tau_end >= self.period_k - 1e-9 and bool(np.all(np.isfinite(fr.y_end)))
        info = FlowInfo(ok, _message(ok, fr), fr.event_tau, fr.event_index,
                        fr.event_sign, mode0, fr.mode_end, {**_kernel_counts(cnt), "seconds": seconds})
        M = fr.V_end if with_monodromy else None
        return (fr.y_end, M, info, fr) if with_flow else (fr.y_end, M, info)

    def _split_monodromy(self, x, p):
        """End state at ``rtol``, monodromy from a pass at ``monodromy_rtol`` (class docstring)."""
        key = self._key(x, p)
        if self._last_plain is not None and self._last_plain[0] == key:
            _, x_end, info = self._last_plain
        else:
            x_end, _, info = self._pass(x, p, False, self.rtol, self.atol)
            self._last_plain = (key, x_end, info)
        if not info.ok:                 # no monodromy of a failed pass (NaN, as ``info`` says)
            return x_end.copy(), np.full((self.n, self.n), np.nan), info
        loose_atol = self.atol * self.monodromy_rtol / self.rtol
        _, M, loose = self._pass(x, p, True, self.monodromy_rtol, loose_atol)
        same = (loose.ok and np.array_equal(loose.event_index, info.event_index)
                and np.array_equal(loose.event_sign, info.event_sign))
        if not same:
            self.counters.monodromy_fallbacks += 1
            x_end, M, info = self._pass(x, p, True, self.rtol, self.atol)
            return x_end.copy(), M, info
        counts = {k: info.counters[k] + loose.counters[k] for k in info.counters}
        return x_end.copy(), M, FlowInfo(info.ok, info.message, info.event_time,
                                         info.event_index, info.event_sign, info.mode_start,
                                         info.mode_end, counts)

    def contact_signature(self, info: FlowInfo) -> dict:
        """``{mesh: {"separations", "back_contacts", "drive_contacts", "back_releases"}}``."""
        return contact_signature(self.model.mesh_names, info.event_index, info.event_sign)


class OdeFlowMap(FlowMap):
    """Flow map of a generic jitted system forced with period T(p).

    Parameters
    ----------
    rhs, jvp : numba dispatchers
        ``rhs(t, y, mode, args, out)`` and ``jvp(t, y, mode, args, V, out)``
        (J @ V); ``jvp`` may be None (no monodromy).
    args_builder : callable ``p -> args``
        The numba-typable ``args`` at parameter value p.
    period : float or callable ``p -> T``
        Forcing period T(p) in the system's time unit (e.g. ``2 pi / Omega``).
    n : int
        State dimension.
    period_k : int
        Number of forcing periods of the orbit.
    t0 : float
        Phase of the Poincare section (start time).
    rtol, atol : float
        Integration tolerances.
    parameter : str
        Name of p (documentation only).
    state_scale : float
        Typical state magnitude (floor of the relative Newton tolerance).

    Notes
    -----
    The map integrates over ``[t0, t0 + k T(p)]`` in the system's own time
    (see the module docstring for the equivalent scaled time s = t/T).
    """

    def __init__(self, rhs, jvp, args_builder, period, n: int, *, period_k: int = 1,
                 t0: float = 0.0, rtol: float = 1e-11, atol: float = 1e-13,
                 parameter: str = "p", state_scale: float = 1.0, max_steps: int = 10_000_000):
        super().__init__()
        if not isinstance(period_k, (int, np.integer)) or period_k < 1:
            raise ValueError(f"period_k: must be a positive integer, got {period_k!r}")
        self.rhs = rhs
        self.jvp = jvp
        self.args_builder = args_builder
        self._period = period if callable(period) else (lambda p, _T=float(period): _T)
        self.n = int(n)
        self.period_k = int(period_k)
        self.t0 = float(t0)
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.parameter = parameter
        self.state_scale = float(state_scale)
        self.max_steps = int(max_steps)

    def forcing_period(self, p: float) -> float:
        """T(p) (one forcing period)."""
        T = float(self._period(p))
        if not (np.isfinite(T) and T > 0):
            raise ValueError(f"period: must be a positive finite number, got {T} at p = {p}")
        return T

    def period(self, p: float) -> float:
        """k T(p)."""
        return self.period_k * self.forcing_period(p)

    def tolerances(self) -> dict:
        return {"rtol": self.rtol, "atol": self.atol}

    def __call__(self, x, p, with_monodromy: bool = False):
        x = self._check_state(x)
        if with_monodromy and self.jvp is None:
            raise ValueError("OdeFlowMap: the monodromy needs jvp")
        t1 = self.t0 + self.period(p)
        args = self.args_builder(p)
        cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
        wall = time.perf_counter()
        if self.jvp is not None:
            # zero-column V0 without monodromy: same compiled specialisation as with it
            V0 = np.eye(self.n) if with_monodromy else np.empty((self.n, 0))
            fr = ode_flow(self.rhs, args, x, self.t0, t1, jvp=self.jvp, V0=V0, var_error=True, rtol=self.rtol,
                          atol=self.atol, max_steps=self.max_steps, counters=cnt)
        else:
            fr = ode_flow(self.rhs, args, x, self.t0, t1, rtol=self.rtol, atol=self.atol,
                          max_steps=self.max_steps, counters=cnt)
        seconds = time.perf_counter() - wall
        self.counters.add(cnt, with_monodromy, seconds)
        ok = fr.ok and fr.t_end >= t1 - 1e-12 * max(1.0, abs(t1)) and bool(np.all(np.isfinite(fr.y_end)))
        empty_i = np.empty(0, dtype=np.int64)
        info = FlowInfo(ok, _message(ok, fr), np.empty(0), empty_i, empty_i,
                        np.zeros(1, np.int64), fr.mode_end, {**_kernel_counts(cnt), "seconds": seconds})
        return fr.y_end.copy(), (fr.V_end if with_monodromy else None), info
