"""One point of a stability map: simulate, measure, classify (runs in a worker process).

:func:`compute_point` is a plain picklable function of plain data (the case as
canonical TOML text, numbers, lists, :class:`MapOptions`), so that any
``concurrent.futures`` executor -- a local process pool or a Dask cluster --
can run it. Its result is a JSON-serialisable dict; every field except
``"cost"`` is a deterministic function of the inputs (same input, same output,
bit for bit), which is what makes resumed maps identical to uninterrupted ones.

Measured quantities
-------------------
rms, peak_to_peak
    Of the sun rotation as arc length u_s = r_s theta_s [m] over the recorded
    periods, mean removed (paper Fig. 4).
contact_loss
    Per mesh, the fraction of recorded samples not in drive-side contact
    (separated or back side); ``contact_loss_overall`` is the fraction of
    samples in which at least one mesh has lost drive-side contact.
regime
    :func:`gearbif.analysis.classify.classify_regime` on the stroboscopic
    samples x_i = [q_i - q_eq, v_i / (2 pi f_m)] (displacements about the
    static equilibrium at this torque and velocities scaled to metres, so both
    halves have comparable size), with the largest Lyapunov exponent as
    evidence when it was computed.
lyapunov
    Largest exponent lambda_1 [1/s] by
    :func:`gearbif.analysis.lyapunov.gear_lyapunov` (m = 1), continued from
    the final simulated state for ``lyapunov_periods`` mesh periods.
imbalance, imbalance_rms
    :func:`gearbif.analysis.imbalance.imbalance`: RMS force of the sun on its
    bearing [N] (``imbalance_rms``; zero for a balanced response, and for a
    case whose sun translations are locked), with the mean removed, relative
    to the nominal mesh force, and the cyclic-symmetry index of the planets.

Optional analyses are looked up by :data:`ANALYSES`; a module that is not
importable gives ``null`` with a note in ``"notes"``, and so does an analysis
that fails (the map goes on).
"""

from __future__ import annotations

import functools
import math
import os
import socket
import time
import uuid
from dataclasses import asdict, dataclass

import numpy as np

from ..integrate.result import SimulationOptions
from ..model.case import CaseError
from .point_file import POINT_FORMAT


@dataclass(frozen=True)
class MapOptions:
    """How each map point is computed.

    Parameters
    ----------
    transient_periods : int
        Mesh periods integrated and discarded per point (paper: 950). A point
        continues from the final state of the previous point of its sweep.
    periods : int
        Mesh periods recorded per point (paper: 50).
    samples_per_period : int
        Output samples per mesh period (paper: 100).
    rtol : float
        Integrator relative tolerance.
    lyapunov_periods : int
        Mesh periods for the largest Lyapunov exponent (0: not computed).
    torque_scaling : bool
        Use the torque-proportional law where it holds (compute the largest
        torque, scale the others, check each scaled point; see
        :mod:`gearbif.maps.scaled`).
    """

    transient_periods: int = 950
    periods: int = 50
    samples_per_period: int = 100
    rtol: float = 1e-8
    lyapunov_periods: int = 100
    torque_scaling: bool = True

    def __post_init__(self):
        self.simulation_options()  # validates (CaseError naming the field)
        v = self.lyapunov_periods
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 0:
            raise CaseError(f"options.lyapunov_periods: must be a non-negative integer, got {v!r}")

    def simulation_options(self) -> SimulationOptions:
        return SimulationOptions(transient_periods=self.transient_periods, periods=self.periods,
                                 samples_per_period=self.samples_per_period, rtol=self.rtol)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "MapOptions":
        """MapOptions from a dict (a manifest's): unknown keys and wrong types are refused."""
        from ..sweeps import fields as F

        F.mapping(data, "options")
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise CaseError(f"options: unknown map option(s) {', '.join(unknown)}")
        for key, value in data.items():
            kind = cls.__dataclass_fields__[key].type
            check = {"int": F.integer, "float": F.number, "bool": F.boolean}[kind]
            check(value, f"options.{key}")
        return cls(**data)


