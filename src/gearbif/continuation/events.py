"""Event tests along a branch and their location by bracketing in arclength.

Multiplier events
-----------------
With Floquet multipliers :math:`\\mu_k` at each point (``monitor()["multipliers"]``)
three counts are kept, each over multipliers *outside* the unit circle,
:math:`|\\mu| > 1 + \\epsilon`:

* ``period_doubling`` - real multipliers with Re mu < 0 (a real multiplier
  leaving or entering through -1),
* ``branch_point``   - real multipliers with Re mu > 0 (through +1; at a fold
  this is the fold itself and is reported as ``"fold"`` instead),
* ``neimark_sacker`` - complex multipliers (a pair through :math:`e^{\\pm i\\omega}`).

A change of one count between two branch points is an event of that kind. A
complex pair outside the circle that collides on the real axis changes two
counts but not the total number of unstable multipliers; such events are
discarded after location (no multiplier crossed the circle).

Location
--------
Between the left point :math:`x_L` and the right point :math:`x_R` the branch
is parametrized by the chord coordinate

.. math::  s(x) = \\langle d, x - x_L \\rangle_\\theta, \\qquad
           d = \\frac{x_R - x_L}{\\|x_R - x_L\\|_\\theta},

each probe solving F = 0, s(x) = s with the bordered corrector. A bracket
[s_a, s_b] with the event between a and b is shrunk by regula falsi with the
Illinois modification on a continuous test value (tangent p-component,
|mu| - 1 of the critical multiplier, the user test function), falling back to
bisection whenever the secant estimate leaves the bracket or two iterations
failed to halve it; a secant estimate closer than tol_s / 2 to an end is moved
to that distance, so that an end converging onto the root is bracketed from the
other side by the next probe. Which side a probe lies on is decided by the discrete
indicator (sign of the value, or the multiplier count), so the method is
robust even if the continuous value is not.

``method="interpolation"`` needs fewer probes on a smooth test value: the
estimate is the inverse quadratic interpolation

.. math::  s^* = \\sum_{i} s_i \\prod_{j \\ne i} \\frac{g_j}{g_j - g_i}

through the last three probes (the first one through the point before the step,
``history``, and the step's ends: an error :math:`O(h^3)` instead of the chord's
:math:`O(h^2)`), the secant of the bracket ends when it leaves the bracket, and
bisection only when a step fails to shrink to half of the step before the last
(Brent's safeguard), so that an iteration converging from one side is not
interrupted. Near the root a probe is placed at least 0.45 of the tolerance from
the ends, the tolerance in s being ``max(tol_s, tol_p / |dp/ds|)`` when ``use_p``
(|dp/ds| of the bracket): a probe past a root that an end already sits on then
closes the bracket in one step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

__all__ = ["MULTIPLIER_KINDS", "LOCATE_METHODS", "multiplier_counts", "critical_multiplier",
           "Probe", "BracketResult", "bracket_search", "inverse_quadratic_root"]

MULTIPLIER_KINDS = ("period_doubling", "neimark_sacker", "branch_point")

LOCATE_METHODS = ("regula_falsi", "interpolation")
"""Root finders of :func:`bracket_search` (see the module docstring)."""


def _classes(multipliers: np.ndarray, real_tol: float) -> dict[str, np.ndarray]:
    mu = np.asarray(multipliers).astype(complex).ravel()
    is_real = np.abs(mu.imag) <= real_tol * np.maximum(1.0, np.abs(mu))
    return {"period_doubling": is_real & (mu.real < 0),
            "branch_point": is_real & (mu.real >= 0),
            "neimark_sacker": ~is_real}


def multiplier_counts(multipliers: np.ndarray, tol: float = 0.0,
                      real_tol: float = 1e-8) -> dict[str, int]:
    """Count multipliers outside the unit circle, by class.

    Parameters
    ----------
    multipliers : array_like (k,)
        Floquet multipliers (real or complex).
    tol : float
        |mu| > 1 + tol counts as outside.
    real_tol : float
        |Im mu| <= real_tol * max(1, |mu|) counts as real.

    Returns
    -------
    dict
        ``{"period_doubling": int, "neimark_sacker": int, "branch_point": int,
        "unstable": int}`` (``unstable`` = total outside).
    """
    mu = np.asarray(multipliers).astype(complex).ravel()
    outside = np.abs(mu) > 1.0 + tol
    counts = {k: int(np.sum(outside & m)) for k, m in _classes(mu, real_tol).items()}
    counts["unstable"] = int(np.sum(outside))
    return counts


def critical_multiplier(multipliers: np.ndarray, kind: str,
                        real_tol: float = 1e-8) -> tuple[int, complex, float]:
    """The multiplier of class ``kind`` closest to the unit circle.

    Returns
    -------
    index : int
        Index into ``multipliers`` (-1 if the class is empty).
    value : complex
        The multiplier (nan if none).
    distance : float
        Signed distance |mu| - 1 (nan if none). For ``neimark_sacker`` the
        member with Im mu >= 0 of the pair is returned.
    """
    mu = np.asarray(multipliers).astype(complex).ravel()
    mask = _classes(mu, real_tol)[kind]
    if kind == "neimark_sacker":
        mask = mask & (mu.imag >= 0)
    candidates = np.flatnonzero(mask)
    if candidates.size == 0:
        return -1, complex(math.nan, math.nan), math.nan
    dist = np.abs(mu[candidates]) - 1.0
    j = int(candidates[np.argmin(np.abs(dist))])
    return j, complex(mu[j]), float(abs(mu[j]) - 1.0)


@dataclass(frozen=True)
class Probe:
    """A corrected point at chord coordinate s during location.

    Attributes
    ----------
    s : float
        Chord coordinate.
    p : float
        Parameter of the point.
    value : float
        Continuous test value (sign change expected across the event).
    right : bool
        The point lies past the event (discrete indicator differs from the left point).
    payload : Any
        Whatever the caller needs back (the corrected point).
    """

    s: float
    p: float
    value: float
    right: bool
    payload: Any = None


@dataclass(frozen=True)
class BracketResult:
    """Final bracket of :func:`bracket_search`.

    Attributes
    ----------
    left, right : Probe
        Bracket ends (left: same side as the start, right: past the event).
    iterations : int
        Probes evaluated.
    converged : bool
        Tolerance reached (False: max iterations or a probe failed).
    reason : str
    """

    left: Probe
    right: Probe
    iterations: int
    converged: bool
    reason: str

    def best(self) -> Probe:
        """The end with the smaller |value| (the right end if values are not finite)."""
        a, b = abs(self.left.value), abs(self.right.value)
        if math.isfinite(a) and (not math.isfinite(b) or a < b):
            return self.left
        return self.right


def inverse_quadratic_root(points) -> float | None:
    """s where the inverse interpolation of (s_i, g_i) through 2 or 3 points gives g = 0.

    Three points with distinct finite values: the quadratic s(g) (module docstring); two:
    the secant. None if the values are not finite or not distinct.
    """
    pts = [(q.s, q.value) for q in points]
    if len(pts) < 2 or not all(math.isfinite(v) for _, v in pts):
        return None
    values = [v for _, v in pts]
    if len(set(values)) < len(values):
        return None
    root = 0.0
    for i, (si, vi) in enumerate(pts):
        weight = 1.0
        for j, (_, vj) in enumerate(pts):
            if j != i:
                weight *= vj / (vj - vi)
        root += si * weight
    return root if math.isfinite(root) else None


def bracket_search(probe: Callable[[float, Probe, Probe], Probe | None], left: Probe, right: Probe,
                   *, tol_s: float, tol_p: float, use_p: bool, max_iter: int,
                   method: str = "regula_falsi", history: tuple = ()) -> BracketResult:
    """Shrink [left.s, right.s] around an event.

    Parameters
    ----------
    probe : callable ``(s, a, b) -> Probe or None``
        Corrects the branch point at chord coordinate s (a, b: current bracket
        ends, for the initial guess); None if the corrector failed.
    left, right : Probe
        Initial bracket (``left.right`` False, ``right.right`` True).
    tol_s : float
        Stop when right.s - left.s <= tol_s.
    tol_p : float
        ... or, if ``use_p``, when |right.p - left.p| <= tol_p.
    max_iter : int
        Maximum number of probes.
    method : {"regula_falsi", "interpolation"}
        Illinois regula falsi on the bracket ends with bisection when two probes
        failed to halve the bracket, or inverse quadratic interpolation with
        Brent's safeguard (module docstring).
    history : tuple of Probe
        ``"interpolation"`` only: points outside the bracket (e.g. the branch point
        before the step, s < 0) for the first estimates.
    """
    if method not in LOCATE_METHODS:
        raise ValueError(f"method: must be one of {LOCATE_METHODS}, got {method!r}")
    a, b = left, right
    fa, fb = a.value, b.value
    kept = ""
    widths: list[float] = []
    recent = [*history, a, b]       # probes in the order evaluated (interpolation)
    steps: list[float] = []         # distances between consecutive probes (interpolation)
    for it in range(max_iter + 1):
        width = b.s - a.s
        if width <= tol_s:
            return BracketResult(a, b, it, True, f"arclength bracket {width:.2e} <= {tol_s:.1e}")
        if use_p and abs(b.p - a.p) <= tol_p:
            return BracketResult(a, b, it, True,
                                 f"parameter bracket {abs(b.p - a.p):.2e} <= {tol_p:.1e}")
        if it == max_iter:
            break
        mid = 0.5 * (a.s + b.s)
        if method == "interpolation":
            s_try = _interpolation_step(a, b, recent, steps, tol_s, tol_p, use_p)
        else:
            s_try = _regula_falsi_step(a, b, fa, fb, widths, tol_s)
        widths.append(width)
        q = probe(s_try, a, b)
        if q is None and s_try != mid:
            q = probe(mid, a, b)
        if q is None:
            return BracketResult(a, b, it + 1, False, "corrector failed inside the bracket")
        steps.append(abs(q.s - recent[-1].s))
        recent.append(q)
        if q.right:
            b, fb = q, q.value
            if kept == "a":
                fa *= 0.5
            kept = "a"
        else:
            a, fa = q, q.value
            if kept == "b":
                fb *= 0.5
            kept = "b"
    return BracketResult(a, b, max_iter, False,
                         f"bracket not below tolerance after {max_iter} probes")


def _regula_falsi_step(a: Probe, b: Probe, fa: float, fb: float, widths: list,
                       tol_s: float) -> float:
    """The next probe of the Illinois method (``fa``, ``fb``: the ends' scaled values)."""
    width = b.s - a.s
    s_try = 0.5 * (a.s + b.s)
    stalled = len(widths) >= 2 and width > 0.5 * widths[-2]
    estimate = None
    if not stalled and math.isfinite(fa) and math.isfinite(fb):
        if fa == 0.0:
            estimate = a.s
        elif fb == 0.0:
            estimate = b.s
        elif fa * fb < 0:
            estimate = (a.s * fb - b.s * fa) / (fb - fa)
    if estimate is not None and a.s <= estimate <= b.s:
        # never probe closer than tol_s / 2 to an end: an end sitting on the root is then
        # bracketed from the other side in one more probe (step past by the tolerance)
        margin = min(0.5 * tol_s, 0.25 * width)
        s_try = min(max(estimate, a.s + margin), b.s - margin)
    return s_try


def _interpolation_step(a: Probe, b: Probe, recent: list, steps: list, tol_s: float,
                        tol_p: float, use_p: bool) -> float:
    """The next probe of the interpolation method (module docstring)."""
    width = b.s - a.s
    mid = 0.5 * (a.s + b.s)
    tol = tol_s
    if use_p and abs(b.p - a.p) > 0.0:
        tol = max(tol_s, tol_p * width / abs(b.p - a.p))

    def inside(s):
        return s is not None and a.s <= s <= b.s

    estimate = inverse_quadratic_root(recent[-3:])
    if not inside(estimate):
        estimate = inverse_quadratic_root([a, b])
    if not inside(estimate):
        return mid
    step = abs(estimate - recent[-1].s)
    if len(steps) >= 2 and step > 0.5 * steps[-2] and step > tol:
        return mid                  # not converging fast: bisection (Brent's safeguard)
    margin = min(0.45 * tol, 0.25 * width)
    return min(max(estimate, a.s + margin), b.s - margin)
