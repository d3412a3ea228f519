"""Equilibrium branches f(x; p) = 0 with fold and Hopf detection.

The branch is followed by the generic engine with F(u, p) = f(u; p) and
:math:`F_u = J`. Stability: all eigenvalues of J in the open left half plane.

Hopf test function
------------------
A Hopf point is an equilibrium where J has a pair :math:`\\pm i\\omega`,
:math:`\\omega > 0`. The test function is the product over eigenvalue pairs

.. math::  \\psi = \\prod_{i < j} (\\lambda_i + \\lambda_j)
           = \\det\\bigl(2 J \\odot I\\bigr),

the determinant of the bialternate product (real, because the pairs of a real
matrix come in conjugates), which vanishes when two eigenvalues sum to zero:
at a Hopf point (:math:`\\lambda_{1,2} = \\pm i\\omega`) and at a *neutral
saddle* (real :math:`\\pm\\lambda`). The engine sees
:math:`\\operatorname{sign}\\psi\\,|\\psi|^{1/m}` (m = n(n-1)/2 pairs: the same zeros
and signs, a tamer scale) and locates its sign changes by the same bracketing
as every other event; each located zero is then classified from the
eigenvalues there: the pair with the smallest :math:`|\\lambda_i + \\lambda_j|`
is a Hopf point if it is complex (kind ``"hopf"``, with :math:`\\omega` and the
critical eigenvector), a neutral saddle otherwise (kind ``"neutral_saddle"``,
not a bifurcation). Folds are the engine's folds (the tangent's p-component
changes sign).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.case import CaseError
from .branch import Branch, SpecialPoint
from .engine import continuation
from .options import ContinuationOptions
from .problem import ContinuationProblem

__all__ = ["EquilibriumBranch", "HopfPoint", "hopf_test", "equilibrium_problem",
           "continue_equilibria", "hopf_point"]


def hopf_test(eigenvalues) -> float:
    """sign(psi) |psi|^(1/m) with psi the product of (lambda_i + lambda_j) over i < j."""
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    n = lam.size
    if n < 2:
        return math.nan
    i, j = np.triu_indices(n, 1)
    sums = lam[i] + lam[j]
    # product through logarithms (no overflow); the product is real up to rounding
    logmag = float(np.sum(np.log(np.abs(sums) + 1e-300)))
    phase = float(np.sum(np.angle(sums)))
    sign = 1.0 if math.cos(phase) >= 0 else -1.0
    return sign * math.exp(logmag / sums.size)


@dataclass(frozen=True)
class HopfPoint:
    """A located Hopf point of an equilibrium branch.

    Attributes
    ----------
    p : parameter value; ``x`` the equilibrium.
    omega : imaginary part of the critical pair (> 0); the cycles born there have
        period close to 2 pi / omega.
    eigenvector : (n,) complex q with J q = i omega q, normalized so that Re q and Im q are
        orthogonal and |Re q| = 1.
    eigenvalues : (n,) complex eigenvalues of J at the point.
    real_part : Re of the critical eigenvalue (the location error).
    located : the bracket reached the engine's tolerance.
    special_point : the engine's SpecialPoint.
    """

    p: float
    x: np.ndarray
    omega: float
    eigenvector: np.ndarray
    eigenvalues: np.ndarray
    real_part: float
    located: bool
    special_point: SpecialPoint | None = None

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega


def _critical_pair(lam: np.ndarray) -> tuple[int, int]:
    i, j = np.triu_indices(lam.size, 1)
    k = int(np.argmin(np.abs(lam[i] + lam[j])))
    return int(i[k]), int(j[k])


def hopf_point(jacobian, x, p, located: bool = True, special_point=None,
               real_tol: float = 1e-8) -> HopfPoint | None:
    """The HopfPoint at an equilibrium (x, p) where psi = 0, or None for a neutral saddle.

    ``jacobian`` is ``(x, p) -> J``.
    """
    J = np.asarray(jacobian(np.asarray(x, dtype=float), p), dtype=float)
    lam, vec = np.linalg.eig(J)
    a, b = _critical_pair(lam)
    scale = max(1.0, float(np.max(np.abs(lam))))
    if abs(lam[a].imag) <= real_tol * scale or abs(lam[b].imag) <= real_tol * scale:
        return None
    k = a if lam[a].imag > 0 else b
    q = vec[:, k].astype(complex)
    # rotate q by a phase so that Re q and Im q are orthogonal, then |Re q| = 1
    qr, qi = q.real, q.imag
    phi = 0.5 * math.atan2(2.0 * float(qr @ qi), float(qr @ qr - qi @ qi))
    q = q * np.exp(-1j * phi)
    if np.linalg.norm(q.real) < np.linalg.norm(q.imag):
        q = q * 1j
    q = q / np.linalg.norm(q.real)
    return HopfPoint(p=float(p), x=np.array(x, dtype=float), omega=float(lam[k].imag),
                     eigenvector=q, eigenvalues=lam, real_part=float(lam[k].real),
                     located=bool(located), special_point=special_point)


@dataclass(frozen=True)
class EquilibriumBranch:
    """An equilibrium branch (struct of arrays) with its folds and Hopf points.

    Attributes
    ----------
    parameter : name of p; ``p`` (m,) in the user's units; ``x`` (m, n) the equilibria.
    eigenvalues : (m, n) complex eigenvalues of J (largest real part first).
    stable : (m,) every Re lambda < 0.
    hopf_points : tuple of HopfPoint.
    special_points : the engine's SpecialPoints: ``"fold"``, ``"hopf"`` and
        ``"neutral_saddle"`` (a zero of the Hopf test that is not a Hopf point).
    status, stop_reason, stop, counters, engine_branch : as for every branch.
    """

    parameter: str
    p: np.ndarray
    x: np.ndarray
    eigenvalues: np.ndarray
    stable: np.ndarray
    hopf_points: tuple
    special_points: tuple
    status: str
    stop_reason: str
    stop: dict = field(default_factory=dict)
    counters: dict = field(default_factory=dict)
    engine_branch: Branch | None = None

    def __len__(self) -> int:
        return int(self.p.size)

    def specials(self, kind: str) -> list[SpecialPoint]:
        return [sp for sp in self.special_points if sp.kind == kind]


def _sorted_eigenvalues(J: np.ndarray) -> np.ndarray:
    lam = np.linalg.eigvals(J).astype(complex)
    return lam[np.lexsort((-lam.imag, -lam.real))]


def equilibrium_problem(field_fn, jacobian, *, p_min: float = -math.inf,
                        p_max: float = math.inf, detect_hopf: bool = True,
                        dfdp=None) -> ContinuationProblem:
    """f(x; p) = 0 as a ContinuationProblem with eigenvalue monitor and Hopf test.

    ``field_fn`` is ``(x, p) -> f``, ``jacobian`` ``(x, p) -> J`` (e.g. the methods
    ``field`` and ``jacobian`` of :class:`~gearbif.periodic.autonomous.AutonomousFlow`).
    """
    def monitor(x, p):
        return {"eigenvalues": _sorted_eigenvalues(np.asarray(jacobian(x, p), dtype=float))}

    def tests(x, p, info):
        return np.array([hopf_test(info["eigenvalues"])])

    return ContinuationProblem(residual=field_fn, jacobian=jacobian, dfdp=dfdp, monitor=monitor,
                               test_functions=tests if detect_hopf else None,
                               test_names=("hopf",) if detect_hopf else (),
                               p_min=p_min, p_max=p_max, name="equilibria")


def continue_equilibria(flow, x0, p0: float, *, p_min: float = -math.inf,
                        p_max: float = math.inf, options: ContinuationOptions | None = None,
                        detect_hopf: bool = True) -> EquilibriumBranch:
    """Continue the equilibrium near x0 at p0 in p, locating folds and Hopf points.

    Parameters
    ----------
    flow : object with ``field(x, p)``, ``jacobian(x, p)``, ``n`` and ``parameter``
        (an :class:`~gearbif.periodic.autonomous.AutonomousFlow`).
    x0, p0 : initial guess (corrected at fixed p0) and parameter.
    p_min, p_max : bounds; options : ContinuationOptions.
    detect_hopf : add the Hopf test function.

    Returns
    -------
    EquilibriumBranch
    """
    x0 = np.array(x0, dtype=float).ravel()
    if x0.shape != (flow.n,):
        raise CaseError(f"x0: expected shape ({flow.n},), got {x0.shape}")
    wall = time.perf_counter()
    prob = equilibrium_problem(flow.field, flow.jacobian, p_min=p_min, p_max=p_max,
                               detect_hopf=detect_hopf and flow.n >= 2)
    br = continuation(prob, x0, p0, options)
    hopfs, specials = [], []
    for sp in br.special_points:
        if sp.kind == "hopf":
            hp = hopf_point(flow.jacobian, sp.u, sp.p, sp.located, sp)
            if hp is None:
                sp = dataclasses.replace(sp, kind="neutral_saddle")
            else:
                sp = dataclasses.replace(sp, data={**sp.data, "omega": hp.omega})
                hopfs.append(dataclasses.replace(hp, special_point=sp))
        specials.append(sp)
    m = br.n_points
    eig = np.asarray(br.monitor["eigenvalues"]) if m else np.empty((0, flow.n), complex)
    return EquilibriumBranch(
        parameter=flow.parameter, p=br.p.copy(), x=br.u.copy(), eigenvalues=eig,
        stable=(np.max(eig.real, axis=1) < 0) if m else np.zeros(0, bool),
        hopf_points=tuple(hopfs), special_points=tuple(specials), status=br.status,
        stop_reason=br.stop_reason, stop=dict(br.stop),
        counters={"points": m, "continuation_steps": br.n_steps,
                  "residual_evaluations": br.n_residual_evals,
                  "seconds": time.perf_counter() - wall},
        engine_branch=br)
