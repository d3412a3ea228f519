"""The rules of a regime verdict: one documented priority, thresholds with their reasons.

The verdict pipeline (:mod:`gearbif.analysis.verdict`) gathers evidence about
the attractor reached from a start state of a periodically forced system (one
forcing period T); :func:`decide` turns it into a verdict. The evidence is
ranked: a higher-ranked piece that is conclusive decides, lower-ranked pieces
never overrule it, and each one that disagrees is reported as a contradiction
and lowers the confidence. When no piece is conclusive the verdict is
``undetermined`` with the reason; ``not_settled`` is kept for a response that
visibly still drifts or sits on an orbit it is leaving.

Evidence, by rank
-----------------
1. **A periodic orbit by proof**: Newton shooting on the k-th iterate of the
   stroboscopic map converged (k <= ``k_max``), every Floquet multiplier is
   inside the unit circle with margin, :math:`\\max|\\mu| \\le 1 - \\mu_m`, and
   the trajectory approaches the orbit (its distance shrank). A hyperbolic
   attracting fixed point of :math:`P^k` attracts its neighbourhood: this is a
   proof up to the shooting tolerance, not a statistic.
2. **The largest Lyapunov exponent** :math:`\\lambda_1` with its batch-means
   standard error :math:`\\sigma`, per forcing period :math:`\\Lambda =
   \\lambda_1 T`, :math:`s = \\sigma T`:

   * *positive* if :math:`\\Lambda - n_\\sigma s > 0` and :math:`\\Lambda > \\Lambda_0`;
   * *negative* if :math:`\\Lambda + n_\\sigma s < 0` and :math:`\\Lambda < -\\Lambda_0`;
   * *zero* if :math:`|\\Lambda| + n_\\sigma s \\le \\Lambda_0`: the whole
     confidence interval lies in the band of exponents that no finite run can
     tell from 0 (a torus has :math:`\\lambda_1 = 0` exactly);
   * *unresolved* otherwise: the sign is not known.
3. **The geometry of the stroboscopic section** (the latest samples):
   *points* (the samples repeat with a period k <= ``k_max``), *curve* (a
   closed curve: correlation dimension near 1, locally one-dimensional,
   :func:`~gearbif.analysis.poincare.is_closed_curve`) or *cloud*.
4. **The 0-1 test** K, combined over scaled principal observables
   (:func:`~gearbif.analysis.zero_one.zero_one_test_multi`): *chaotic*
   above ``zero_one_chaos``, *regular* below ``zero_one_regular``.
5. **The spectrum**: incommensurate peaks (not p/q multiples of the forcing
   frequency with q <= ``k_max``) or not.

Decision table (first row that applies)
---------------------------------------
====  ============================================  ============================
rule  evidence                                      verdict
====  ============================================  ============================
P     periodic orbit by proof (rank 1)              periodic (k)
D     drift of the samples above ``drift_max``      not_settled: still on its way
                                                    (converging, or leaving an orbit)
S     lambda_1 positive, section *points*           not_settled: on an orbit it is
                                                    leaving (unstable)
C     lambda_1 positive and section not *points*    chaotic
Q     lambda_1 zero and section *curve*             quasiperiodic
N     lambda_1 negative, section *points*           periodic (k) by the samples
                                                    (no proof: confidence <= 1/2)
U     otherwise                                     undetermined, with the reason
====  ============================================  ============================

Rule D comes before the Lyapunov rules: a trajectory leaving an unstable orbit has a
positive exponent (the orbit's) while it drifts towards an attractor that may well be
periodic. Rule U covers: the sign of lambda_1 not resolved within the budget; lambda_1
zero but the section a cloud (a higher torus, or chaos too weak to resolve);
lambda_1 negative without a period <= k_max and no drift (a long period, or
convergence slower than the budget). With ``final=False`` (more budget left)
rules C, Q and N wait until the section statistics have stopped changing
between blocks (``stable``), and U is returned as ``pending``.

Contradictions (lower ranks disagreeing with the decision) are listed; each
multiplies the confidence by ``contradiction_factor``. Confidence of the
deciding piece: rule P, 1; rules C and Q, from the margin of lambda_1 in
standard errors, :math:`\\tfrac12 + \\tfrac12\\min(1, (z - n_\\sigma)/n_\\sigma)`
with :math:`z = \\Lambda/s` (C) or :math:`z = (\\Lambda_0 - |\\Lambda|)/s` (Q);
rule N, 1/2; not_settled and undetermined, 0.

Thresholds and their reasons (:class:`VerdictThresholds`)
---------------------------------------------------------
``k_max = 16``: periods up to 16 forcing periods are tested by shooting and
in the samples; longer ones are rare and cost k periods per flow map.
``mu_margin = 1e-4``: far above the error of the multipliers of a monodromy
integrated at rtol 1e-10 (about 1e-8), so a margin larger than it is real.
``n_sigma = 3``: the sign of lambda_1 is decided at three standard errors
(0.13 % one-sided for a normal estimate).
``zero_band = 3e-3`` per period: a torus' finite-time exponent decays like
1/N; on the paper's full model the weakest chaos found has Lambda = 0.015,
five times above the band, and the Lyapunov time then is ~50 periods.
``drift_max = 0.25``: the two halves of the samples differ by a quarter of
their spread: a transient, not a stationary attractor.
``zero_one_chaos = 0.8``, ``zero_one_regular = 0.2``: Gottwald & Melbourne's
K is ~1 for chaos and ~0 for regular motion; in between is inconclusive.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

__all__ = ["VerdictThresholds", "OrbitEvidence", "LyapunovEvidence", "SectionEvidence",
           "Decision", "lyapunov_category", "decide", "REGIMES"]

REGIMES = ("periodic", "quasiperiodic", "chaotic", "not_settled", "undetermined")


@dataclass(frozen=True)
class VerdictThresholds:
    """Thresholds of the decision rules (module docstring: the reason of each)."""

    k_max: int = 16
    mu_margin: float = 1e-4
    n_sigma: float = 3.0
    zero_band: float = 3e-3
    drift_max: float = 0.25
    zero_one_chaos: float = 0.8
    zero_one_regular: float = 0.2
    contradiction_factor: float = 0.75

    def __post_init__(self):
        from ..model.case import CaseError

        if not (isinstance(self.k_max, int) and 1 <= self.k_max <= 64):
            raise CaseError(f"thresholds.k_max: must be an integer in 1..64, got {self.k_max!r}")
        for name in ("mu_margin", "n_sigma", "zero_band", "drift_max", "contradiction_factor"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise CaseError(f"thresholds.{name}: must be a positive number, got {v!r}")
        if not 0 < self.zero_one_regular < self.zero_one_chaos < 1:
            raise CaseError("thresholds: need 0 < zero_one_regular < zero_one_chaos < 1")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class OrbitEvidence:
    """A periodic orbit found by shooting from the trajectory.

    ``max_multiplier`` is max |mu|; ``distance`` the trajectory's distance to
    the orbit relative to the state scale, before and after ``approach_periods``
    more periods (None when not checked); ``symmetric`` whether the orbit keeps
    the gear's cyclic symmetry (None: not applicable).
    """

    period: int
    converged: bool
    stable: bool
    max_multiplier: float
    multipliers: tuple = ()
    distance: float | None = None
    distance_after: float | None = None
    approach_periods: int = 0
    expected_ratio: float | None = None
    symmetric: bool | None = None
    unstable_breaks_symmetry: bool | None = None
    residual: float | None = None
    iterations: int = 0
    status: str = "converged"

    @property
    def approached(self) -> bool:
        r"""The trajectory came closer to the orbit as a stable orbit draws it, or sits on it.

        With the predicted contraction :math:`\rho = \max|\mu|^{m/k}` over the m
        periods of the check, approached means :math:`d_1 \le d_0 \max(\rho^{1/2}, 1/2)`
        (at least the square root of the predicted factor in log terms, or half),
        or :math:`d_1 \le 10^{-7}` of the state scale (on the orbit up to the
        integration error).
        """
        if self.distance is None or self.distance_after is None:
            return False
        if self.distance_after <= 1e-7:
            return True
        rho = self.expected_ratio if self.expected_ratio is not None else 0.25
        return self.distance_after <= self.distance * max(np.sqrt(rho), 0.5) if rho < 1 \
            else False

    def proves_periodic(self, th: VerdictThresholds) -> bool:
        return (self.converged and self.stable and self.max_multiplier <= 1.0 - th.mu_margin
                and self.approached)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["multipliers"] = [[float(np.real(m)), float(np.imag(m))] for m in self.multipliers]
        return d


@dataclass(frozen=True)
class LyapunovEvidence:
    """lambda_1 [1/s] with its standard error, averaged over ``periods`` forcing periods."""

    exponent: float
    error: float
    periods: int
    forcing_period: float

    @property
    def per_period(self) -> float:
        return self.exponent * self.forcing_period

    @property
    def error_per_period(self) -> float:
        return self.error * self.forcing_period

    def to_dict(self) -> dict:
        return {"exponent": self.exponent, "error": self.error, "periods": self.periods,
                "per_period": self.per_period, "error_per_period": self.error_per_period}


@dataclass(frozen=True)
class SectionEvidence:
    """Statistics of the latest stroboscopic samples.

    ``geometry`` is "points" (period ``period``), "curve" or "cloud";
    ``dimension`` the correlation dimension, ``distinct_fraction`` the share of
    distinct points; ``drift`` the half-to-half drift; ``zero_one_k`` the
    combined 0-1 K (None: not computed); ``incommensurate`` whether the
    spectrum has peaks off every p/q (None: no spectrum); ``stable`` whether
    these statistics agree with those of the previous block.
    """

    n_samples: int
    geometry: str
    period: int | None = None
    dimension: float | None = None
    distinct_fraction: float | None = None
    drift: float = 0.0
    zero_one_k: float | None = None
    incommensurate: bool | None = None
    stable: bool = False

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Decision:
    """What the rules decided: regime, period, confidence, the rule, reasons, contradictions.

    ``pending``: no conclusive evidence yet but budget left (the pipeline goes on).
    """

    regime: str
    period: int | None
    confidence: float
    rule: str
    reasons: tuple = ()
    contradictions: tuple = ()
    pending: bool = False

    def to_dict(self) -> dict:
        return {"regime": self.regime, "period": self.period, "confidence": self.confidence,
                "rule": self.rule, "reasons": list(self.reasons),
                "contradictions": list(self.contradictions), "pending": self.pending}


def lyapunov_category(lyap: LyapunovEvidence | None, th: VerdictThresholds) -> str:
    """"positive", "negative", "zero", "unresolved" or "unknown" (module docstring, rank 2)."""
    if lyap is None or not np.isfinite(lyap.exponent):
        return "unknown"
    lam, s = lyap.per_period, lyap.error_per_period
    if not np.isfinite(s):
        return "unresolved"
    if lam - th.n_sigma * s > 0.0 and lam > th.zero_band:
        return "positive"
    if lam + th.n_sigma * s < 0.0 and lam < -th.zero_band:
        return "negative"
    if abs(lam) + th.n_sigma * s <= th.zero_band:
        return "zero"
    return "unresolved"


def _lyap_text(lyap: LyapunovEvidence | None) -> str:
    if lyap is None:
        return "lambda_1 not estimated (too few periods within the budget)"
    return (f"lambda_1 = {lyap.exponent:.4g} +- {lyap.error:.2g} 1/s "
            f"(lambda_1 T = {lyap.per_period:.4g} +- {lyap.error_per_period:.2g}) "
            f"over {lyap.periods} periods")


def _margin_confidence(z: float, n_sigma: float) -> float:
    return float(0.5 + 0.5 * min(1.0, max(0.0, (z - n_sigma) / n_sigma)))


def decide(orbit: OrbitEvidence | None, lyap: LyapunovEvidence | None,
           section: SectionEvidence | None, th: VerdictThresholds | None = None, *,
           final: bool = True, unstable_orbits: tuple = ()) -> Decision:
    """The verdict of the evidence by the decision table of the module docstring.

    Parameters
    ----------
    orbit : the periodic orbit found by shooting from the trajectory, or None.
    lyap : lambda_1 with its error, or None.
    section : statistics of the latest stroboscopic samples, or None.
    final : no budget left: undetermined instead of pending.
    unstable_orbits : converged unstable orbits met on the way (reported).
    """
    th = th or VerdictThresholds()
    cat = lyapunov_category(lyap, th)
    geom = section.geometry if section is not None else None
    reasons: list[str] = []
    if orbit is not None and orbit.proves_periodic(th):
        reasons.append(f"Newton shooting converged to a period-{orbit.period} orbit with max "
                       f"|mu| = {orbit.max_multiplier:.6f} < 1 (all Floquet multipliers inside "
                       f"the unit circle); the trajectory approached it (distance "
                       f"{orbit.distance:.3g} -> {orbit.distance_after:.3g} of the state scale)")
        return _with_contradictions(Decision("periodic", orbit.period, 1.0, "P", tuple(reasons)),
                                    cat, section, th, lyap)
    for o in unstable_orbits:
        reasons.append(f"an unstable period-{o.period} orbit (max |mu| = {o.max_multiplier:.4g}"
                       + ("" if o.symmetric is None else
                          ", symmetric" if o.symmetric else ", not symmetric") + ") was found "
                       "near the trajectory")
    lt = _lyap_text(lyap)
    if section is not None and section.drift > th.drift_max:
        reasons.append(f"the samples still drift (half-to-half drift {section.drift:.3g} > "
                       f"{th.drift_max:g}); {lt}")
        return Decision("not_settled", None, 0.0, "D", tuple(reasons), pending=not final)
    if cat == "positive" and geom == "points":
        reasons.append(f"{lt} is positive but the samples repeat with period {section.period}: "
                       "the trajectory is on an unstable orbit it is leaving")
        return Decision("not_settled", None, 0.0, "S", tuple(reasons), pending=not final)
    if cat == "positive":
        z = lyap.per_period / lyap.error_per_period if lyap.error_per_period > 0 else np.inf
        reasons.append(f"{lt}: positive beyond {th.n_sigma:g} standard errors")
        if section is not None and not section.stable and not final:
            return Decision("undetermined", None, 0.0, "C", tuple(reasons), pending=True)
        return _with_contradictions(
            Decision("chaotic", None, _margin_confidence(z, th.n_sigma), "C", tuple(reasons)),
            cat, section, th, lyap)
    if cat == "zero" and geom == "curve":
        s = lyap.error_per_period
        z = (th.zero_band - abs(lyap.per_period)) / s if s > 0 else np.inf
        reasons.append(f"{lt}: zero within the band +-{th.zero_band:g} per period, and the "
                       f"section is a closed curve (correlation dimension {section.dimension:.3f})")
        if not section.stable and not final:
            return Decision("undetermined", None, 0.0, "Q", tuple(reasons), pending=True)
        return _with_contradictions(
            Decision("quasiperiodic", None, _margin_confidence(z, th.n_sigma), "Q",
                     tuple(reasons)), cat, section, th, lyap)
    if cat == "negative" and geom == "points":
        reasons.append(f"{lt}: negative, and the samples repeat with period {section.period}; "
                       "shooting gave no proof")
        if not final and section is not None and not section.stable:
            return Decision("undetermined", None, 0.0, "N", tuple(reasons), pending=True)
        return _with_contradictions(
            Decision("periodic", section.period, 0.5, "N", tuple(reasons)), cat, section, th, lyap)
    # rule U
    if cat in ("unresolved", "unknown"):
        reasons.append(f"{lt}: sign not resolved" if lyap is not None else lt)
    elif cat == "zero":
        what = {"points": f"a set of repeating points (period {section.period})",
                "cloud": "a cloud"}.get(geom, "not known")
        reasons.append(f"{lt}: zero, but the section is {what}, not a closed curve: a higher "
                       "torus, an orbit too weakly attracting for the budget, or chaos too weak "
                       "to resolve")
    elif cat == "negative":
        reasons.append(f"{lt}: negative, but no period <= {th.k_max} in the samples or by "
                       "shooting, and no drift: a longer period, or slower convergence")
    elif cat == "positive":   # (section unknown) unreachable above, kept for completeness
        reasons.append(lt)
    return Decision("undetermined", None, 0.0, "U", tuple(reasons), pending=not final)


def _with_contradictions(dec: Decision, cat: str, section: SectionEvidence | None,
                         th: VerdictThresholds, lyap) -> Decision:
    """Lower-ranked evidence that disagrees with ``dec``: listed, each lowers the confidence."""
    out = []
    r = dec.regime
    if dec.rule == "P" and cat == "positive":
        out.append(f"{_lyap_text(lyap)} is positive (the orbit is attracting by its multipliers)")
    if section is not None and dec.rule != "P":
        # (a proof stands on the orbit, not on samples of the approach to it)
        g = section.geometry
        if r == "chaotic" and g == "curve":
            out.append("the section is a closed curve (as of a torus)")
        if r == "quasiperiodic" and g == "cloud":
            out.append("the section is a cloud")
        k = section.zero_one_k
        if k is not None:
            if r == "chaotic" and k < th.zero_one_regular:
                out.append(f"the 0-1 test says regular (K = {k:.3f})")
            if r in ("periodic", "quasiperiodic") and k > th.zero_one_chaos:
                out.append(f"the 0-1 test says chaotic (K = {k:.3f})")
        if section.incommensurate is not None:
            if r == "periodic" and section.incommensurate:
                out.append("the spectrum has peaks off every p/q multiple of the forcing frequency")
            if r == "quasiperiodic" and not section.incommensurate:
                out.append("every spectral peak is a p/q multiple of the forcing frequency")
    conf = dec.confidence * th.contradiction_factor ** len(out)
    return Decision(dec.regime, dec.period, float(conf), dec.rule, dec.reasons, tuple(out),
                    dec.pending)