# --------------------------------------------------------------------------- JSON hygiene
def jsonable(value):
    """Plain JSON types: numpy scalars/arrays to Python, tuples to lists, NaN/inf to None,
    complex numbers to [re, im] (shared by maps, reports and the main job)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return x if math.isfinite(x) else None
    if isinstance(value, (complex, np.complexfloating)):
        return [jsonable(value.real), jsonable(value.imag)]
    if value is None or isinstance(value, str):
        return value
    return str(value)


# --------------------------------------------------------------------------- optional analyses
def _lyapunov(model, f_hz, torque, sim, opts: MapOptions):
    """Largest Lyapunov exponent from the final simulated state: (summary, cost counters)."""
    from gearbif.analysis.lyapunov import gear_lyapunov

    res = gear_lyapunov(model, f_hz, torque=torque, m=1, transient_periods=0,
                        periods=opts.lyapunov_periods, rtol=opts.rtol,
                        initial_state=(sim.final_q, sim.final_v), seed=0)
    out = {"largest": float(res.exponents[0]) if res.exponents.size else None,
           "error": float(res.error[0]) if res.error.size else None,
           "per_period": (float(res.exponents[0]) / f_hz) if res.exponents.size else None,
           "periods": int(opts.lyapunov_periods), "status": res.status}
    return out, dict(res.counters)


def _classification(samples, f_hz, lyap):
    """Regime from the stroboscopic samples (and the Lyapunov exponent when known)."""
    from gearbif.analysis.classify import RegimeEvidence, classify_regime

    ok = lyap is not None and lyap.get("status") == "ok" and lyap.get("largest") is not None
    ev = RegimeEvidence(samples=samples, time_unit=1.0 / f_hz, base_frequency=f_hz,
                        lyapunov_exponent=lyap["largest"] if ok else None,
                        lyapunov_error=lyap["error"] if ok else None)
    return classify_regime(ev).to_dict()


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


ANALYSES = {"lyapunov": _lyapunov, "classification": _classification, "imbalance": _imbalance}
"""Optional analyses (each may be missing): name -> function, see :func:`compute_point`."""


def _optional(name, notes, *args):
    """Run an optional analysis; a missing module or a failure gives None and a note."""
    try:
        return ANALYSES[name](*args)
    except ImportError as exc:
        notes.append(f"{name}: not available ({exc.name or exc})")
    except Exception as exc:  # noqa: BLE001 - one bad analysis must not sink the map
        notes.append(f"{name}: failed ({type(exc).__name__}: {exc})")
    return None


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
    """Simulate one map point and measure it.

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
        JSON-serialisable: ``mesh_frequency_hz``, ``torque``, ``status``,
        ``rms``, ``peak_to_peak``, ``contact``, ``contact_loss``,
        ``contact_loss_overall``, ``regime``, ``period``, ``classification``,
        ``lyapunov``, ``imbalance``, ``imbalance_rms``, ``notes``, ``final_state`` and
        ``cost`` (timings, counters, a unique ``computation_id``: the only
        non-deterministic part).
    """
    from ..integrate.simulate import simulate

    wall = time.perf_counter()
    opts = options if isinstance(options, MapOptions) else MapOptions.from_dict(options)
    model = _model(case_toml)
    f_hz, torque = float(f_hz), float(torque)
    start = _initial(initial_state)
    notes: list[str] = []
    sim = simulate(model, f_hz, torque=torque, options=opts.simulation_options(), initial_state=start)
    out = {"format": POINT_FORMAT, "mesh_frequency_hz": f_hz, "torque": torque,
           "start": "equilibrium" if start is None else "previous",
           "status": sim.status, "rms": None, "peak_to_peak": None, "contact": None,
           "contact_loss": None, "contact_loss_overall": None, "regime": None, "period": None,
           "classification": None, "lyapunov": None, "imbalance": None, "imbalance_rms": None,
           "deflection_margin": None, "scaled_from_torque": None, "scale_factor": None}
    cost = {"simulation": dict(sim.counters)}
    # a failed run's end state is where it stopped, not a state to continue from
    final_ok = sim.success and bool(np.all(np.isfinite(sim.final_q)) and np.all(np.isfinite(sim.final_v)))
    if sim.success:
        out["rms"] = sim.rms("sun.u")
        out["peak_to_peak"] = sim.peak_to_peak("sun.u")
        out["contact"] = sim.contact_fractions()
        out["contact_loss"] = {m: 1.0 - fr["drive"] for m, fr in out["contact"].items()}
        out["contact_loss_overall"] = float(np.mean(np.any(sim.contact != 1, axis=1)))
        b = np.asarray(model.arrays.b)
        out["deflection_margin"] = {   # min over the samples of D - b (None: linear mesh)
            name: (float(np.min(sim.mesh_deflection[:, m]) - b[m]) if b[m] > 0 else None)
            for m, name in enumerate(sim.mesh_names)}
        if opts.lyapunov_periods > 0:
            lyap = _optional("lyapunov", notes, model, f_hz, torque, sim, opts)
            if lyap is not None:
                out["lyapunov"], cost["lyapunov"] = lyap
        else:
            notes.append("lyapunov: not computed (lyapunov_periods = 0)")
        q_eq = model.equilibrium.q + model.equilibrium_state(torque)[:model.n]
        strobe = sim.stroboscopic()
        samples = np.concatenate([strobe[:, :model.n] - q_eq,
                                  strobe[:, model.n:] / (2.0 * np.pi * f_hz)], axis=1)
        cls = _optional("classification", notes, samples, f_hz, out["lyapunov"])
        if cls is not None:
            out["classification"] = cls
            out["regime"], out["period"] = cls["regime"], cls["period"]
        out["imbalance"] = _optional("imbalance", notes, model, sim)
        if out["imbalance"] is not None:
            out["imbalance_rms"] = out["imbalance"]["sun_rms"]
    else:
        notes.append(f"simulation failed: {sim.status}")
    out["notes"] = notes
    out["final_state"] = ({"q": sim.final_q.tolist(), "v": sim.final_v.tolist()} if final_ok
                          else None)
    cost.update(seconds=time.perf_counter() - wall, computation_id=uuid.uuid4().hex,
                pid=os.getpid(), host=socket.gethostname())
    out["cost"] = cost
    return jsonable(out)


def deterministic_fields(record: dict) -> dict:
    """A point record without its ``"cost"`` (what equal inputs reproduce exactly)."""
    return {k: v for k, v in record.items() if k != "cost"}
