"""The error of a quasi-static condensation against the full model, on a steady-state response.

:func:`condensation_error` simulates the same operating point twice, with the
case's condensation and without it, from the same start, and compares what a
user reads off a response: the RMS (mean removed) of every coordinate both
models have, the RMS of every mesh force, and the fraction of time each mesh
spends separated or in back contact; with the cost of both runs.

The comparison is meaningful on a periodic (or quasi-periodic) response. On a
chaotic one the two trajectories separate whatever the reduction, and only
statistics over long records can be compared.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..integrate.result import SimulationOptions, rms_about_mean
from ..integrate.simulate import as_model, simulate
from ..model.case import CaseError


@dataclass(frozen=True)
class CondensationError:
    """Condensed against full response at one operating point.

    Attributes
    ----------
    summary : str
        The model's :meth:`~gearbif.model.condensation.Condensation.summary`.
    rms_relative : dict
        {coordinate or ``"force:MESH"``: |RMS_condensed / RMS_full - 1|}.
    contact_difference : float
        Largest difference of a separated or back-contact time fraction.
    steps_ratio, seconds_ratio : float
        Full over condensed: integration steps and CPU seconds.
    status : str
        ``"ok"`` or the status of the run that failed.
    """

    mesh_frequency_hz: float
    torque: float
    summary: str
    rms_relative: dict = field(default_factory=dict)
    contact_difference: float = float("nan")
    steps_ratio: float = float("nan")
    seconds_ratio: float = float("nan")
    status: str = "ok"

    @property
    def max_rms_relative(self) -> float:
        return max(self.rms_relative.values(), default=float("nan"))

    def report(self) -> str:
        """A few lines for the terminal."""
        if self.status != "ok":
            return f"comparison with the full model: {self.status}"
        worst = max(self.rms_relative, key=self.rms_relative.get)
        return (f"against the full model at {self.mesh_frequency_hz:g} Hz: RMS differ by at most "
                f"{self.max_rms_relative:.2e} relative ({worst}), contact time fractions by "
                f"{self.contact_difference:.2e}; {self.steps_ratio:.1f}x fewer steps, "
                f"{self.seconds_ratio:.1f}x less CPU time")

    def to_dict(self) -> dict:
        return {"mesh_frequency_hz": self.mesh_frequency_hz, "torque": self.torque,
                "summary": self.summary, "rms_relative": dict(self.rms_relative),
                "max_rms_relative": self.max_rms_relative,
                "contact_difference": self.contact_difference, "steps_ratio": self.steps_ratio,
                "seconds_ratio": self.seconds_ratio, "status": self.status}


def _rms_table(result) -> dict:
    out = {name: rms_about_mean(result.q[:, i]) for i, name in enumerate(result.dof_names)}
    for j, name in enumerate(result.mesh_names):
        out[f"force:{name}"] = rms_about_mean(result.mesh_force[:, j])
    return out


def condensation_error(case, mesh_frequency_hz: float, *, torque: float | None = None,
                       options: SimulationOptions | None = None,
                       condensed_result=None) -> CondensationError:
    """Simulate with and without the case's condensation and compare (module docstring).

    Parameters
    ----------
    case : Case, GearModel or case name, with ``condense_above_hz`` set
    mesh_frequency_hz : f_m [Hz]
    torque : sun torque [N m] (default: the case's)
    options : SimulationOptions (both runs; default: its defaults)
    condensed_result : SimulationResult of the condensed model with these options, if
        already computed (it is then not run again)

    Raises
    ------
    CaseError
        The case condenses nothing.
    """
    reduced = as_model(case)
    if reduced.condensation is None:
        raise CaseError("case: condenses nothing (set [constraints] condense_above_hz or "
                        "--condense-above)")
    full = as_model(reduced.case.with_(condense_above_hz=None))
    opts = options or SimulationOptions()
    a = simulate(full, mesh_frequency_hz, torque=torque, options=opts)
    b = (condensed_result if condensed_result is not None else
         simulate(reduced, mesh_frequency_hz, torque=torque, options=opts))
    T = float(a.torque)
    summary = reduced.condensation.summary()
    for r, what in ((a, "full"), (b, "condensed")):
        if not r.success:
            return CondensationError(mesh_frequency_hz, T, summary, status=f"{what} run {r.status}")
    ra, rb = _rms_table(a), _rms_table(b)
    # quantities at round-off of their kind (e.g. a locked-by-symmetry rotation) are skipped
    top = {kind: max((v for k, v in ra.items() if k.startswith("force:") == kind), default=0.0)
           for kind in (False, True)}
    rel = {k: abs(rb[k] - ra[k]) / ra[k] for k in rb
           if k in ra and ra[k] > 1e-9 * top[k.startswith("force:")]}
    fa, fb = a.contact_fractions(), b.contact_fractions()
    diff = max((abs(fa[m][s] - fb[m][s]) for m in fa for s in ("separated", "back")), default=0.0)
    ca, cb = a.counters, b.counters
    return CondensationError(
        mesh_frequency_hz, T, summary, rel, float(diff),
        float(ca["steps"]) / max(float(cb["steps"]), 1.0),
        float(ca["seconds"]) / max(float(cb["seconds"]), 1e-12))


__all__ = ["CondensationError", "condensation_error"]
