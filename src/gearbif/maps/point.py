"""One point of a stability map: the regime verdict and its measured response (a worker task).

:func:`compute_point` is a plain picklable function of plain data (the case as
canonical TOML text, numbers, lists, :class:`MapOptions`), so that any
``concurrent.futures`` executor -- a local process pool or a Dask cluster --
can run it. Its result is a JSON-serialisable dict; every field except
``"cost"`` is a deterministic function of the inputs (same input, same output,
bit for bit), which is what makes resumed maps identical to uninterrupted ones.

The point is :func:`gearbif.analysis.verdict.classify_operating_point` from
the chain's previous state (the previous point's final state; the first point
of a chain from the static equilibrium), with the budgets of
``MapOptions.verdict``: the same call, with the same defaults, as
``gearbif classify``. Nothing here assembles evidence of its own.

Stored quantities
-----------------
verdict
    The verdict's :meth:`~gearbif.analysis.verdict.Verdict.to_dict` without its
    wall-clock times (:func:`gearbif.sweeps.verdicts.verdict_record`): regime,
    period, symmetry, confidence, deciding rule, reasons, contradictions,
    lambda_1 with its error, the periodic orbit and its Floquet multipliers,
    unstable orbits met, section statistics, measures and the budget used.
    ``regime``, ``period`` and ``symmetry`` are repeated at the top level.
rms, peak_to_peak
    Of the sun rotation as arc length u_s = r_s theta_s [m] over the verdict's
    recorded periods, mean removed (paper Fig. 4).
contact_loss
    Per mesh, the fraction of recorded samples not in drive-side contact
    (separated or back side); ``contact_loss_overall`` is the fraction of
    samples in which at least one mesh has lost drive-side contact.
deflection_margin
    Per mesh with backlash, min over the recorded samples of D - b [m].
imbalance, imbalance_rms
    :func:`gearbif.analysis.imbalance.imbalance` of the recorded response: RMS
    force of the sun on its bearing [N] (zero for a balanced response, and for
    a case whose sun translations are locked), with the mean removed,
    relative to the nominal mesh force, and the cyclic-symmetry index.
"""

from __future__ import annotations

import functools
import os
import socket
import time
import uuid
from dataclasses import dataclass, field

import numpy as np

from ..analysis.verdict import VerdictOptions
from ..model.case import CaseError
from ..sweeps.fields import jsonable  # noqa: F401  (re-exported: the JSON hygiene of records)
from .point_file import POINT_FORMAT, POINT_FORMAT_VERSION


@dataclass(frozen=True)
class MapOptions:
    """How each map point is computed.

    Parameters
    ----------
    verdict : VerdictOptions
        Budgets and tolerances of every point's verdict (default: those of
        ``gearbif classify``): ``transient_periods`` before the evidence,
        ``max_periods`` of evidence at most, ``record_periods`` recorded with
        ``samples_per_period`` samples each for the RMS, contact and imbalance,
        ``rtol``. A point continues from the final state of the previous point
        of its sweep.
    torque_scaling : bool
        Use the torque-proportional law where it holds (compute the largest
        torque, scale the others, check each scaled point; see
        :mod:`gearbif.maps.scaled`).
    """

    verdict: VerdictOptions = field(default_factory=VerdictOptions)
    torque_scaling: bool = True

    def __post_init__(self):
        if not isinstance(self.verdict, VerdictOptions):
            raise CaseError(f"options.verdict: expected VerdictOptions, got "
                            f"{type(self.verdict).__name__}")
        if not isinstance(self.torque_scaling, bool):
            raise CaseError(f"options.torque_scaling: must be true or false, got "
                            f"{self.torque_scaling!r}")

    def to_dict(self) -> dict:
        return {"verdict": self.verdict.to_dict(), "torque_scaling": self.torque_scaling}

    @classmethod
    def from_dict(cls, data: dict) -> "MapOptions":
        """MapOptions from a dict (a manifest's): unknown keys and wrong types are refused."""
        from ..sweeps import fields as F
        from ..sweeps.verdicts import check_verdict_options

        F.mapping(data, "options")
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise CaseError(f"options: unknown map option(s) {', '.join(unknown)}")
        verdict = check_verdict_options(data.get("verdict", {}), "options.verdict")
        scaling = F.boolean(data.get("torque_scaling", True), "options.torque_scaling")
        return cls(verdict, scaling)


# --------------------------------------------------------------------------- measures
def _imbalance(model, sim):
    """Sun bearing force (the imbalance of a balanced design) and cyclic-symmetry index."""
    from gearbif.analysis.imbalance import imbalance

    with np.errstate(divide="ignore", invalid="ignore"):  # relative values at zero torque
        res = imbalance(sim, model)
    if res.status != "ok":
        return {"status": res.status, "sun_rms": None, "sun_rms_dynamic": None,
                "sun_rms_relative": None, "symmetry_index": None}
    sun = res.bearings["sun"]
    return {"status": res.status, "sun_rms": float(sun.rms), "sun_rms_dynamic": float(sun.rms_dynamic),
            "sun_rms_relative": float(sun.rms / sun.nominal) if sun.nominal else None,
            "symmetry_index": float(res.symmetry_index)}


