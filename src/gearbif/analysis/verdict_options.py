"""Budgets and tolerances of the verdict pipeline (no numba: the command line reads the defaults).

See :mod:`gearbif.analysis.verdict` for what each stage does with them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..model.case import CaseError
from .verdict_rules import VerdictThresholds

__all__ = ["VerdictOptions"]


@dataclass(frozen=True)
class VerdictOptions:
    """Budgets and tolerances of the verdict pipeline (module docstring for each stage)."""

    transient_periods: int = 200
    early_orbit_periods: int = 50
    probe_periods: int = 50
    block_periods: int = 250
    max_periods: int = 4000
    align_periods: int = 20
    section_samples: int = 1000
    shooting: bool = True
    max_candidates: int = 3
    candidate_distance: float = 0.2
    on_orbit: float = 1e-3
    push_off: float = 1e-4
    max_push_offs: int = 2
    record_periods: int = 50
    samples_per_period: int = 100
    rtol: float = 1e-8
    shooting_rtol: float = 1e-10
    method: str = "dop853"
    seed: int = 0
    n_batches: int = 20
    thresholds: VerdictThresholds = field(default_factory=VerdictThresholds)

    def __post_init__(self):
        ints = {"transient_periods": 0, "early_orbit_periods": 0, "probe_periods": 40, "block_periods": 50,
                "max_periods": 0, "align_periods": 0, "section_samples": 50,
                "max_candidates": 0, "max_push_offs": 0, "record_periods": 1,
                "samples_per_period": 4, "seed": 0, "n_batches": 2}
        for name, lo in ints.items():
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < lo:
                raise CaseError(f"verdict.{name}: must be an integer >= {lo}, got {v!r}")
        for name in ("candidate_distance", "on_orbit", "push_off"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and 0 < v < 1):
                raise CaseError(f"verdict.{name}: must be in (0, 1), got {v!r}")
        from ..model.limits import check_rtol

        check_rtol(self.rtol, "verdict.rtol")
        check_rtol(self.shooting_rtol, "verdict.shooting_rtol")
        if self.method not in ("dp5", "dop853"):
            raise CaseError(f"verdict.method: one of dp5, dop853, got {self.method!r}")
        if not isinstance(self.thresholds, VerdictThresholds):
            raise CaseError("verdict.thresholds: must be a VerdictThresholds")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["thresholds"] = self.thresholds.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "VerdictOptions":
        d = dict(data)
        if isinstance(d.get("thresholds"), dict):
            d["thresholds"] = VerdictThresholds(**d["thresholds"])
        try:
            return cls(**d)
        except TypeError as exc:
            raise CaseError(f"verdict options: {exc}") from None
