"""The torque scaling law of a backlash gear model, detected and used.

Derivation
----------
The equations of motion on the free coordinates are

.. math::
    M\\ddot q + C\\dot q + K_b q + \\sum_m k_m(t)\\, g_m(w_m^T q - e_m(t))\\, w_m
        + \\sum_{m\\in S} c_m (w_m^T\\dot q)\\, w_m = T f_T

with the dead zone g_m of half-width b_m. Suppose a *shift vector* s exists with

.. math:: K_b s = 0, \\qquad w_m^T s = b_m \\text{ for every mesh } m,

a motion that loads no bearing and moves every mesh exactly by its half
backlash (in the paper's full model: u_s = b_s + b_r, u_n = -b_r, the free
rotations of the sun and the planets). Write q = s + p. With no transmission
error (e = 0), drive-side contact is g = w^T p, separation g = 0 for
-2b < w^T p < 0, back-side contact g = w^T p + 2b. As long as no mesh reaches
the back side, g = max(w^T p, 0) is positively homogeneous of degree one, and
so is the whole equation for p if, in addition, k_m(t) and C do not depend on
T (no load-dependent stiffness). Hence, for lambda = T / T_0 > 0: if q(t) solves
the problem at T_0, then

.. math:: q_\\lambda(t) = s + \\lambda\\,(q(t) - s)

solves it at T, with the same contact states and event times, provided the
scaled orbit has no back-side contact either:
D_lambda = b + lambda (D - b) > -b at every instant and mesh. The static
equilibrium scales the same way (it is q = s + T K^{-1} f_T while all meshes are
in contact), so a response started from the static equilibrium at T_0 scales
to the one started from the static equilibrium at T. The Jacobian along the
orbit depends only on the contact states, so the Floquet multipliers and
Lyapunov exponents (per unit time) are the same at T and T_0. The mean-removed
RMS of every coordinate scales by lambda exactly; velocities, elastic deflections
D - b and mesh forces scale by lambda.

Meshes with b = 0 are linear; they take w^T s = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..integrate.result import SimulationResult
from ..model.case import Case, CaseError
from ..model.gear_model import GearModel, build_model
from ..model.stiffness_table import has_torque_dependent_stiffness

STIFFNESS_DEPENDS_ON_TORQUE = "stiffness depends on torque"
TRANSMISSION_ERROR = "transmission error present"
BACK_CONTACT = "back-side contact in the response"
NO_SHIFT_VECTOR = "no rotational null vector"
RESPONSE_FAILED = "the response did not complete"
TORQUE_NOT_POSITIVE = "the response torque is not positive"

SHIFT_RTOL = 1e-9
"""Largest relative residual |W s - b| / |b| accepted for the shift vector."""
NULL_RTOL = 1e-10
"""Eigenvalues of K_b below NULL_RTOL * max eigenvalue count as zero."""


@dataclass(frozen=True)
class ScalingVerdict:
    """Whether the response is torque-proportional, q(T) = s + (T/T0)(q(T0) - s).

    Attributes
    ----------
    applies : bool
        True when no reason speaks against the law.
    reasons : tuple of str
        Why not (module constants such as :data:`TRANSMISSION_ERROR`).
    shift : ndarray or None
        The shift vector s on the free coordinates [m] (None if none exists).
    shift_residual : float
        max |w_m . s - b_m| / max b_m of the least-squares shift.
    response_checked : bool
        Whether a response was given (otherwise back-side contact is not checked).
    """

    applies: bool
    reasons: tuple[str, ...]
    shift: np.ndarray | None = field(compare=False)
    shift_residual: float
    response_checked: bool

    def __str__(self) -> str:
        if self.applies:
            what = "the response is" if self.response_checked else "responses without back-side contact are"
            return f"{what} torque-proportional: q(T) = s + (T/T0) (q(T0) - s)"
        return "no torque scaling: " + "; ".join(self.reasons)


def _as_model(model_or_case) -> GearModel:
    if isinstance(model_or_case, GearModel):
        return model_or_case
    if isinstance(model_or_case, Case):
        return build_model(model_or_case)
    if isinstance(model_or_case, str):
        from ..model.casefile import load_case

        return build_model(load_case(model_or_case))
    raise CaseError(f"model: expected a GearModel, Case or case name, "
                    f"got {type(model_or_case).__name__}")


def shift_vector(lin) -> tuple[np.ndarray | None, float]:
    """Shift s with K_b s = 0 and w_m . s = b_m for all meshes (least squares), and its residual.

    s = Z c with Z an orthonormal basis of the null space of K_b and c the
    least-squares solution of (W Z) c = b. Returns ``(None, inf)`` when K_b has
    no null space but some b_m > 0; ``(0, 0)`` when every b_m = 0.
    """
    b = np.array([m.half_backlash for m in lin.meshes], dtype=float)
    n = lin.n
    if not np.any(b > 0):
        return np.zeros(n), 0.0
    K = 0.5 * (lin.k_bearing + lin.k_bearing.T)
    lam, vec = np.linalg.eigh(K)
    scale = max(float(np.max(np.abs(lam))), 1e-300)
    Z = vec[:, np.abs(lam) <= NULL_RTOL * scale]
    if Z.shape[1] == 0:
        return None, float("inf")
    c, *_ = np.linalg.lstsq(lin.w @ Z, b, rcond=None)
    s = Z @ c
    residual = float(np.max(np.abs(lin.w @ s - b)) / np.max(b))
    return s, residual


def _has_back_contact(result: SimulationResult) -> bool:
    return bool(np.any(np.asarray(result.contact) == -1)) or any(
        "back" in (e.before, e.after) for e in result.events)


def torque_scaling_applies(model_or_case, result: SimulationResult | None = None) -> ScalingVerdict:
    """Decide whether responses of ``model_or_case`` are proportional to the torque.

    Conditions (see the module docstring): no torque-dependent mesh stiffness,
    no transmission error, a shift vector s (K_b s = 0, w_m . s = b_m) and, when
    ``result`` is given, a completed response with positive torque and no
    back-side contact.
    """
    model = _as_model(model_or_case)
    case = model.case
    reasons = []
    if has_torque_dependent_stiffness(case):
        reasons.append(STIFFNESS_DEPENDS_ON_TORQUE)
    if case.sun_planet.has_transmission_error or case.ring_planet.has_transmission_error:
        reasons.append(TRANSMISSION_ERROR)
    s, residual = shift_vector(model.lin)
    if s is None or not residual <= SHIFT_RTOL:
        reasons.append(NO_SHIFT_VECTOR)
        s = None
    elif model.condensation is not None:
        # on the state's coordinates; a condensed coordinate's share follows from its
        # static balance, which the shift satisfies (K_b s = 0, w_m . s = b_m)
        s = s[np.asarray(model.state_index)]
    if result is not None:
        if tuple(result.dof_names) != tuple(model.dof_names):
            raise CaseError("result: its coordinates do not match the model "
                            f"({len(result.dof_names)} vs {len(model.dof_names)} free DOFs)")
        if not result.success:
            reasons.append(RESPONSE_FAILED)
        if not result.torque > 0:
            reasons.append(TORQUE_NOT_POSITIVE)
        if _has_back_contact(result):
            reasons.append(BACK_CONTACT)
    return ScalingVerdict(not reasons, tuple(reasons), s, residual, result is not None)


@dataclass(frozen=True)
class ScaledResponse:
    """A response obtained from another torque by the scaling law.

    Attributes
    ----------
    valid : bool
        The law holds for this point (else compute it; ``result`` is None).
    reasons : tuple of str
        Why not (as :class:`ScalingVerdict`, plus back-side contact of the
        scaled orbit).
    torque, source_torque : float
        T and T0 [N m]; ``factor`` = T / T0.
    result : SimulationResult or None
        The scaled response; ``counters`` hold ``scaled_from_torque`` and
        ``scale_factor`` and zero costs.
    rms : float
        Mean-removed RMS of sun.u (or of the first free coordinate) [m].
    back_contact_margin : float
        min over samples and backlash meshes of D_scaled + b [m] (> 0 required;
        inf without backlash meshes).
    """

    valid: bool
    reasons: tuple[str, ...]
    torque: float
    source_torque: float
    factor: float
    result: SimulationResult | None = field(compare=False)
    rms: float
    back_contact_margin: float


def scale_response(model: GearModel, result_T0: SimulationResult, torque: float) -> ScaledResponse:
    """The response at ``torque`` from the one at ``result_T0.torque`` by the scaling law.

    q(T) = s + lambda (q(T0) - s), v(T) = lambda v(T0), Delta(T) = b + lambda (Delta(T0) - b),
    mesh forces times lambda, contact states and event times unchanged; lambda = T / T0.
    Every scaled sample is checked for back-side contact,
    D_scaled = b + lambda (D - b) > -b.

    Raises
    ------
    CaseError
        When the torque is negative or not finite.
    """
    model = _as_model(model)
    T = float(torque)
    if not (np.isfinite(T) and T >= 0):
        raise CaseError(f"torque: must be a finite number >= 0, got {torque!r}")
    T0 = float(result_T0.torque)
    verdict = torque_scaling_applies(model, result_T0)
    factor = T / T0 if T0 > 0 else float("nan")
    reasons = list(verdict.reasons)
    margin = float("nan")
    if verdict.shift is not None and T0 > 0 and result_T0.success:
        b = np.array([m.half_backlash for m in model.lin.meshes], dtype=float)
        D = np.asarray(result_T0.mesh_deflection, dtype=float)
        lash = b > 0
        if np.any(lash):
            D_scaled = b[lash] + factor * (D[:, lash] - b[lash])
            margin = float(np.min(D_scaled + b[lash]))
            if not margin > 0 and BACK_CONTACT not in reasons:
                reasons.append(BACK_CONTACT + " at the scaled torque")
        else:
            margin = float("inf")
    if reasons:
        return ScaledResponse(False, tuple(reasons), T, T0, factor, None, float("nan"), margin)
    s = verdict.shift
    b = np.array([m.half_backlash for m in model.lin.meshes], dtype=float)
    counters = {k: 0 for k in result_T0.counters}
    counters.update(scaled_from_torque=T0, scale_factor=factor)
    scaled = replace(
        result_T0, torque=T,
        q=s + factor * (result_T0.q - s), v=factor * result_T0.v,
        mesh_deflection=b + factor * (result_T0.mesh_deflection - b),
        mesh_force=factor * result_T0.mesh_force,
        final_q=s + factor * (result_T0.final_q - s), final_v=factor * result_T0.final_v,
        counters=counters)
    name = "sun.u" if "sun.theta" in scaled.dof_names else f"{scaled.dof_names[0]}"
    return ScaledResponse(True, (), T, T0, factor, scaled, scaled.rms(name), margin)
