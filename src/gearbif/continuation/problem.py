"""The continuation problem: a parametrized nonlinear system F(u, p) = 0.

A :class:`ContinuationProblem` is pure description (what to solve), kept apart
from *how* it is solved (:class:`~gearbif.continuation.options.ContinuationOptions`)
and from the result (:class:`~gearbif.continuation.branch.Branch`), as in
BifurcationKit.jl.

Mathematics
-----------
The solution set of

.. math::  F(u, p) = 0, \\qquad F : \\mathbb{R}^n \\times \\mathbb{R} \\to \\mathbb{R}^n

is generically a curve in :math:`\\mathbb{R}^{n+1}`. Continuation needs the
state Jacobian :math:`F_u = \\partial F / \\partial u` (n x n) and the parameter
derivative :math:`F_p = \\partial F / \\partial p` (n,). When ``dfdp`` is not
given it is approximated by the central difference

.. math::  F_p \\approx \\frac{F(u, p + h) - F(u, p - h)}{2 h},
           \\qquad h = \\epsilon_{fd} \\max(1, |p|),

whose truncation error is :math:`O(h^2)` and rounding error
:math:`O(\\epsilon_{mach} / h)`; the default :math:`\\epsilon_{fd} = 6\\cdot10^{-6}
\\approx \\epsilon_{mach}^{1/3}` balances the two. When ``jacobian`` is not given
each column j of :math:`F_u` is formed the same way with
:math:`h_j = \\epsilon_{fd} \\max(1, |u_j|)` (2 n residual evaluations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

__all__ = ["ContinuationProblem", "EvaluationCounter"]


@dataclass
class EvaluationCounter:
    """Mutable tally of user-function calls (internal bookkeeping of one run).

    Attributes
    ----------
    residual : int
        Calls of ``residual`` (finite differences included).
    jacobian : int
        Calls of ``jacobian`` (zero when the Jacobian is finite-differenced).
    monitor : int
        Calls of ``monitor``.
    """

    residual: int = 0
    jacobian: int = 0
    monitor: int = 0

    def add(self, n_residual: int = 0, n_jacobian: int = 0, n_monitor: int = 0) -> None:
        """Add call counts."""
        self.residual += int(n_residual)
        self.jacobian += int(n_jacobian)
        self.monitor += int(n_monitor)


def _monitor_dict(raw: Any, name: str) -> dict[str, np.ndarray]:
    if not isinstance(raw, Mapping):
        raise TypeError(f"{name} returned {type(raw).__name__}, expected a dict")
    return {str(k): np.asarray(v) for k, v in raw.items()}


def _check_callable(name: str, value: Any, required: bool) -> None:
    if value is None and not required:
        return
    if not callable(value):
        raise ValueError(f"{name}: must be callable, got {type(value).__name__}")


@dataclass(frozen=True)
class ContinuationProblem:
    """Parametrized system F(u, p) = 0 with optional derivatives and monitors.

    Parameters
    ----------
    residual : callable ``(u, p) -> (n,) array``
        The function F.
    jacobian : callable ``(u, p) -> (n, n) array``, optional
        State Jacobian :math:`F_u`. If None, central finite differences.
    dfdp : callable ``(u, p) -> (n,) array``, optional
        Parameter derivative :math:`F_p`. If None, central finite difference
        with the relative step ``fd_rel_step``.
    monitor : callable ``(u, p) -> dict``, optional
        Cheap quantities recorded at every branch point (scalars or arrays of
        a fixed shape), e.g. ``{"multipliers": complex array, "rms": float}``.
        The key ``"multipliers"`` is special: its values (Floquet multipliers
        :math:`\\mu_k`) define stability (all :math:`|\\mu_k| < 1`) and the
        multiplier bifurcation events.
    test_functions : callable ``(u, p, info) -> (m,) array``, optional
        User event functions :math:`\\phi_i(u, p)`; a sign change of
        :math:`\\phi_i` between two branch points is a special point of kind
        ``test_names[i]``. ``info`` is the monitor dict at (u, p) (empty if
        there is no monitor), so margins computed by the monitor can be reused.
    test_names : tuple of str
        One name per test function (required when ``test_functions`` is given).
    probe_monitor : callable ``(u, p, need) -> dict``, optional
        A cheaper monitor for the probes that locate a special point:
        ``need == "test_functions"`` (a sign change of a test function) must
        return what ``test_functions`` reads, ``need == "multipliers"`` (a
        multiplier event) the key ``"multipliers"``. The located point then
        gets the full ``monitor`` once. Without it every probe evaluates
        ``monitor``.
    final_residual : callable ``(u, p) -> (n,) array``, optional
        The same F, called instead of ``residual`` at an iterate the corrector
        expects to be its last one before a monitor is evaluated there (see
        :func:`~gearbif.continuation.newton.newton_bordered`): a problem whose
        monitor integrates the trajectory the residual integrates may compute
        the monitor's data in the same integration.
    describe : callable ``(u, p) -> str``, optional
        Human-readable description of the solution (what the orbit was doing),
        appended to stop reasons.
    p_min, p_max : float
        Parameter bounds; continuation stops on them (status ``"bound"``).
    fd_rel_step : float
        Relative step :math:`\\epsilon_{fd}` of the finite differences.
    name : str
        Free label.
    """

    residual: Callable[[np.ndarray, float], np.ndarray]
    jacobian: Callable[[np.ndarray, float], np.ndarray] | None = None
    dfdp: Callable[[np.ndarray, float], np.ndarray] | None = None
    monitor: Callable[[np.ndarray, float], Mapping[str, Any]] | None = None
    test_functions: Callable[[np.ndarray, float, Mapping[str, Any]], np.ndarray] | None = None
    test_names: tuple[str, ...] = ()
    probe_monitor: Callable[[np.ndarray, float, str], Mapping[str, Any]] | None = None
    final_residual: Callable[[np.ndarray, float], np.ndarray] | None = None
    describe: Callable[[np.ndarray, float], str] | None = None
    p_min: float = -math.inf
    p_max: float = math.inf
    fd_rel_step: float = 6e-6
    name: str = ""

    def __post_init__(self) -> None:
        _check_callable("residual", self.residual, True)
        _check_callable("jacobian", self.jacobian, False)
        _check_callable("dfdp", self.dfdp, False)
        _check_callable("monitor", self.monitor, False)
        _check_callable("test_functions", self.test_functions, False)
        _check_callable("probe_monitor", self.probe_monitor, False)
        _check_callable("final_residual", self.final_residual, False)
        _check_callable("describe", self.describe, False)
        names = tuple(self.test_names)
        if not all(isinstance(s, str) and s for s in names):
            raise ValueError(f"test_names: must be non-empty strings, got {names!r}")
        reserved = {"fold", "period_doubling", "neimark_sacker", "branch_point"}
        if reserved & set(names):
            raise ValueError(f"test_names: {sorted(reserved & set(names))} are reserved kinds")
        if len(set(names)) != len(names):
            raise ValueError(f"test_names: must be unique, got {names!r}")
        if self.test_functions is not None and not names:
            raise ValueError("test_names: must name each test function "
                             "when test_functions is given")
        object.__setattr__(self, "test_names", names)
        for field_name in ("p_min", "p_max"):
            value = getattr(self, field_name)
            if not isinstance(value, (int, float)) or math.isnan(value):
                raise ValueError(f"{field_name}: must be a number, got {value!r}")
        if not self.p_min < self.p_max:
            raise ValueError(f"p_min: must be < p_max, got p_min={self.p_min}, p_max={self.p_max}")
        if not (isinstance(self.fd_rel_step, float) and 0.0 < self.fd_rel_step < 1.0):
            raise ValueError(f"fd_rel_step: must be a float in (0, 1), got {self.fd_rel_step!r}")

    # ------------------------------------------------------------------ evaluation
    def evaluate_residual(self, u: np.ndarray, p: float,
                          counter: EvaluationCounter | None = None,
                          final: bool = False) -> np.ndarray:
        """F(u, p) as a float (n,) array; raises ValueError on a wrong shape.

        ``final``: the caller expects (u, p) to be its last iterate (``final_residual``
        is used if given)."""
        if counter is not None:
            counter.residual += 1
        fn = self.final_residual if final and self.final_residual is not None else self.residual
        value = np.asarray(fn(u, p), dtype=float)
        if value.shape != (u.size,):
            raise ValueError(f"residual returned shape {value.shape}, expected ({u.size},)")
        return value

    def evaluate_jacobian(self, u: np.ndarray, p: float,
                          counter: EvaluationCounter | None = None) -> np.ndarray:
        """F_u(u, p) as a float (n, n) array (finite differences if not given)."""
        n = u.size
        if self.jacobian is None:
            jac = np.empty((n, n))
            for j in range(n):
                h = self.fd_rel_step * max(1.0, abs(u[j]))
                up = u.copy()
                um = u.copy()
                up[j] += h
                um[j] -= h
                jac[:, j] = (self.evaluate_residual(up, p, counter)
                             - self.evaluate_residual(um, p, counter)) / (up[j] - um[j])
            return jac
        if counter is not None:
            counter.jacobian += 1
        jac = np.asarray(self.jacobian(u, p), dtype=float)
        if jac.shape != (n, n):
            raise ValueError(f"jacobian returned shape {jac.shape}, expected ({n}, {n})")
        return jac

    def evaluate_dfdp(self, u: np.ndarray, p: float,
                      counter: EvaluationCounter | None = None) -> np.ndarray:
        """F_p(u, p) as a float (n,) array (central difference if not given)."""
        if self.dfdp is None:
            h = self.fd_rel_step * max(1.0, abs(p))
            pp, pm = p + h, p - h
            return (self.evaluate_residual(u, pp, counter)
                    - self.evaluate_residual(u, pm, counter)) / (pp - pm)
        value = np.asarray(self.dfdp(u, p), dtype=float)
        if value.shape != (u.size,):
            raise ValueError(f"dfdp returned shape {value.shape}, expected ({u.size},)")
        return value

    def evaluate_monitor(self, u: np.ndarray, p: float,
                         counter: EvaluationCounter | None = None) -> dict[str, np.ndarray]:
        """Monitor dict with values converted to numpy arrays ({} if no monitor)."""
        if self.monitor is None:
            return {}
        if counter is not None:
            counter.monitor += 1
        return _monitor_dict(self.monitor(u, p), "monitor")

    def evaluate_probe_monitor(self, u: np.ndarray, p: float, need: str,
                               counter: EvaluationCounter | None = None) -> dict[str, np.ndarray]:
        """``probe_monitor(u, p, need)`` if given, else the full monitor."""
        if self.probe_monitor is None:
            return self.evaluate_monitor(u, p, counter)
        if counter is not None:
            counter.monitor += 1
        return _monitor_dict(self.probe_monitor(u, p, need), "probe_monitor")

    def evaluate_test_functions(self, u: np.ndarray, p: float,
                                info: Mapping[str, Any]) -> np.ndarray:
        """Test-function values as a float (m,) array (empty if none)."""
        if self.test_functions is None:
            return np.zeros(0)
        value = np.asarray(self.test_functions(u, p, info), dtype=float).ravel()
        if value.size != len(self.test_names):
            raise ValueError(f"test_functions returned {value.size} values, "
                             f"expected {len(self.test_names)} (test_names={self.test_names})")
        return value

    def describe_point(self, u: np.ndarray, p: float) -> str:
        """``describe(u, p)`` or '' (never raises: a failing hook is reported in the text)."""
        if self.describe is None:
            return ""
        try:
            return str(self.describe(u, p))
        except Exception as exc:  # the hook is only for messages
            return f"(describe raised {type(exc).__name__}: {exc})"