def _measures(model, sim) -> dict:
    """RMS, contact, deflection margins and imbalance of the verdict's recorded response."""
    contact = sim.contact_fractions()
    b = np.asarray(model.arrays.b)
    imb = _imbalance(model, sim)
    return {"rms": sim.rms("sun.u"), "peak_to_peak": sim.peak_to_peak("sun.u"), "contact": contact,
            "contact_loss": {m: 1.0 - fr["drive"] for m, fr in contact.items()},
            "contact_loss_overall": float(np.mean(np.any(sim.contact != 1, axis=1))),
            "deflection_margin": {   # min over the samples of D - b (None: linear mesh)
                name: (float(np.min(sim.mesh_deflection[:, m]) - b[m]) if b[m] > 0 else None)
                for m, name in enumerate(sim.mesh_names)},
            "imbalance": imb, "imbalance_rms": imb["sun_rms"]}


MEASURED = ("rms", "peak_to_peak", "contact", "contact_loss", "contact_loss_overall",
            "deflection_margin", "imbalance", "imbalance_rms")
"""Fields measured on the verdict's record (null for a failed point)."""


# --------------------------------------------------------------------------- the point
@functools.lru_cache(maxsize=8)
def _model(case_toml: str):
    """Build the model once per worker process and case."""
    from ..model.casefile import loads_case
    from ..model.gear_model import build_model

    return build_model(loads_case(case_toml, "map case"))


def _initial(initial_state):
    if initial_state is None:
        return None
    q, v = initial_state["q"], initial_state["v"]
    if q is None or v is None or any(x is None for x in q) or any(x is None for x in v):
        return None
    return (np.asarray(q, float), np.asarray(v, float))


def compute_point(case_toml: str, f_hz: float, torque: float, initial_state,
                  options: MapOptions | dict) -> dict:
    """The verdict of one map point and its measured response.

    Parameters
    ----------
    case_toml : str
        The case as canonical TOML (:func:`gearbif.model.casefile.dumps_case`).
    f_hz : float
        Mesh frequency f_m [Hz].
    torque : float
        Sun torque [N m].
    initial_state : dict or None
        ``{"q": [...], "v": [...]}`` absolute state in SI units (the previous
        point's ``final_state``), or None for the static equilibrium.
    options : MapOptions or its dict

    Returns
    -------
    dict
        JSON-serialisable: ``format``, ``format_version``, ``mesh_frequency_hz``,
        ``torque``, ``start``, ``status``, ``regime``, ``period``, ``symmetry``,
        ``verdict``, the measured fields (:data:`MEASURED`), ``notes``,
        ``final_state`` and ``cost`` (timings, counters, a unique
        ``computation_id``: the only non-deterministic part).
    """
    from ..analysis.verdict import classify_operating_point

    wall = time.perf_counter()
    opts = options if isinstance(options, MapOptions) else MapOptions.from_dict(options)
    model = _model(case_toml)
    f_hz, torque = float(f_hz), float(torque)
    start = _initial(initial_state)
    verdict = classify_operating_point(model, f_hz, torque=torque, options=opts.verdict,
                                       initial_state=start)
    return point_from_verdict(model, verdict, start is None, wall)


def point_from_verdict(model, verdict, from_equilibrium: bool, wall: float) -> dict:
    """The map point of a verdict already computed (what :func:`compute_point` returns).

    ``verdict`` is :func:`~gearbif.analysis.verdict.classify_operating_point` at the
    point, from the static equilibrium (``from_equilibrium``) or from the previous
    point's final state; ``wall`` is the ``time.perf_counter()`` at which its
    computation began (for the cost). A sweep that computes the same verdict on
    its way hands its points to a map this way (:mod:`gearbif.maps.from_sweep`).
    """
    from ..sweeps.verdicts import verdict_record

    f_hz = float(verdict.point["mesh_frequency_hz"])
    torque = float(verdict.point["torque"])
    record, timing = verdict_record(verdict)
    sim = verdict.record
    ok = verdict.status == "ok" and sim is not None and sim.success
    out = {"format": POINT_FORMAT, "format_version": POINT_FORMAT_VERSION,
           "mesh_frequency_hz": f_hz, "torque": torque,
           "start": "equilibrium" if from_equilibrium else "previous", "status": verdict.status,
           "regime": verdict.regime, "period": verdict.period, "symmetry": verdict.symmetry,
           "verdict": record, "scaled_from_torque": None, "scale_factor": None,
           **{k: None for k in MEASURED}}
    notes: list[str] = []
    if ok:
        out.update(_measures(model, sim))
    else:
        notes.append(f"verdict failed: {verdict.status}")
    final_ok = ok and bool(np.all(np.isfinite(sim.final_q)) and np.all(np.isfinite(sim.final_v)))
    out["notes"] = notes
    # a failed run's end state is where it stopped, not a state to continue from
    out["final_state"] = ({"q": sim.final_q.tolist(), "v": sim.final_v.tolist()} if final_ok
                          else None)
    out["cost"] = {"verdict": timing, "seconds": time.perf_counter() - wall,
                   "computation_id": uuid.uuid4().hex, "pid": os.getpid(),
                   "host": socket.gethostname()}
    return jsonable(out)


def deterministic_fields(record: dict) -> dict:
    """A point record without its ``"cost"`` (what equal inputs reproduce exactly)."""
    return {k: v for k, v in record.items() if k != "cost"}
