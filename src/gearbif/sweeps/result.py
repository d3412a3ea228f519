"""Sweep results: one record per swept point, struct-of-arrays per sweep direction.

A sweep point is one :func:`gearbif.simulate` run. Its *record* (a plain dict of
JSON-able numbers, see :func:`point_record`) is what a checkpoint stores and
what a worker process sends back; :class:`SweepBranch` stacks the records of
one direction into arrays and :class:`SweepResult` holds the branches with the
provenance (case TOML, options, gearbif version).

Recorded quantities of a point, for the chosen coordinate ``x(t)`` over the
recorded periods (``options.periods`` after ``options.transient_periods``):

* ``rms`` = sqrt(mean((x - mean(x))**2)) (mean removed, paper Fig. 4),
* ``peak_to_peak`` = max(x) - min(x), ``mean`` = mean(x),
* ``poincare`` = x at t = t_0 + j * every / f_m (stroboscopic samples, the
  first sample of every ``every``-th mesh period), ``poincare_velocity`` the
  same for dx/dt (NaN when the coordinate has no recorded rate, e.g. ``mesh:``),
* ``separated_fraction`` / ``back_fraction``: fraction of the recorded samples
  each mesh spends with teeth apart / in back-side contact,
* ``final_q``, ``final_v``: the end state [SI], the start of the next point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..integrate.result import SimulationOptions, SimulationResult, rms_about_mean
from ..model.case import CaseError

PARAMETERS = ("mesh_frequency_hz", "torque")
"""Swept parameters: mesh frequency [Hz] or sun torque [N m]."""
DIRECTIONS = ("up", "down")
PARAMETER_UNITS = {"mesh_frequency_hz": "Hz", "torque": "N m"}
COUNTER_NAMES = ("rhs_evaluations", "steps", "rejected_steps", "events", "seconds")


# --------------------------------------------------------------------------- coordinate names
def velocity_coordinate(name: str) -> str | None:
    """Name of the rate of a coordinate (``sun.u`` -> ``sun.u_dot``), None if not recorded."""
    if name.startswith(("mesh:", "force:")) or name.endswith("_dot") or "." not in name:
        return None
    return name + "_dot"


def coordinate_unit(name: str) -> str:
    """SI unit of a coordinate name accepted by :meth:`SimulationResult.coordinate`."""
    if name.startswith("force:"):
        return "N"
    if name.startswith("mesh:"):
        return "m"
    axis = name.rpartition(".")[2]
    rate = axis.endswith("_dot")
    base = "rad" if axis.startswith("theta") else "m"
    return f"{base}/s" if rate else base


def check_coordinate(model, name: str) -> str:
    """Raise CaseError unless ``name`` selects a recorded quantity of ``model``."""
    from ..integrate.result import select_quantity
    from ..integrate.simulate import radii_of

    if not isinstance(name, str) or not name:
        raise CaseError(f"coordinate: must be a non-empty name, got {name!r}")
    z = np.zeros((1, model.n))
    zm = np.zeros((1, model.n_mesh))
    select_quantity(name, model.dof_names, radii_of(model), model.mesh_names, z, z, zm, zm)
    return name


# --------------------------------------------------------------------------- one point
def _f(x) -> float:
    return float(x)


def point_record(result: SimulationResult, *, index: int, direction: str, coordinate: str,
                 poincare_every: int, start: str) -> dict:
    """The record of one sweep point (plain Python numbers; exact float64 values).

    ``start`` says where the point started: ``"equilibrium"`` (static
    equilibrium) or ``"previous"`` (the final state of the previous point).
    A failed simulation is recorded as failed: its ``status`` says what failed
    and where, and every measured number (RMS, Poincare samples, fractions,
    final state) is NaN, never a value from the part it did compute.
    """
    nm = len(result.mesh_names)
    stride = result.samples_per_period * poincare_every
    cnt = result.counters
    where = {"index": index, "direction": direction, "start": start,
             "mesh_frequency_hz": result.mesh_frequency_hz, "torque": result.torque,
             "status": result.status}
    if not result.success:
        return failed_point_record(**where, n_poincare=len(range(0, len(result.t), stride)),
                                   n_mesh=nm, n_free=len(result.dof_names), counters=cnt,
                                   events=len(result.events))
    x = np.asarray(result.coordinate(coordinate), dtype=float)
    rate = velocity_coordinate(coordinate)
    strobe = x[::stride]
    strobe_v = (np.asarray(result.coordinate(rate), dtype=float)[::stride] if rate is not None
                else np.full(strobe.shape, np.nan))
    return _record(where, rms=rms_about_mean(x), peak_to_peak=_f(x.max() - x.min()),
                   mean=_f(x.mean()), poincare=strobe, poincare_velocity=strobe_v,
                   separated_fraction=[np.mean(result.contact[:, m] == 0) for m in range(nm)],
                   back_fraction=[np.mean(result.contact[:, m] == -1) for m in range(nm)],
                   final_q=result.final_q, final_v=result.final_v, counters=cnt,
                   events=len(result.events))


def failed_point_record(*, index: int, direction: str, start: str, mesh_frequency_hz: float,
                        torque: float, status: str, n_poincare: int, n_mesh: int, n_free: int,
                        counters: dict | None = None, events: int = 0) -> dict:
    """The record of a failed sweep point: its status, NaN for every measured number."""
    nan = math.nan
    where = {"index": index, "direction": direction, "start": start,
             "mesh_frequency_hz": mesh_frequency_hz, "torque": torque, "status": status}
    return _record(where, rms=nan, peak_to_peak=nan, mean=nan, poincare=[nan] * n_poincare,
                   poincare_velocity=[nan] * n_poincare, separated_fraction=[nan] * n_mesh,
                   back_fraction=[nan] * n_mesh, final_q=[nan] * n_free, final_v=[nan] * n_free,
                   counters=counters or {}, events=events)


def _record(where: dict, *, rms, peak_to_peak, mean, poincare, poincare_velocity,
            separated_fraction, back_fraction, final_q, final_v, counters, events) -> dict:
    floats = lambda a: [_f(x) for x in a]  # noqa: E731
    return {
        "index": int(where["index"]), "direction": where["direction"],
        "mesh_frequency_hz": _f(where["mesh_frequency_hz"]), "torque": _f(where["torque"]),
        "rms": _f(rms), "peak_to_peak": _f(peak_to_peak), "mean": _f(mean),
        "poincare": floats(poincare), "poincare_velocity": floats(poincare_velocity),
        "separated_fraction": floats(separated_fraction), "back_fraction": floats(back_fraction),
        "status": where["status"], "start": where["start"],
        "rhs_evaluations": int(counters.get("rhs_evaluations", 0)),
        "steps": int(counters.get("steps", 0)),
        "rejected_steps": int(counters.get("rejected_steps", 0)),
        "events": int(events), "seconds": _f(counters.get("seconds", 0.0)),
        "final_q": floats(final_q), "final_v": floats(final_v),
    }


def check_point_record(rec: dict, *, parameter: str, value: float, n_free: int, n_mesh: int,
                       n_poincare: int, verdict: bool = False) -> dict:
    """Check every field of a point record read back (checkpoint); FieldError naming the first bad one.

    ``value`` is the swept parameter's grid value at the record's index. NaN
    is allowed where :func:`point_record` writes it (a failed point's
    measurements, the rate of a coordinate that has none). With ``verdict``
    the record must carry a valid verdict of the same status
    (:func:`gearbif.sweeps.verdicts.check_verdict`).
    """
    from . import fields as F

    def num(key, nan=False, minimum=None):
        x = F.required(rec, key)
        if nan and isinstance(x, float) and x != x:
            return x
        return F.number(x, key, minimum=minimum)

    def nums(key, length, nan):
        for i, x in enumerate(F.sequence(F.required(rec, key), key, length=length)):
            if not (nan and isinstance(x, float) and x != x):
                F.number(x, f"{key}[{i}]")

    for key in PARAMETERS:
        num(key)
    if rec[parameter] != value:
        raise F.FieldError(parameter, f"must be the grid value {value!r} at index {rec['index']}, "
                                      f"got {rec[parameter]!r}")
    ok = F.string(F.required(rec, "status"), "status") == "ok"
    F.string(F.required(rec, "start"), "start", choices=("equilibrium", "previous"))
    for key in ("rms", "peak_to_peak", "mean"):
        num(key, nan=not ok, minimum=None if key == "mean" else 0.0)
    nums("poincare", n_poincare if ok else None, nan=not ok)   # a failed run may be cut short
    nums("poincare_velocity", n_poincare if ok else None, nan=True)
    for key in ("separated_fraction", "back_fraction"):
        nums(key, n_mesh, nan=not ok)
    nums("final_q", n_free, nan=True)
    nums("final_v", n_free, nan=True)
    for key in ("rhs_evaluations", "steps", "rejected_steps", "events"):
        F.integer(F.required(rec, key), key, minimum=0)
    num("seconds", minimum=0.0)
    if verdict:
        from .verdicts import check_verdict

        v = check_verdict(F.required(rec, "verdict"))
        if v["status"] != rec["status"]:
            raise F.FieldError("status", f"must equal verdict.status ({v['status']!r}), got "
                                         f"{rec['status']!r}")
    return rec


# --------------------------------------------------------------------------- one direction
ARRAY_FIELDS = {  # field -> dtype of the stacked array
    "mesh_frequency_hz": np.float64, "torque": np.float64, "rms": np.float64,
    "peak_to_peak": np.float64, "mean": np.float64, "poincare": np.float64,
    "poincare_velocity": np.float64, "separated_fraction": np.float64,
    "back_fraction": np.float64, "rhs_evaluations": np.int64, "steps": np.int64,
    "rejected_steps": np.int64, "events": np.int64, "seconds": np.float64,
    "final_q": np.float64, "final_v": np.float64,
}
TEXT_FIELDS = ("status", "start")


@dataclass(frozen=True)
class SweepBranch:
    """The points of one sweep direction, in the order they were computed.

    Attributes
    ----------
    direction : "up" (increasing parameter) or "down".
    mesh_frequency_hz, torque : (k,) parameter values [Hz], [N m].
    rms, peak_to_peak, mean : (k,) of the sweep coordinate [SI] (NaN if a point failed).
    poincare, poincare_velocity : (k, s) stroboscopic samples of the coordinate and its rate
        (NaN if a point failed).
    separated_fraction, back_fraction : (k, nm) per mesh (``SweepResult.mesh_names``).
    rhs_evaluations, steps, rejected_steps, events : (k,) int cost counters per point.
    seconds : (k,) wall time per point [s].
    final_q, final_v : (k, n) end state of each point [m], [m/s] (NaN if it failed).
    status : per point, "ok" or what failed and where; start : "equilibrium" or "previous".
    verdicts : per point the stored regime verdict (:mod:`gearbif.sweeps.verdicts`), or
        None for a plain sweep (no regime).
    """

    direction: str
    mesh_frequency_hz: np.ndarray
    torque: np.ndarray
    rms: np.ndarray
    peak_to_peak: np.ndarray
    mean: np.ndarray
    poincare: np.ndarray
    poincare_velocity: np.ndarray
    separated_fraction: np.ndarray
    back_fraction: np.ndarray
    rhs_evaluations: np.ndarray
    steps: np.ndarray
    rejected_steps: np.ndarray
    events: np.ndarray
    seconds: np.ndarray
    final_q: np.ndarray
    final_v: np.ndarray
    status: tuple[str, ...]
    start: tuple[str, ...]
    verdicts: tuple | None = None

    def __len__(self) -> int:
        return int(self.rms.shape[0])

    @classmethod
    def from_records(cls, direction: str, records: list[dict]) -> "SweepBranch":
        """Stack point records (ordered by ``index``) into arrays."""
        records = sorted(records, key=lambda r: r["index"])
        if [r["index"] for r in records] != list(range(len(records))):
            raise CaseError(f"sweep {direction}: point records are not contiguous from 0")
        values = {}
        for name, dtype in ARRAY_FIELDS.items():
            values[name] = np.array([r[name] for r in records], dtype=dtype)
        for name in TEXT_FIELDS:
            values[name] = tuple(str(r[name]) for r in records)
        with_verdict = ["verdict" in r for r in records]
        if any(with_verdict) and not all(with_verdict):
            raise CaseError(f"sweep {direction}: some point records carry a verdict, others not")
        values["verdicts"] = tuple(r["verdict"] for r in records) if any(with_verdict) else None
        return cls(direction=direction, **values)

    def parameter_values(self, parameter: str) -> np.ndarray:
        return getattr(self, parameter)

    def ok(self) -> np.ndarray:
        """(k,) bool: which points succeeded."""
        return np.array([s == "ok" for s in self.status], dtype=bool)

    def point(self, i: int, mesh_names: tuple[str, ...]) -> dict:
        """Point ``i`` as a JSON-able dict (NaN -> None)."""
        out = {"direction": self.direction,
               "mesh_frequency_hz": _json(self.mesh_frequency_hz[i]),
               "torque": _json(self.torque[i]), "rms": _json(self.rms[i]),
               "peak_to_peak": _json(self.peak_to_peak[i]), "mean": _json(self.mean[i]),
               "status": self.status[i], "start": self.start[i],
               "separated_fraction": {m: _json(v) for m, v in zip(mesh_names, self.separated_fraction[i])},
               "back_fraction": {m: _json(v) for m, v in zip(mesh_names, self.back_fraction[i])},
               "events": int(self.events[i]),
               "poincare": [_json(v) for v in self.poincare[i]],
               "poincare_velocity": [_json(v) for v in self.poincare_velocity[i]],
               "counters": {"rhs_evaluations": int(self.rhs_evaluations[i]),
                            "steps": int(self.steps[i]),
                            "rejected_steps": int(self.rejected_steps[i]),
                            "seconds": _json(self.seconds[i])}}
        if self.verdicts is not None:
            out["verdict"] = self.verdicts[i]
        return out


def _json(x):
    """A float for JSON: NaN and infinities become None (strict JSON has no NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


# --------------------------------------------------------------------------- the sweep
@dataclass(frozen=True)
class SweepResult:
    """A brute-force sweep: branches (up and/or down) plus provenance.

    Attributes
    ----------
    parameter : "mesh_frequency_hz" or "torque" (the swept one).
    values : (k,) the grid in increasing order (a "down" branch visits it reversed).
    coordinate : the recorded coordinate (e.g. ``sun.u``); ``unit`` its SI unit.
    poincare_every : stroboscopic sample spacing in mesh periods.
    branches : one :class:`SweepBranch` per direction, in the order computed.
    case_name, case_toml : the case (TOML text from :func:`dumps_case`, loads back).
    options : SimulationOptions of every point.
    mesh_names, dof_names : column names of the per-mesh and state arrays.
    gearbif_version : version that computed it.
    status : "ok" if every point succeeded, else a summary of the failures.
    counters : totals (points, points_computed, points_resumed, rhs_evaluations,
        steps, rejected_steps, events, seconds (sum over points), wall_seconds).
    verdict_options : the VerdictOptions of a sweep with a verdict at every point
        (``options`` then describe its recorded response), or None.
    """

    parameter: str
    values: np.ndarray
    coordinate: str
    poincare_every: int
    branches: tuple[SweepBranch, ...]
    case_name: str
    case_toml: str
    options: SimulationOptions
    mesh_names: tuple[str, ...]
    dof_names: tuple[str, ...]
    gearbif_version: str
    status: str
    counters: dict = field(default_factory=dict)
    verdict_options: object = None

    @property
    def success(self) -> bool:
        return self.status == "ok"

    @property
    def unit(self) -> str:
        return coordinate_unit(self.coordinate)

    @property
    def directions(self) -> tuple[str, ...]:
        return tuple(b.direction for b in self.branches)

    def branch(self, direction: str) -> SweepBranch:
        for b in self.branches:
            if b.direction == direction:
                return b
        raise KeyError(f"no '{direction}' branch in this sweep (has: {', '.join(self.directions)})")

    def points(self) -> list[dict]:
        """Every point as a JSON-able dict, branch by branch in computation order."""
        return [b.point(i, self.mesh_names) for b in self.branches for i in range(len(b))]

    @property
    def has_verdicts(self) -> bool:
        return bool(self.branches) and all(b.verdicts is not None for b in self.branches)

    def coexisting_attractors(self) -> list[dict]:
        """Points where the up and down branches' verdicts disagree, each attractor with its
        evidence (:func:`gearbif.sweeps.verdicts.coexisting_attractors`; RMS of the sweep
        coordinate, 5 % tolerance). Empty for a plain sweep."""
        from .verdicts import coexisting_attractors

        return coexisting_attractors(self.points()) if self.has_verdicts else []

    def to_dict(self) -> dict:
        """JSON-able summary: metadata and :meth:`points` (final states left out)."""
        return {"format": "gearbif.sweep-summary", "case": self.case_name,
                "parameter": self.parameter, "parameter_unit": PARAMETER_UNITS[self.parameter],
                "coordinate": self.coordinate, "unit": self.unit,
                "poincare_every": self.poincare_every, "directions": list(self.directions),
                "mesh_names": list(self.mesh_names), "options": self.options.to_dict(),
                "gearbif_version": self.gearbif_version, "status": self.status,
                "counters": dict(self.counters), "points": self.points(),
                "verdict_options": (None if self.verdict_options is None
                                    else self.verdict_options.to_dict()),
                "coexisting_attractors": self.coexisting_attractors(),
                "case_toml": self.case_toml}

    def differing(self, rtol: float = 0.1) -> np.ndarray:
        """Grid values where the up and down RMS differ by more than ``rtol`` (relative).

        Both branches are needed; the comparison is at equal parameter values,
        relative to the larger of the two RMS values.
        """
        up, down = self.branch("up"), self.branch("down")
        pu, pd = up.parameter_values(self.parameter), down.parameter_values(self.parameter)
        order = np.argsort(pd)
        if not np.array_equal(pu, pd[order]):
            raise CaseError("sweep: the up and down branches have different grids")
        a, b = up.rms, down.rms[order]
        big = np.maximum(np.abs(a), np.abs(b))
        return pu[np.abs(a - b) > rtol * big]

    def hysteresis_bands(self, rtol: float = 0.1) -> list[dict]:
        """Runs of neighbouring grid points where up and down differ (see :meth:`differing`).

        Each band is a dict with ``lo``, ``hi`` (first and last differing grid
        value), ``points``, and where the branches jump: the up sweep between
        ``hi`` and the next grid value (``up_jump`` = (hi, next)), the down
        sweep between ``lo`` and the previous one (``down_jump`` = (lo, prev));
        None at the ends of the grid. ``upper`` says which branch is the
        larger inside the band ("down" for a softening, left-leaning peak).
        """
        v = self.values
        diff = set(self.differing(rtol).tolist())
        up = self.branch("up").rms
        down = self.branch("down").rms[::-1]
        bands, i = [], 0
        while i < len(v):
            if v[i] not in diff:
                i += 1
                continue
            j = i
            while j + 1 < len(v) and v[j + 1] in diff:
                j += 1
            sl = slice(i, j + 1)
            bands.append({
                "lo": float(v[i]), "hi": float(v[j]), "points": j - i + 1,
                "up_jump": (float(v[j]), float(v[j + 1])) if j + 1 < len(v) else None,
                "down_jump": (float(v[i]), float(v[i - 1])) if i > 0 else None,
                "upper": "down" if np.mean(down[sl] - up[sl]) > 0 else "up"})
            i = j + 1
        return bands


def summary_status(branches) -> str:
    """"ok", or how many points failed and the first failure."""
    bad = [(b.direction, i, s) for b in branches for i, s in enumerate(b.status) if s != "ok"]
    if not bad:
        return "ok"
    total = sum(len(b) for b in branches)
    d, i, s = bad[0]
    return f"{len(bad)} of {total} points failed (first: {d} point {i}: {s})"


def branch_counters(branches) -> dict:
    out = {"points": sum(len(b) for b in branches)}
    for name in COUNTER_NAMES:
        total = sum(getattr(b, name).sum() for b in branches)
        out[name] = float(total) if name == "seconds" else int(total)
    return out


_PREFIXES = ((1e-9, "n"), (1e-6, "µ"), (1e-3, "m"), (1.0, ""), (1e3, "k"), (1e6, "M"))


def si_scale(values, unit: str) -> tuple[float, str]:
    """(factor, prefixed unit) so that ``values * factor`` reads between 1 and 1000.

    Only units with a metric prefix are scaled (m, m/s, N, rad, rad/s, Hz).
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    big = float(np.max(np.abs(v))) if v.size else 0.0
    if big == 0.0 or unit in ("", "-"):
        return 1.0, unit
    scale = 1.0
    name = ""
    for s, p in _PREFIXES:
        if big >= s * 0.999:
            scale, name = s, p
    if unit.startswith("rad") and scale > 1.0:
        scale, name = 1.0, ""
    return 1.0 / scale, name + unit
