"""Torque-proportional map points: compute one torque, scale the others (issue 7).

When a case has torque-independent mesh stiffness, no transmission error and a
shift vector s (K_b s = 0, w_m . s = b_m: the free rotations of the sun and
the planets take up every backlash without loading a bearing), the equations
are positively homogeneous of degree one in (q - s, T) as long as no mesh
reaches its back flank. A whole frequency sweep started from the static
equilibrium then scales with the torque:

.. math:: q(t; T) = s + \\lambda\\,(q(t; T_0) - s), \\qquad \\lambda = T / T_0 > 0,

and so do the RMS, the peak-to-peak, the bearing forces and the imbalance,
while the contact fractions, the Lyapunov exponents, the Floquet multipliers
and the regime are unchanged: a scaled point carries the verdict of the point
it is scaled from (its torque and its force and amplitude measures scaled). The map computes the sweeps at the largest torque T_0 (so that
lambda <= 1 and the scaled dead-zone excursions shrink) and scales them. Every
scaled point is checked: the scaled deflections must stay off the back flank,
``lambda (D - b) > -2 b`` on the recorded samples of every mesh (the transient
between recorded parts is not checked). From the first point that fails, its
sweep is computed instead of scaled.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

SCALED_NOTE = "scaled from torque {t0:g} N m (torque-proportional response, factor {lam:.6g})"
SCALED_MEASURES = ("rms_sun_u", "imbalance_rms", "nominal_mesh_force")
"""Verdict measures proportional to the torque (forces and amplitudes about the shift s)."""


@dataclass(frozen=True)
class ScalingPlan:
    """Which torque is computed and how the others are scaled."""

    reference_index: int
    reference_torque: float
    shift: np.ndarray          # s on the free coordinates [m]
    half_backlash: dict        # mesh name -> b [m]


def scaling_plan(model, grid, enabled: bool = True) -> tuple[ScalingPlan | None, list[str]]:
    """The plan for a map, or None with the reasons why every point is computed."""
    from ..analysis.scaling import torque_scaling_applies

    if not enabled:
        return None, ["torque scaling switched off"]
    torques = np.asarray(grid.torque, dtype=float)
    if torques.size < 2:
        return None, ["a single torque"]
    if np.any(torques <= 0):
        return None, ["the torque range includes non-positive torques"]
    verdict = torque_scaling_applies(model)
    if not verdict.applies:
        return None, list(verdict.reasons)
    j0 = int(np.argmax(torques))
    b = {m.name: float(m.half_backlash) for m in model.lin.meshes}
    return ScalingPlan(j0, float(torques[j0]), np.asarray(verdict.shift, dtype=float), b), []


def scaled_record(ref: dict, torque: float, plan: ScalingPlan) -> dict | None:
    """The point at ``torque`` scaled from the reference record, or None if the law fails there."""
    if ref.get("status") != "ok" or ref.get("final_state") is None:
        return None
    margins = ref.get("deflection_margin") or {}
    contact = ref.get("contact") or {}
    lam = float(torque) / plan.reference_torque
    for mesh, b in plan.half_backlash.items():
        if b <= 0:
            continue
        if contact.get(mesh, {}).get("back", 0.0) > 0:
            return None
        m = margins.get(mesh)
        if m is None or not lam * m > -2.0 * b:
            return None
    placement = ("cost", "torque_index", "direction", "frequency_index", "chain_position",
                 "sun_speed_rpm")   # set by the runner for the scaled point's own place
    rec = copy.deepcopy({k: v for k, v in ref.items() if k not in placement})
    rec["torque"] = float(torque)
    for key in ("rms", "peak_to_peak", "imbalance_rms"):
        if rec.get(key) is not None:
            rec[key] = rec[key] * lam
    if isinstance(rec.get("imbalance"), dict):
        for key in ("sun_rms", "sun_rms_dynamic"):
            if rec["imbalance"].get(key) is not None:
                rec["imbalance"][key] *= lam
    rec["deflection_margin"] = {k: (None if v is None else v * lam) for k, v in margins.items()}
    verdict = rec.get("verdict")
    if isinstance(verdict, dict):
        verdict["torque"] = float(torque)
        measures = verdict.get("measures") or {}
        for key in SCALED_MEASURES:
            if measures.get(key) is not None:
                measures[key] *= lam
    s = plan.shift
    q0 = np.asarray(ref["final_state"]["q"], dtype=float)
    v0 = np.asarray(ref["final_state"]["v"], dtype=float)
    rec["final_state"] = {"q": (s + lam * (q0 - s)).tolist(), "v": (lam * v0).tolist()}
    rec["scaled_from_torque"] = plan.reference_torque
    rec["scale_factor"] = lam
    rec["notes"] = list(rec.get("notes", [])) + [SCALED_NOTE.format(t0=plan.reference_torque, lam=lam)]
    rec["cost"] = {"scaled": True, "seconds": 0.0}
    return rec
