"""Classify a steady response as periodic, quasiperiodic, chaotic or not settled.

The classifier combines independent pieces of evidence about one recorded
response of a forced system: the stroboscopic (once-per-forcing-period)
samples :math:`x_i`, and optionally the largest Lyapunov exponent
:math:`\\lambda_1` [1/s] with its error, the 0-1 test value K, and spectral
peaks.  :math:`\\lambda_1` is made dimensionless with the forcing period
:math:`T`: :math:`\\Lambda = \\lambda_1 T` is the mean log-growth of
perturbations per forcing period.

Pieces of evidence (defaults of :class:`RegimeThresholds` in brackets)
--------------------------------------------------------------------
period
    :func:`~gearbif.analysis.poincare.stroboscopic_period`: smallest
    :math:`k \\le k_{max}` [16] with :math:`\\max_i\\lVert x_{i+k}-x_i\\rVert \\le
    \\max(\\mathrm{rtol}\\,s, \\mathrm{atol})` [rtol 1e-3], :math:`s` the RMS spread.
Lyapunov sign
    with :math:`E = \\sigma_n \\cdot \\mathrm{err}\\,T` [:math:`\\sigma_n = 2`]:
    *positive* if :math:`\\Lambda > \\max(\\Lambda_c, E)` [:math:`\\Lambda_c =
    0.01`], *negative* if :math:`\\Lambda < -\\max(\\Lambda_0, E)`
    [:math:`\\Lambda_0 = 0.01`], else *zero* (zero within its error).
0-1 test
    K given, or computed when :math:`n \\ge 100` by
    :func:`~gearbif.analysis.zero_one.zero_one_test_multi` (fixed seed) on the
    :func:`~gearbif.analysis.zero_one.principal_observables` of the samples:
    the principal components with at least a fraction [1e-3] of the first
    one's standard deviation (at most [6]), each scaled to unit variance, K
    per component and combined by the maximum (a regular component that
    dominates the variance must not hide chaos in a smaller one; the floor
    keeps solver-noise components out, which would read as diffusion).  Not
    computed for period 1 (the residual fluctuation of period-1 samples is
    noise).  *chaotic* if :math:`K > K_c` [0.8], *regular* if
    :math:`K < K_r` [0.2], else *ambiguous*; a computed K whose observables
    all look oversampled (status ``"oversampled"``) is *unusable* and does
    not vote.
geometry
    :func:`~gearbif.analysis.poincare.is_closed_curve` (only when no period is
    found; :math:`n \\ge 50`): *points* if the samples repeat (few distinct
    points), *curve* if they lie on a closed curve with :math:`D_2 \\approx 1`,
    otherwise *cloud* (strong if :math:`D_2 > D_c` [1.2] or the points are
    clearly not locally one-dimensional).
spectrum
    peak frequencies and the forcing frequency given:
    :func:`~gearbif.analysis.spectrum.peak_ratio_incommensurate` with
    :math:`q_{max} = k_{max}` [tol 1e-3]: *incommensurate* if any peak is off
    every :math:`p/q`, else *commensurate*.
drift
    ``transient_drift`` given, or computed from the two halves of the samples,
    :math:`\\delta = \\max(\\lVert\\bar x^{(1)} - \\bar x^{(2)}\\rVert,
    |s^{(1)} - s^{(2)}|)/s` (means and RMS spreads of the halves).

Decision rules (first that applies)
-----------------------------------
1. **periodic** (period k) if a period :math:`k \\le k_{max}` is found and
   :math:`\\Lambda` is not *positive*; **not_settled** if it is (repeating
   samples with a positive exponent: an unstable orbit or too short a record).
2. **not_settled** if :math:`\\delta > \\delta_{max}` [0.25].
3. **periodic** (long period m) if the geometry says *points* (m distinct
   clusters), :math:`\\Lambda` is not *positive* and the samples repeat
   with period m.
4. **chaotic** if :math:`\\Lambda` is *positive*.
5. **chaotic** if K > :math:`K_c` and the geometry is a *cloud*, unless the
   Lyapunov exponent is significantly negative (then rule 6: an attracting
   response that has not settled yet).
6. **not_settled** if :math:`\\Lambda` is *negative*: an attracting response
   without a period :math:`\\le k_{max}` is still converging (or has a
   longer period).
7. **quasiperiodic** if :math:`\\Lambda` is *zero* or unknown, K is not above
   :math:`K_c`, and the section is a *curve* or the spectrum has
   *incommensurate* peaks.
8. otherwise the regime with the largest net vote below, ties and no votes
   giving **not_settled** (inconclusive: record longer).

Confidence
----------
Each available piece :math:`i` (period, Lyapunov, 0-1, geometry, spectrum)
votes for a set of regimes with a strength :math:`w_i \\in [0.5, 1]` that
grows with its margin from the threshold,
:math:`w = \\min(1, \\tfrac12 + \\tfrac12\\,\\mathrm{margin}/\\mathrm{scale})`
(an ambiguous K abstains with :math:`w = 0.5` against every regime).  For the
chosen regime R,

.. math:: \\mathrm{confidence} = \\mathrm{clip}\\Big(
          \\frac{\\sum_{i \\ni R} w_i - \\sum_{i \\not\\ni R} w_i}
               {\\max(n_{pieces}, 2)},\\ 0,\\ 1\\Big),

so one piece of evidence alone gives at most 1/2, and agreeing pieces with
comfortable margins give 1 (each dissenting piece costs as much as an
agreeing one adds).  For *not_settled* from the drift rule the
confidence is the drift's own strength.  Everything is deterministic: the
same evidence gives the same classification.

Noise versus chaos
------------------
Measurement or integration noise above the period tolerance makes a
periodic response look like a cloud with K ≈ 1.  Set ``period_atol`` to the
accuracy of the samples (e.g. a few times the integrator's absolute
tolerance on the state) so that such responses are caught by rule 1, and
supply the Lyapunov exponent when it is available.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gearbif.analysis.poincare import (
    attractor_spread,
    count_distinct_points,
    is_closed_curve,
    stroboscopic_period,
)
from gearbif.analysis.spectrum import peak_ratio_incommensurate
from gearbif.analysis.zero_one import DEFAULT_ZERO_ONE_SEED, principal_observables, zero_one_test_multi
from gearbif.model.case import CaseError

__all__ = [
    "REGIMES",
    "RegimeEvidence",
    "RegimeThresholds",
    "RegimeClassification",
    "classify_regime",
    "transient_drift",
]

REGIMES = ("periodic", "quasiperiodic", "chaotic", "not_settled")
_SETTLED = ("periodic", "quasiperiodic", "chaotic")


def _optional_float(value, name: str, positive: bool = False, nonneg: bool = False):
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise CaseError(f"{name}: must be a number or None, got {value!r}") from None
    if not np.isfinite(v):
        raise CaseError(f"{name}: must be finite, got {value}")
    if positive and v <= 0.0:
        raise CaseError(f"{name}: must be positive, got {value}")
    if nonneg and v < 0.0:
        raise CaseError(f"{name}: must be non-negative, got {value}")
    return v


@dataclass(frozen=True, eq=False)
class RegimeEvidence:
    """Evidence about one steady response.

    Attributes
    ----------
    samples : ndarray, shape (n, d)
        Stroboscopic samples (one per forcing period, transient dropped).
    lyapunov_exponent : float, optional
        Largest Lyapunov exponent :math:`\\lambda_1` [1/s].
    lyapunov_error : float, optional
        Its error estimate (one standard error) [1/s].
    time_unit : float, optional
        Forcing period T [s]; required with ``lyapunov_exponent``.
    zero_one_k : float, optional
        0-1 test K; computed from the samples if None.
    peak_frequencies : tuple of float, optional
        Spectral peak frequencies [Hz] (e.g. from
        :func:`~gearbif.analysis.spectrum.spectral_peaks`).
    base_frequency : float, optional
        Forcing (mesh) frequency [Hz] for the peaks; default 1/T if
        ``time_unit`` is given.
    transient_drift : float, optional
        Drift measure (dimensionless); computed by :func:`transient_drift`
        if None.
    """

    samples: np.ndarray
    lyapunov_exponent: float | None = None
    lyapunov_error: float | None = None
    time_unit: float | None = None
    zero_one_k: float | None = None
    peak_frequencies: tuple | None = None
    base_frequency: float | None = None
    transient_drift: float | None = None

    def __post_init__(self):
        x = np.array(self.samples, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[0] < 3:
            raise CaseError(f"samples: must be an (n >= 3, d) array, got shape {np.shape(self.samples)}")
        if not np.all(np.isfinite(x)):
            raise CaseError("samples: contains non-finite values")
        x.setflags(write=False)
        object.__setattr__(self, "samples", x)
        lam = _optional_float(self.lyapunov_exponent, "lyapunov_exponent")
        object.__setattr__(self, "lyapunov_exponent", lam)
        object.__setattr__(self, "lyapunov_error", _optional_float(self.lyapunov_error, "lyapunov_error", nonneg=True))
        tu = _optional_float(self.time_unit, "time_unit", positive=True)
        object.__setattr__(self, "time_unit", tu)
        if lam is not None and tu is None:
            raise CaseError("time_unit: required (forcing period T [s]) when lyapunov_exponent is given")
        object.__setattr__(self, "zero_one_k", _optional_float(self.zero_one_k, "zero_one_k"))
        for name, kw in (("base_frequency", {"positive": True}), ("transient_drift", {"nonneg": True})):
            object.__setattr__(self, name, _optional_float(getattr(self, name), name, **kw))
        if self.peak_frequencies is not None:
            peaks = tuple(float(getattr(p, "frequency", p)) for p in self.peak_frequencies)
            if not all(np.isfinite(p) and p >= 0.0 for p in peaks):
                raise CaseError("peak_frequencies: must be non-negative finite frequencies [Hz]")
            object.__setattr__(self, "peak_frequencies", peaks)


@dataclass(frozen=True)
class RegimeThresholds:
    """Thresholds of the decision rules (module docstring)."""

    k_max: int = 16
    period_rtol: float = 1e-3
    period_atol: float | None = None
    lyapunov_chaos: float = 0.01
    lyapunov_negative: float = 0.01
    lyapunov_sigmas: float = 2.0
    zero_one_chaos: float = 0.8
    zero_one_regular: float = 0.2
    zero_one_min_samples: int = 100
    zero_one_seed: int = DEFAULT_ZERO_ONE_SEED
    zero_one_component_floor: float = 1e-3
    zero_one_max_components: int = 6
    dimension_cloud: float = 1.2
    curve_min_samples: int = 50
    peak_tol: float = 1e-3
    drift_max: float = 0.25


@dataclass(frozen=True)
class RegimeClassification:
    """Classification of one response.

    Attributes
    ----------
    regime : str
        One of ``"periodic"``, ``"quasiperiodic"``, ``"chaotic"``,
        ``"not_settled"``.
    period : int or None
        Period in forcing periods (periodic only).
    confidence : float
        In [0, 1] (module docstring).
    evidence : dict
        JSON-serialisable numbers behind the decision.
    rules : tuple of str
        Human-readable rules that fired, the decision last.
    status : str
        ``"ok"``.
    """

    regime: str
    period: int | None
    confidence: float
    evidence: dict = field(default_factory=dict)
    rules: tuple = ()
    status: str = "ok"

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        return {
            "regime": self.regime,
            "period": None if self.period is None else int(self.period),
            "confidence": float(self.confidence),
            "evidence": self.evidence,
            "rules": list(self.rules),
            "status": self.status,
        }


def transient_drift(samples) -> float:
    """Drift between the first and second half of the samples.

    .. math:: \\delta = \\frac{\\max(\\lVert\\bar x^{(1)}-\\bar x^{(2)}\\rVert,
              |s^{(1)} - s^{(2)}|)}{s}

    with :math:`\\bar x^{(h)}, s^{(h)}` the mean and RMS spread of half
    :math:`h` and :math:`s` the spread of all samples (0 if :math:`s = 0`).
    A settled stationary response gives :math:`\\delta \\to 0` as the record
    grows; a decaying transient gives :math:`\\delta` of order 1.
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[0] < 4:
        raise CaseError(f"samples: needs at least 4 samples for the drift, got {x.shape[0]}")
    s = attractor_spread(x)
    if s <= 0.0:
        return 0.0
    h = x.shape[0] // 2
    a, b = x[:h], x[x.shape[0] - h:]
    dmean = float(np.linalg.norm(a.mean(axis=0) - b.mean(axis=0)))
    dspread = abs(attractor_spread(a) - attractor_spread(b))
    return float(max(dmean, dspread) / s)


