"""Period-doubling and Neimark-Sacker curves of gear orbits in the (mesh frequency, torque) plane.

The extended systems of :mod:`gearbif.continuation.multiplier_curves` on the
scaled shooting residual of :mod:`gearbif.bifurcation.fold_curve`:
:math:`F = (P_k(s u; f, T) - s u)/s`, :math:`F_u = M - I`, with
:math:`f = f_0 \\lambda_f` and :math:`T = T_0 \\lambda_T` (f_0, T_0 at the start
point) and the torque as the continuation parameter:

* period doubling, z = (u, v, lambda_f): :math:`F = 0`, :math:`(M + I) v = 0`,
  :math:`\\ell \\cdot v = 1`;
* Neimark-Sacker, z = (u, a, b, theta, lambda_f): :math:`F = 0`,
  :math:`M (a + i b) = e^{i\\theta} (a + i b)`, :math:`\\bar\\ell \\cdot (a + i b) = 1`.

Both need the critical multiplier (pair) to be simple. At a period doubling
where a *pair* of multipliers passes -1 together (the planet-exchange symmetry of
an equally spaced planet set makes it double) the extended system is singular;
:func:`period_doubling_curve` refuses such a start with a CaseError naming the
multiplicity instead of returning a wrong curve.
"""

from __future__ import annotations

import time

import numpy as np

from ..continuation.multiplier_curves import continue_neimark_sacker, continue_period_doubling
from ..model.case import CaseError
from .fold_curve import FoldCurve, FoldCurveOptions, _curve, _start

__all__ = ["period_doubling_curve", "neimark_sacker_curve"]


def _check_simple(sh, u0, l2_0, target, what: str, tol: float = 1e-3) -> None:
    M = sh.jacobian(u0, 1.0, l2_0) + np.eye(u0.size)
    mu = np.linalg.eigvals(M)
    close = int(np.sum(np.abs(mu - target) < tol)) if target is not None else 0
    if close > 1:
        raise CaseError(f"{what}: {close} multipliers lie at {target.real:+.0f} together "
                        "(a symmetric, degenerate crossing); the extended system needs a "
                        "simple one")


def period_doubling_curve(case, point, torque_to: float, *,
                          options: FoldCurveOptions | None = None) -> FoldCurve:
    """Continue a located period doubling of a GearBranch in (mesh frequency, torque).

    Parameters
    ----------
    case : Case, GearModel or str (the case the branch was computed on)
    point : GearSpecialPoint of kind ``"period_doubling"``
    torque_to : the curve runs from the point's torque towards this one [N m].
    options : FoldCurveOptions

    Returns
    -------
    FoldCurve
        ``kind == "period_doubling"``; ``mesh_frequency_hz[i]`` is the PD frequency at
        ``torque[i]`` of the period-``point.period_k`` orbits.
    """
    wall = time.perf_counter()
    model, opts, sh, u0, l2_0, lo, hi, direction = _start(case, point, torque_to, options,
                                                          "period_doubling")
    _check_simple(sh, u0, l2_0, -1.0 + 0j, "period_doubling")
    br = continue_period_doubling(sh.residual, sh.jacobian, u0, 1.0, l2_0,
                                  opts.engine_options(direction), dfdp1=sh.dfdp1,
                                  dfdp2=sh.dfdp2, p2_min=lo, p2_max=hi)
    return _curve(model, sh, br, "period_doubling", None, None, wall, 2 * sh.flowmap.n)


def neimark_sacker_curve(case, point, torque_to: float, *,
                         options: FoldCurveOptions | None = None) -> FoldCurve:
    """Continue a located Neimark-Sacker point of a GearBranch in (mesh frequency, torque).

    As :func:`period_doubling_curve`; ``kind == "neimark_sacker"`` and
    ``engine_branch.monitor["angle"]`` holds the rotation angle theta of the critical pair
    along the curve.
    """
    wall = time.perf_counter()
    model, opts, sh, u0, l2_0, lo, hi, direction = _start(case, point, torque_to, options,
                                                          "neimark_sacker")
    if point.multiplier is not None and np.isfinite(point.multiplier):
        _check_simple(sh, u0, l2_0, complex(point.multiplier), "neimark_sacker")
    br = continue_neimark_sacker(sh.residual, sh.jacobian, u0, 1.0, l2_0,
                                 opts.engine_options(direction), dfdp1=sh.dfdp1,
                                 dfdp2=sh.dfdp2, p2_min=lo, p2_max=hi)
    return _curve(model, sh, br, "neimark_sacker", None, None, wall, 3 * sh.flowmap.n + 1)
