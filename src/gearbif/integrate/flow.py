"""Thin Python driver of the numba integrator for the gear vector field.

:func:`gear_flow` integrates the kernel state ``y = [z, dz/dtau]`` over mesh
cycles ``tau`` with located contact events, optionally with the variational
equations (monodromy). It validates and allocates; the kernel computes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels import codes as rk
from ..kernels import gear as gk
from ..kernels.codes import METHOD_CODES, step_control
from ..kernels.gear_integrate import integrate_gear, integrator_ahead, monodromy_in_modal
from ..model.case import CaseError
from ..model.variational_basis import from_modal, to_modal

STATUS_TEXT = {
    rk.STATUS_OK: "ok",
    rk.STATUS_TERMINAL_EVENT: "terminal event",
    rk.STATUS_MAX_STEPS: "maximum number of steps reached",
    rk.STATUS_STEP_TOO_SMALL: "step size became too small",
    rk.STATUS_EVENT_OVERFLOW: "event log overflow",
    rk.STATUS_NONFINITE: "non-finite state (the solution diverged)",
    rk.STATUS_DIVERGED: "diverged: the state grew beyond the model's bound",
}

#: kernel integrators by method name (``gear_flow(..., method=...)``)
KERNEL_METHODS = tuple(METHOD_CODES)

#: a gear state beyond this many times the model's length scale (static mesh
#: deflection plus the largest half backlash) has diverged: no gear survives
#: deflections of metres (the bound is ~10 m for the paper's cases)
DIVERGENCE_FACTOR = 1e6


#: coordinates of the variational matrix inside the integrator (``gear_flow(var_basis=...)``)
VAR_BASES = ("auto", "modal", "physical")


def check_var_basis(var_basis, arrays=None, field: str = "var_basis") -> str:
    """``var_basis`` if it is one of :data:`VAR_BASES` (and, with the model's ``arrays``,
    ``"modal"`` only where they carry the basis), else a CaseError naming ``field``."""
    if var_basis not in VAR_BASES:
        raise CaseError(f"{field}: must be one of {', '.join(VAR_BASES)}, got {var_basis!r}")
    if var_basis == "modal" and arrays is not None and arrays.modal_stiffness.shape[0] == 0:
        raise CaseError(f"{field}: this model has no modal basis for the variational equations "
                        "(condensed coordinates, mesh dampers switched by the contact, or a "
                        "damping matrix its modes do not diagonalise)")
    return var_basis


def check_method(method: str) -> str:
    """The method name if it is a kernel integrator, else ValueError naming the choices."""
    if method not in KERNEL_METHODS:
        raise ValueError(f"method: unknown kernel integrator '{method}' "
                         f"(one of {', '.join(KERNEL_METHODS)})")
    return method


class KernelStatus:
    """``ok`` and ``message`` of a kernel status code (shared by the flow results)."""

    status: int

    @property
    def ok(self) -> bool:
        return self.status >= 0

    @property
    def message(self) -> str:
        return STATUS_TEXT.get(self.status, f"status {self.status}")


@dataclass(frozen=True)
class FlowResult(KernelStatus):
    """Kernel-level result: end state, samples, event log, counters."""

    tau_end: float
    y_end: np.ndarray
    mode_end: np.ndarray
    V_end: np.ndarray | None
    y_out: np.ndarray
    mode_out: np.ndarray
    event_tau: np.ndarray
    event_index: np.ndarray
    event_sign: np.ndarray
    status: int
    counters: np.ndarray

def static_deflection(model) -> float:
    """Largest static elastic mesh deflection |kbar^-1 F_static| [m] (the model's length scale)."""
    scale = float(np.max(np.abs(model.equilibrium.mesh_force / model.arrays.kbar)))
    return scale if scale > 0 else 1e-6


def default_atol(model, rtol: float, factor: float = 1e-2) -> float:
    """Absolute tolerance [m]: ``factor * rtol`` times the static mesh deflection.

    Shooting and monodromies use the strict default factor 1e-2; long
    simulations use factor 1 (every tiny coordinate, e.g. the ring rotation
    ringing at 183 kHz in the paper's full model, would otherwise have to be
    resolved to its own relative accuracy: 2.5x more steps for no visible gain,
    measured RMS change < 1e-10 at rtol 1e-8).
    """
    return factor * rtol * static_deflection(model)


def divergence_bound(model) -> float:
    """Largest |entry| of a gear kernel state that is not a divergence [m, m per mesh cycle].

    ``DIVERGENCE_FACTOR`` times the static mesh deflection plus the largest
    half backlash; beyond it a run ends with status ``diverged``.
    """
    b = float(np.max(model.arrays.b)) if model.arrays.b.size else 0.0
    return DIVERGENCE_FACTOR * (static_deflection(model) + b)


def initial_mode(model, args, tau0: float, y0: np.ndarray) -> np.ndarray:
    """Contact state of every mesh at (tau0, y0).

    Every gear run starts here: on a cold start the integrator is handed to the
    compile helper first (:func:`gearbif.kernels.gear_integrate.integrator_ahead`).
    """
    integrator_ahead(args, y0.shape[0], model.n_mesh)
    mode = np.empty(model.n_mesh, dtype=np.int64)
    gk.kernels_for(args).mode_from_state(float(tau0), np.ascontiguousarray(y0, dtype=float), args,
                                         mode)
    return mode


def gear_flow(model, args, y0, tau0, tau1, *, rtol, atol, mode0=None, V0=None,
              tau_out=None, max_steps=100_000_000, max_events=100_000, h0=0.0,
              counters=None, var_error=False, method="dop853",
              var_basis="auto") -> FlowResult:
    """Integrate the gear model from tau0 to tau1 (mesh cycles).

    Parameters
    ----------
    model : GearModel
    args : tuple
        ``model.args(f, T)``.
    y0 : (2n,) kernel state.
    mode0 : (nm,) int contact state, or None (from the state).
    V0 : (2n, m) variational matrix, or None.
    tau_out : (k,) sample times, or None.
    var_error : include V in the step-size control (accurate monodromies even
        where the state alone would allow long steps).
    method : ``"dp5"`` (Dormand-Prince 5(4)) or ``"dop853"`` (Dormand-Prince 8(5,3),
        the default: 3-4x fewer evaluations at tight tolerances); both run on the
        one driver :func:`gearbif.kernels.rk.integrate`.
    var_basis : {"auto", "modal", "physical"}
        Coordinates V is integrated in (it is given and returned in the state's).
        ``"modal"``: ``W = T^{-1} V`` in the modes of the mean-stiffness model,
        whose Jacobian product costs about 0.6 of the physical one
        (:mod:`gearbif.model.variational_basis`); on the same steps the result
        is the physical one up to rounding (with ``var_error`` the error norm is
        taken in these coordinates), and only models whose field is continuous
        across events have the basis. ``"auto"`` (default): modal
        for two or more columns where the model has the basis and V is not in
        the step-size control (``var_error``: its error norm would be measured
        in the other coordinates), else physical.

    A state beyond :func:`divergence_bound` ends the run with status ``diverged``.
    """
    check_method(method)
    y0 = np.ascontiguousarray(y0, dtype=float)
    n2 = y0.shape[0]
    if mode0 is None:
        mode = initial_mode(model, args, tau0, y0)
    else:
        mode = np.array(mode0, dtype=np.int64)
    with_var = V0 is not None
    V = np.ascontiguousarray(V0, dtype=float).copy() if with_var else np.empty((n2, 0))
    modal = _modal_variations(args, V, var_basis, var_error)
    if modal:
        shapes = args[0].modal_shapes
        V = to_modal(1.0 / args[0].minv, shapes, V)
    if tau_out is None:
        tau_out = np.empty(0)
    tau_out = np.ascontiguousarray(tau_out, dtype=float)
    y_out = np.empty((tau_out.shape[0], n2))
    mode_out = np.empty((tau_out.shape[0], model.n_mesh), dtype=np.int64)
    nev = 2 * model.n_mesh
    ev_dir = np.zeros(nev, dtype=np.int64)
    ev_term = np.zeros(nev, dtype=np.bool_)
    ev_t = np.empty(max_events)
    ev_i = np.empty(max_events, dtype=np.int64)
    ev_s = np.empty(max_events, dtype=np.int64)
    cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64) if counters is None else counters
    ctrl = step_control(method, rtol, atol, n2, h0=h0, max_steps=max_steps,
                        y_bound=divergence_bound(model), var_error=var_error,
                        continuous_field=modal)
    t_end, y_end, status, n_log = integrate_gear(
        args, float(tau0), float(tau1), y0, mode, V, ctrl, tau_out, y_out, mode_out, ev_dir,
        ev_term, ev_t, ev_i, ev_s, cnt, modal=modal)
    if modal:
        V = from_modal(shapes, V)
    return FlowResult(t_end, y_end, mode, V if with_var else None, y_out, mode_out,
                      ev_t[:n_log].copy(), ev_i[:n_log].copy(), ev_s[:n_log].copy(), status, cnt)


def _modal_variations(args, V: np.ndarray, var_basis: str, var_error: bool) -> bool:
    """Whether :func:`gear_flow` integrates V in modal coordinates (its ``var_basis``)."""
    check_var_basis(var_basis, args[0])
    if var_basis == "physical" or V.shape[1] < 2:
        return False
    return var_basis == "modal" or (monodromy_in_modal(args) and not var_error)
