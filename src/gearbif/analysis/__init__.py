"""Diagnostics: spectra, 0-1 test, Poincaré sections, Lyapunov exponents, imbalance, and the
regime verdict of an operating point (:mod:`gearbif.analysis.verdict`).

The names below are imported on first use (:mod:`gearbif._lazy`): importing the package
loads no numba kernel until an export that needs one is used.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "AmplitudeSpectrum": ".spectrum",
    "IncommensurabilityReport": ".spectrum",
    "OrderAmplitudes": ".spectrum",
    "PeakRationality": ".spectrum",
    "SpectralPeak": ".spectrum",
    "amplitude_spectrum": ".spectrum",
    "order_amplitudes": ".spectrum",
    "peak_ratio_incommensurate": ".spectrum",
    "spectral_peaks": ".spectrum",
    "DEFAULT_ZERO_ONE_SEED": ".zero_one",
    "ZeroOneMultiResult": ".zero_one",
    "ZeroOneResult": ".zero_one",
    "principal_observables": ".zero_one",
    "spectral_fraction": ".zero_one",
    "zero_one_test": ".zero_one",
    "zero_one_test_multi": ".zero_one",
    "ClosedCurveTest": ".poincare",
    "CorrelationDimension": ".poincare",
    "EventSection": ".poincare",
    "StroboscopicPeriod": ".poincare",
    "attractor_spread": ".poincare",
    "correlation_dimension": ".poincare",
    "count_distinct_points": ".poincare",
    "event_section": ".poincare",
    "is_closed_curve": ".poincare",
    "stroboscopic_period": ".poincare",
    "transient_drift": ".poincare",
    "REGIMES": ".classify",
    "RegimeClassification": ".classify",
    "RegimeEvidence": ".classify",
    "RegimeThresholds": ".classify",
    "classify_regime": ".classify",
    "JitSystem": ".lyapunov",
    "LyapunovResult": ".lyapunov",
    "gear_damping_trace": ".lyapunov",
    "gear_lyapunov": ".lyapunov",
    "gear_system": ".lyapunov",
    "largest_lyapunov": ".lyapunov",
    "lyapunov_spectrum": ".lyapunov",
    "BearingForce": ".imbalance",
    "ImbalanceResult": ".imbalance",
    "imbalance": ".imbalance",
    "ScalingVerdict": ".scaling",
    "scale_response": ".scaling",
    "torque_scaling_applies": ".scaling",
    "Decision": ".verdict_rules",
    "LyapunovEvidence": ".verdict_rules",
    "OrbitEvidence": ".verdict_rules",
    "SectionEvidence": ".verdict_rules",
    "VerdictThresholds": ".verdict_rules",
    "Verdict": ".verdict",
    "classify_forced_system": ".verdict",
    "classify_operating_point": ".verdict",
    "VerdictOptions": ".verdict_options",
}

lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
