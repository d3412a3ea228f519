"""Everything about one operating point: regime, exponents, spectrum, imbalance.

:func:`classify_operating_point` is the engine behind ``gearbif classify``:
simulate to the steady state, continue with the largest Lyapunov exponent from
the final state, measure the stroboscopic section, the spectrum, the 0-1 test
and the bearing imbalance, and let :func:`gearbif.analysis.classify.classify_regime`
decide (rules in its module docstring). Deterministic: same input, same answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..integrate.result import SimulationOptions, SimulationResult
from ..integrate.simulate import as_model, simulate
from .classify import RegimeClassification, RegimeEvidence, classify_regime
from .imbalance import ImbalanceResult, imbalance
from .lyapunov import LyapunovResult, gear_lyapunov
from .spectrum import amplitude_spectrum, spectral_peaks


def section_samples(model, result: SimulationResult) -> np.ndarray:
    """Stroboscopic samples in comparable units: [q - q_eq, v / (2 pi f_m)] (metres).

    The velocity is divided by the mesh angular frequency so that both halves
    have the size of a displacement amplitude (what the period detection and
    the 0-1 test compare).
    """
    f = result.mesh_frequency_hz
    q_eq = model.equilibrium.q + model.equilibrium_state(result.torque)[:model.n]
    strobe = result.stroboscopic()
    return np.concatenate([strobe[:, :model.n] - q_eq, strobe[:, model.n:] / (2.0 * np.pi * f)],
                          axis=1)


def evidence_from(model, result: SimulationResult, lyap: LyapunovResult | None,
                  coordinate: str = "sun.u", max_peaks: int = 12) -> RegimeEvidence:
    """Regime evidence of a simulated point (with the Lyapunov exponent when given)."""
    f = result.mesh_frequency_hz
    x = result.coordinate(coordinate)
    spec = amplitude_spectrum(x, f * result.samples_per_period)
    peaks = spectral_peaks(spec.frequencies, spec.amplitudes, rel_threshold=0.01, max_peaks=max_peaks)
    ok = lyap is not None and lyap.success and lyap.exponents.size > 0
    return RegimeEvidence(
        samples=section_samples(model, result), time_unit=1.0 / f,
        lyapunov_exponent=float(lyap.exponents[0]) if ok else None,
        lyapunov_error=float(lyap.error[0]) if ok else None,
        peak_frequencies=tuple(float(p.frequency) for p in peaks), base_frequency=f)


@dataclass(frozen=True)
class OperatingPoint:
    """Regime classification of one operating point with all its evidence."""

    case_name: str
    mesh_frequency_hz: float
    torque: float
    simulation: SimulationResult
    lyapunov: LyapunovResult | None
    classification: RegimeClassification
    imbalance: ImbalanceResult | None
    status: str
    counters: dict = field(default_factory=dict)

    @property
    def regime(self) -> str:
        return self.classification.regime

    def to_dict(self) -> dict:
        """The ``gearbif classify --json`` record."""
        lam = None
        if self.lyapunov is not None and self.lyapunov.success and self.lyapunov.exponents.size:
            lam = float(self.lyapunov.exponents[0])
        imb = self.imbalance
        return {
            "case": self.case_name, "mesh_frequency_hz": self.mesh_frequency_hz,
            "torque": self.torque, "status": self.status,
            "regime": self.classification.regime, "period": self.classification.period,
            "confidence": self.classification.confidence,
            "largest_lyapunov": lam,
            "largest_lyapunov_error": (float(self.lyapunov.error[0]) if lam is not None else None),
            "largest_lyapunov_per_period": (lam / self.mesh_frequency_hz if lam is not None else None),
            "imbalance_force_rms": (float(imb.bearings["sun"].rms) if imb is not None
                                    and imb.status == "ok" else None),
            "imbalance_force_rms_relative": (float(imb.sun_imbalance) if imb is not None
                                             and imb.status == "ok" else None),
            "symmetry_index": (float(imb.symmetry_index) if imb is not None
                               and imb.status == "ok" else None),
            "rms": self.simulation.rms("sun.u") if self.simulation.success else None,
            "contact": self.simulation.contact_fractions() if self.simulation.success else None,
            "rules": list(self.classification.rules),
            "evidence": self.classification.to_dict().get("evidence"),
            "counters": self.counters,
        }


def classify_operating_point(case, mesh_frequency_hz: float, *, torque: float | None = None,
                             options: SimulationOptions | None = None, lyapunov_periods: int = 200,
                             initial_state=None) -> OperatingPoint:
    """Simulate, measure and classify one operating point (see the module docstring).

    Parameters
    ----------
    case : Case, GearModel or case name
    mesh_frequency_hz : float
    torque : float, optional
    options : SimulationOptions
        Transient/recorded periods and tolerance (default: the paper's
        950 + 50 periods, 100 samples per period).
    lyapunov_periods : int
        Averaging periods of the largest exponent (0: not computed).
    """
    model = as_model(case)
    T = model.case.sun_torque if torque is None else float(torque)
    opts = options or SimulationOptions()
    sim = simulate(model, mesh_frequency_hz, torque=T, options=opts, initial_state=initial_state)
    counters = {"simulation": dict(sim.counters)}
    lyap = None
    imb = None
    if sim.success and lyapunov_periods > 0:
        lyap = gear_lyapunov(model, mesh_frequency_hz, torque=T, m=1, transient_periods=0,
                             periods=int(lyapunov_periods), rtol=opts.rtol, initial_state=sim,
                             method=opts.method)
        counters["lyapunov"] = dict(lyap.counters)
    if sim.success:
        imb = imbalance(sim, model)
        cls = classify_regime(evidence_from(model, sim, lyap))
        status = "ok"
    else:
        cls = RegimeClassification("not_settled", None, 0.0, {}, ("simulation failed",), "failed")
        status = f"simulation failed: {sim.status}"
    return OperatingPoint(model.case.name, float(mesh_frequency_hz), T, sim, lyap, cls, imb,
                          status, counters)
