"""Generic diagnostics: spectra, 0-1 test, Poincaré sections, regime classification.

Other modules of this package (Lyapunov exponents, imbalance) add their imports
below; keep this file a plain list of re-exports.
"""

from gearbif.analysis.spectrum import (
    AmplitudeSpectrum,
    IncommensurabilityReport,
    OrderAmplitudes,
    PeakRationality,
    SpectralPeak,
    amplitude_spectrum,
    order_amplitudes,
    peak_ratio_incommensurate,
    spectral_peaks,
)
from gearbif.analysis.zero_one import (
    DEFAULT_ZERO_ONE_SEED,
    ZeroOneMultiResult,
    ZeroOneResult,
    principal_observables,
    spectral_fraction,
    zero_one_test,
    zero_one_test_multi,
)
from gearbif.analysis.poincare import (
    ClosedCurveTest,
    CorrelationDimension,
    EventSection,
    StroboscopicPeriod,
    attractor_spread,
    correlation_dimension,
    count_distinct_points,
    event_section,
    is_closed_curve,
    stroboscopic_period,
)
from gearbif.analysis.classify import (
    REGIMES,
    RegimeClassification,
    RegimeEvidence,
    RegimeThresholds,
    classify_regime,
    transient_drift,
)
from gearbif.analysis.lyapunov import (
    JitSystem,
    LyapunovResult,
    gear_damping_trace,
    gear_lyapunov,
    gear_system,
    largest_lyapunov,
    lyapunov_spectrum,
)
from gearbif.analysis.imbalance import BearingForce, ImbalanceResult, imbalance
from gearbif.analysis.scaling import ScalingVerdict, scale_response, torque_scaling_applies
from gearbif.analysis.verdict_rules import (
    Decision,
    LyapunovEvidence,
    OrbitEvidence,
    SectionEvidence,
    VerdictThresholds,
)
from gearbif.analysis.verdict import (
    Verdict,
    VerdictOptions,
    classify_forced_system,
    classify_operating_point,
)