def _strength(margin: float, scale: float) -> float:
    """Vote strength in [0.5, 1] growing with the margin past a threshold."""
    if not np.isfinite(margin):
        return 1.0
    return float(min(1.0, 0.5 + 0.5 * max(margin, 0.0) / max(scale, 1e-300)))


def classify_regime(evidence: RegimeEvidence, thresholds: RegimeThresholds | None = None) -> RegimeClassification:
    """Classify a steady response from independent evidence (module docstring).

    Parameters
    ----------
    evidence : RegimeEvidence
    thresholds : RegimeThresholds, optional

    Returns
    -------
    RegimeClassification
    """
    if not isinstance(evidence, RegimeEvidence):
        raise CaseError(f"evidence: must be a RegimeEvidence, got {type(evidence).__name__}")
    th = RegimeThresholds() if thresholds is None else thresholds
    x = evidence.samples
    n = x.shape[0]
    rules: list[str] = []
    info: dict = {"n_samples": int(n), "dimension_of_state": int(x.shape[1])}
    votes: list[tuple[str, frozenset, float]] = []  # (piece, supported regimes, strength)

    # --- period --------------------------------------------------------------
    per = stroboscopic_period(x, rtol=th.period_rtol, k_max=th.k_max, atol=th.period_atol)
    info["period"] = per.to_dict()
    ratio = per.residual / per.tolerance if per.tolerance > 0 else np.inf
    if per.period is not None:
        w = _strength(np.log10(1.0 / max(ratio, 1e-300)), 2.0)
        votes.append(("period", frozenset({"periodic"}), w))
        rules.append(f"period: samples repeat every {per.period} forcing periods "
                     f"(residual {per.residual:.3g} <= tolerance {per.tolerance:.3g})")
    else:
        w = _strength(np.log10(max(ratio, 1.0)), 2.0)
        votes.append(("period", frozenset({"quasiperiodic", "chaotic", "not_settled"}), w))
        rules.append(f"period: no period <= {th.k_max} (best residual {per.residual:.3g} "
                     f"> tolerance {per.tolerance:.3g})")

    # --- Lyapunov -------------------------------------------------------------
    lyap_sign = None
    if evidence.lyapunov_exponent is not None:
        lam_t = evidence.lyapunov_exponent * evidence.time_unit
        err_t = (evidence.lyapunov_error or 0.0) * evidence.time_unit
        bar = th.lyapunov_sigmas * err_t
        info["lyapunov_per_period"] = float(lam_t)
        info["lyapunov_error_per_period"] = float(err_t)
        pos_thr = max(th.lyapunov_chaos, bar)
        neg_thr = max(th.lyapunov_negative, bar)
        if lam_t > pos_thr:
            lyap_sign = "positive"
            votes.append(("lyapunov", frozenset({"chaotic"}), _strength(lam_t - pos_thr, pos_thr)))
            rules.append(f"lyapunov: lambda1*T = {lam_t:.4g} > {pos_thr:.3g} (positive beyond its error)")
        elif lam_t < -neg_thr:
            lyap_sign = "negative"
            votes.append(("lyapunov", frozenset({"periodic", "not_settled"}), _strength(-lam_t - neg_thr, neg_thr)))
            rules.append(f"lyapunov: lambda1*T = {lam_t:.4g} < -{neg_thr:.3g} (negative: attracting)")
        else:
            lyap_sign = "zero"
            margin = min(pos_thr - lam_t, lam_t + neg_thr)
            votes.append(("lyapunov", frozenset({"quasiperiodic"}), _strength(margin, max(pos_thr, neg_thr))))
            rules.append(f"lyapunov: lambda1*T = {lam_t:.4g} is zero within [-{neg_thr:.3g}, {pos_thr:.3g}]")
    info["lyapunov_sign"] = lyap_sign

    # --- 0-1 test ---------------------------------------------------------------
    k_value, k_source, k_usable = evidence.zero_one_k, "given", True
    if k_value is None and per.period == 1:
        # The fluctuation of period-1 samples is all noise (below the tolerance), and the
        # 0-1 test reads noise as diffusion: K would say "chaotic".
        rules.append("0-1 test: not computed for period 1 (the residual fluctuation is noise)")
    elif k_value is None and n >= th.zero_one_min_samples:
        z01 = zero_one_test_multi(principal_observables(x, th.zero_one_component_floor,
                                                        th.zero_one_max_components),
                                  seed=th.zero_one_seed)
        info["zero_one"] = z01.to_dict()
        k_value, k_source = z01.K, "computed"
        k_usable = z01.usable
    k_cat = None
    if k_value is not None and not k_usable:
        k_cat = "unusable"
        why = {"oversampled": "the samples look oversampled: most of their variance is below the "
                              "test frequencies"}.get(z01.status, "the samples do not vary")
        rules.append(f"0-1 test: K = {k_value:.3f} ({k_source}) not used, {why} (status {z01.status})")
    elif k_value is not None:
        if k_value > th.zero_one_chaos:
            k_cat = "chaotic"
            votes.append(("zero_one", frozenset({"chaotic"}),
                          _strength(k_value - th.zero_one_chaos, 1.0 - th.zero_one_chaos)))
        elif k_value < th.zero_one_regular:
            k_cat = "regular"
            votes.append(("zero_one", frozenset({"periodic", "quasiperiodic"}),
                          _strength(th.zero_one_regular - k_value, th.zero_one_regular)))
        else:
            k_cat = "ambiguous"
            votes.append(("zero_one", frozenset(), 0.5))
        rules.append(f"0-1 test: K = {k_value:.3f} ({k_source}) is {k_cat}")
    info["zero_one_K"] = None if k_value is None else float(k_value)
    info["zero_one_source"] = None if k_value is None else k_source
    info["zero_one_category"] = k_cat

    # --- geometry of the section -----------------------------------------------
    geometry, curve, n_clusters = None, None, None
    if per.period is None and n >= th.curve_min_samples:
        curve = is_closed_curve(x)
        info["section"] = curve.to_dict()
        if curve.distinct_fraction < 0.5:
            geometry = "points"
            n_clusters = count_distinct_points(x, 1e-3 * max(per.spread, 1e-300))
            votes.append(("geometry", frozenset({"periodic"}), _strength(0.5 - curve.distinct_fraction, 0.5)))
            rules.append(f"section: points repeat ({n_clusters} distinct clusters)")
        elif curve.is_curve:
            geometry = "curve"
            votes.append(("geometry", frozenset({"quasiperiodic"}),
                          _strength(0.15 - abs(curve.dimension - 1.0), 0.15)))
            rules.append(f"section: closed curve, correlation dimension {curve.dimension:.3f}")
        else:
            geometry = "cloud"
            # strength from the clearest failure: dimension above D_c, or not locally a line
            w = max(_strength(curve.dimension - th.dimension_cloud, 0.3) if curve.dimension > th.dimension_cloud
                    else 0.5, _strength(curve.local_linearity - 0.1, 0.1) if curve.local_linearity > 0.1 else 0.5)
            votes.append(("geometry", frozenset({"chaotic"}), w))
            rules.append(f"section: not a closed curve ({'; '.join(curve.reasons)}), "
                         f"correlation dimension {curve.dimension:.3f}")
    info["section_geometry"] = geometry

    # --- spectrum ----------------------------------------------------------------
    spec_cat = None
    base = evidence.base_frequency
    if base is None and evidence.time_unit is not None:
        base = 1.0 / evidence.time_unit
    if evidence.peak_frequencies is not None and base is not None:
        rep = peak_ratio_incommensurate(evidence.peak_frequencies, base, tol=th.peak_tol, qmax=th.k_max)
        info["spectrum"] = rep.to_dict()
        if rep.any_incommensurate:
            spec_cat = "incommensurate"
            votes.append(("spectrum", frozenset({"quasiperiodic", "chaotic"}), 1.0))
            rules.append(f"spectrum: {rep.n_incommensurate} peak(s) off every p/q with q <= {th.k_max}")
        else:
            spec_cat = "commensurate"
            votes.append(("spectrum", frozenset({"periodic"}), 0.75))
            rules.append(f"spectrum: all {len(rep.peaks)} peaks at p/q multiples of the forcing frequency")
    info["spectrum_category"] = spec_cat

    # --- drift -----------------------------------------------------------------------
    drift = evidence.transient_drift
    drift_source = "given"
    if drift is None:
        drift, drift_source = transient_drift(x) if n >= 4 else 0.0, "computed"
    info["transient_drift"] = float(drift)
    info["transient_drift_source"] = drift_source

    # --- decision ----------------------------------------------------------------------
    regime, period = None, None
    if per.period is not None and lyap_sign != "positive":
        regime, period = "periodic", per.period
        rules.append(f"decision: periodic, period {period} (rule 1)")
    elif per.period is not None:
        regime = "not_settled"
        rules.append("decision: not settled, the samples repeat but the Lyapunov exponent is positive "
                     "(an unstable orbit, or too short a record) (rule 1)")
    elif drift > th.drift_max:
        regime = "not_settled"
        rules.append(f"decision: not settled, drift {drift:.3g} > {th.drift_max} (rule 2)")
    if regime is None and geometry == "points" and lyap_sign != "positive" and 2 * n_clusters + 1 <= n:
        long = stroboscopic_period(x, rtol=th.period_rtol, k_max=n_clusters, atol=th.period_atol)
        if long.period is not None:
            regime, period = "periodic", long.period
            info["long_period"] = long.to_dict()
            rules.append(f"decision: periodic, long period {period} > k_max (rule 3)")
    if regime is None:
        if lyap_sign == "positive":
            regime = "chaotic"
            rules.append("decision: chaotic, positive Lyapunov exponent (rule 4)")
        elif k_cat == "chaotic" and geometry == "cloud" and lyap_sign != "negative":
            regime = "chaotic"
            rules.append("decision: chaotic, K high and the section is a cloud (rule 5)")
        elif lyap_sign == "negative":
            regime = "not_settled"
            rules.append("decision: not settled, attracting but no period <= k_max (rule 6)")
        elif (lyap_sign in (None, "zero") and k_cat != "chaotic"
              and (geometry == "curve" or spec_cat == "incommensurate")):
            regime = "quasiperiodic"
            rules.append("decision: quasiperiodic, no period, Lyapunov zero/unknown, K not high, "
                         "closed curve or incommensurate peaks (rule 7)")
    scores = {}
    for r in _SETTLED:
        scores[r] = sum(w if r in s else -w for _, s, w in votes)
    if regime is None:
        candidates = {r: v for r, v in scores.items() if r != "periodic"}
        best = max(candidates.values()) if candidates else 0.0
        winners = [r for r, v in candidates.items() if v == best]
        if len(winners) == 1 and best > 0.0:
            regime = winners[0]
            rules.append(f"decision: {regime} by majority of the evidence (rule 8)")
        else:
            regime = "not_settled"
            rules.append("decision: not settled, evidence inconclusive (rule 8)")

    n_pieces = len(votes)
    if regime == "not_settled" and drift > th.drift_max and per.period is None:
        confidence = _strength(drift - th.drift_max, th.drift_max)
    else:
        net = sum(w if regime in s else -w for _, s, w in votes)
        confidence = float(np.clip(net / max(n_pieces, 2), 0.0, 1.0))
    info["votes"] = [{"piece": p, "supports": sorted(s), "strength": float(w)} for p, s, w in votes]
    return RegimeClassification(regime=regime, period=period, confidence=float(confidence),
                                evidence=info, rules=tuple(rules))
