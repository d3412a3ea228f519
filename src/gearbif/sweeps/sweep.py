"""Brute-force frequency and torque sweeps with continuation (jump phenomena).

A sweep visits a grid of mesh frequencies (or sun torques) in increasing
("up") or decreasing ("down") order; every point is a :func:`gearbif.simulate`
run that starts from the *final state of the previous point*, so that a sweep
stays on the branch it is on until that branch ends (loses stability) and then
jumps: up and down sweeps differ inside hysteresis bands. The first point of
each branch starts from the static equilibrium at its parameter values, and so
does a point following a failed one. ``direction="both"`` runs an up and an
independent down branch (the down branch starts from the equilibrium at the
top of the grid, so the two can run in parallel).

Each point records the RMS (mean removed), peak-to-peak and mean of one
coordinate over the recorded periods, its stroboscopic (Poincare) samples, the
time fraction each mesh spends separated or in back contact, the end state,
status and cost counters (see :mod:`gearbif.sweeps.result`).

With ``verdict`` (a :class:`~gearbif.analysis.verdict.VerdictOptions`) every
point is instead the regime verdict
:func:`~gearbif.analysis.verdict.classify_operating_point` from the previous
point's final state: the record then carries the verdict
(:func:`gearbif.sweeps.verdicts.verdict_record`) and its measured quantities
come from the verdict's recorded response (``verdict.record_periods``
periods). A plain sweep carries no regime.

Checkpoints: with ``checkpoint=path`` every finished point is appended to a
JSON-lines file (first line: a header describing the sweep) and flushed to
disk; running the same sweep again with the same path skips the points already
there and continues from the last stored end state, which gives bit-identical
results. A checkpoint written for another case, grid, options or coordinate is
refused with a CaseError.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .._version import __version__
from ..analysis.verdict import VerdictOptions, classify_operating_point
from ..integrate.result import SimulationOptions
from ..integrate.simulate import as_model, simulate
from ..model.case import Case, CaseError
from ..model.casefile import dumps_case
from ..model.gear_model import build_model
from .checkpoint import SweepCheckpoint
from .result import (DIRECTIONS, SweepBranch, SweepResult, branch_counters,
                     check_coordinate, check_point_record, failed_point_record, point_record,
                     summary_status)
from .verdicts import verdict_record

SWEEP_OPTIONS = SimulationOptions()
"""Default per-point options: the paper's 950 transient + 50 recorded periods, 100 samples each."""
SWEEP_MEMORY_LIMIT = 2e9
"""Largest estimated memory [bytes] of a sweep's point records (see :func:`sweep_memory`)."""
BYTES_PER_NUMBER = 53
"""Memory per recorded number of a point: 45 bytes in the Python record (measured with
tracemalloc on the built-in cases) plus 8 in the stacked array of the result."""


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep (picklable: the unit of work of :func:`parallel_sweeps`).

    Build it with :func:`frequency_sweep_spec` or :func:`torque_sweep_spec`.

    Attributes
    ----------
    case : Case
    parameter : "mesh_frequency_hz" or "torque".
    values : increasing grid of the swept parameter [Hz] or [N m].
    fixed : the other parameter: sun torque [N m] of a frequency sweep, mesh
        frequency [Hz] of a torque sweep.
    direction : "up", "down" or "both".
    options : SimulationOptions of every point.
    coordinate : recorded coordinate (default ``sun.u`` = sun rotation x base radius [m]).
    poincare_every : stroboscopic samples every this many mesh periods.
    checkpoint : path of the checkpoint file, or None.
    verdict : VerdictOptions of the regime verdict at every point, or None (a
        plain sweep: ``options`` per point, no regime). With a verdict,
        ``options`` describe its recorded response (:func:`record_options`).
    """

    case: Case
    parameter: str
    values: tuple[float, ...]
    fixed: float
    direction: str = "up"
    options: SimulationOptions = field(default_factory=lambda: SWEEP_OPTIONS)
    coordinate: str = "sun.u"
    poincare_every: int = 1
    checkpoint: str | None = None
    verdict: VerdictOptions | None = None

    @property
    def directions(self) -> tuple[str, ...]:
        return DIRECTIONS if self.direction == "both" else (self.direction,)

    def grid(self, direction: str) -> tuple[float, ...]:
        """Parameter values in the order the ``direction`` branch visits them."""
        return self.values if direction == "up" else self.values[::-1]

    def point_parameters(self, value: float) -> tuple[float, float]:
        """(mesh frequency [Hz], torque [N m]) of the point at swept ``value``."""
        if self.parameter == "mesh_frequency_hz":
            return value, self.fixed
        return self.fixed, value

    def header(self) -> dict:
        """Everything a checkpoint must agree on to be resumed (JSON-able)."""
        head = {"case_toml": dumps_case(self.case), "parameter": self.parameter,
                "values": list(self.values), "fixed": self.fixed, "direction": self.direction,
                "options": self.options.to_dict(), "coordinate": self.coordinate,
                "poincare_every": self.poincare_every, "gearbif_version": __version__}
        if self.verdict is not None:   # a plain sweep's header is as it always was
            head["verdict"] = self.verdict.to_dict()
        return head


def record_options(verdict: VerdictOptions) -> SimulationOptions:
    """The SimulationOptions of a verdict's recorded response (what a verdict sweep records)."""
    return SimulationOptions(transient_periods=verdict.transient_periods,
                             periods=verdict.record_periods,
                             samples_per_period=verdict.samples_per_period, rtol=verdict.rtol,
                             method=verdict.method)


# --------------------------------------------------------------------------- validation
def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise CaseError(f"{name}: must be an integer >= 1, got {value!r}")
    return int(value)


def _finite(value, name: str, positive: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise CaseError(f"{name}: must be a number, got {value!r}") from None
    if not math.isfinite(x) or (positive and x <= 0):
        kind = "a positive finite number" if positive else "a finite number"
        raise CaseError(f"{name}: must be {kind}, got {value!r}")
    return x


def format_bytes(n: float) -> str:
    """``3.2 GB``, ``850 MB``, ``12 kB`` (decimal units)."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


VERDICT_NUMBERS = 150
"""Numbers in a stored verdict (evidence, multipliers, measures, budget; text counted as numbers)."""


def point_numbers(model, options: SimulationOptions, poincare_every: int,
                  verdict: bool = False) -> int:
    """Numbers in one point record: Poincare samples and rates, contact fractions, end state."""
    strobe = -(-options.periods // poincare_every)
    return 2 * strobe + 2 * model.n_mesh + 2 * model.n + 12 + (VERDICT_NUMBERS if verdict else 0)


def sweep_memory(points: int, n_branches: int, model, options: SimulationOptions,
                 poincare_every: int, verdict: bool = False) -> float:
    """Estimated memory [bytes] of the point records of a sweep (they all stay in memory)."""
    return float(points) * n_branches * point_numbers(model, options, poincare_every, verdict) \
        * BYTES_PER_NUMBER


def check_sweep_size(points: int, n_branches: int, model, options: SimulationOptions,
                     poincare_every: int, name: str = "points", verdict: bool = False) -> None:
    """Refuse (CaseError) a sweep whose records would exceed :data:`SWEEP_MEMORY_LIMIT`.

    The one-line message gives the estimate, the limit, the largest number of
    points that fits with these options and the mesh periods it would integrate.
    """
    need = sweep_memory(points, n_branches, model, options, poincare_every, verdict)
    if need <= SWEEP_MEMORY_LIMIT:
        return
    most = int(SWEEP_MEMORY_LIMIT // sweep_memory(1, n_branches, model, options, poincare_every,
                                                  verdict))
    periods = float(points) * n_branches * (options.transient_periods + options.periods)
    raise CaseError(f"{name}: {points} points would hold about {format_bytes(need)} of point "
                    f"records in memory (and integrate {periods:.3g} mesh periods), more than the "
                    f"limit of {format_bytes(SWEEP_MEMORY_LIMIT)}: use at most {most} points with "
                    f"these options (fewer periods or a larger poincare_every hold less)")


def _grid(lo, hi, points, names, positive) -> tuple[float, ...]:
    lo = _finite(lo, names[0], positive)
    hi = _finite(hi, names[1], positive)
    points = _positive_int(points, "points")
    if not (lo < hi or (points == 1 and lo == hi)):
        raise CaseError(f"{names[0]}: must be smaller than {names[1]} (or equal to it for one "
                        f"point), got {lo:g} >= {hi:g}")
    return tuple(float(v) for v in np.linspace(lo, hi, points))


def _common(case, direction, options, coordinate, poincare_every, checkpoint, verdict):
    model = as_model(case)
    if direction not in ("up", "down", "both"):
        raise CaseError(f"direction: must be 'up', 'down' or 'both', got {direction!r}")
    if verdict is not None:
        if not isinstance(verdict, VerdictOptions):
            raise CaseError(f"verdict: expected VerdictOptions, got {type(verdict).__name__}")
        if options is not None:
            raise CaseError("options: a sweep with a verdict records what the verdict records "
                            "(verdict.record_periods etc.); give verdict options only")
        options = record_options(verdict)
    opts = SWEEP_OPTIONS if options is None else options
    if not isinstance(opts, SimulationOptions):
        raise CaseError(f"options: expected SimulationOptions, got {type(opts).__name__}")
    every = _positive_int(poincare_every, "poincare_every")
    if every > opts.periods:
        raise CaseError(f"poincare_every: must not exceed options.periods = {opts.periods}, got {every}")
    check_coordinate(model, coordinate)
    ckpt = None if checkpoint is None else str(checkpoint)
    return model, opts, every, ckpt


def frequency_sweep_spec(case, f_from, f_to, points, *, direction="up", torque=None,
                         options=None, coordinate="sun.u", poincare_every=1,
                         checkpoint=None, verdict=None) -> SweepSpec:
    """Validated :class:`SweepSpec` of a mesh-frequency sweep over linspace(f_from, f_to, points)."""
    model, opts, every, ckpt = _common(case, direction, options, coordinate, poincare_every,
                                       checkpoint, verdict)
    check_sweep_size(_positive_int(points, "points"), 2 if direction == "both" else 1, model,
                     opts, every, verdict=verdict is not None)
    values = _grid(f_from, f_to, points, ("f_from", "f_to"), positive=True)
    t = model.case.sun_torque if torque is None else _finite(torque, "torque")
    return SweepSpec(model.case, "mesh_frequency_hz", values, float(t), direction, opts,
                     coordinate, every, ckpt, verdict)


def torque_sweep_spec(case, mesh_frequency_hz, t_from, t_to, points, *, direction="up",
                      options=None, coordinate="sun.u", poincare_every=1,
                      checkpoint=None, verdict=None) -> SweepSpec:
    """Validated :class:`SweepSpec` of a sun-torque sweep over linspace(t_from, t_to, points)."""
    model, opts, every, ckpt = _common(case, direction, options, coordinate, poincare_every,
                                       checkpoint, verdict)
    check_sweep_size(_positive_int(points, "points"), 2 if direction == "both" else 1, model,
                     opts, every, verdict=verdict is not None)
    f = _finite(mesh_frequency_hz, "mesh_frequency_hz", positive=True)
    values = _grid(t_from, t_to, points, ("t_from", "t_to"), positive=False)
    return SweepSpec(model.case, "torque", values, f, direction, opts, coordinate, every, ckpt,
                     verdict)


# --------------------------------------------------------------------------- running
def run_branch(spec: SweepSpec, direction: str, done: list[dict] = (), on_point=None,
               model=None, keep=None) -> list[dict]:
    """Compute the points of one branch after the ``done`` ones; return all its records.

    ``on_point(record)`` is called after each newly computed point (checkpoint,
    progress). The model is rebuilt from ``spec.case`` unless given, so that a
    worker process computes exactly what the parent would. ``keep``, a keeper
    (:class:`~gearbif.sweeps.verdicts.RepresentativeResponses`,
    :class:`~gearbif.sweeps.verdicts.Keepers`, ...), is offered every newly
    computed verdict point: ``keep.offer(record, response, verdict=...,
    initial_state=...)`` with its recorded response, the Verdict and the (q, v)
    it started from (None: the static equilibrium).
    """
    model = build_model(spec.case) if model is None else model
    grid = spec.grid(direction)
    records = list(done)
    state = None
    if records and records[-1]["status"] == "ok":
        state = (np.array(records[-1]["final_q"], dtype=float),
                 np.array(records[-1]["final_v"], dtype=float))
    for i in range(len(records), len(grid)):
        f, torque = spec.point_parameters(grid[i])
        start = "equilibrium" if state is None else "previous"
        if spec.verdict is None:
            res = simulate(model, f, torque=torque, options=spec.options, initial_state=state)
            rec = point_record(res, index=i, direction=direction, coordinate=spec.coordinate,
                               poincare_every=spec.poincare_every, start=start)
        else:
            res, rec, verdict = _verdict_point(model, spec, f, torque, state, index=i,
                                               direction=direction, start=start)
            if keep is not None:
                keep.offer(rec, res, verdict=verdict, initial_state=state)
        records.append(rec)
        if on_point is not None:
            on_point(rec)
        good = res is not None and res.success and np.all(np.isfinite(res.final_q)) \
            and np.all(np.isfinite(res.final_v))
        state = (res.final_q, res.final_v) if good else None
    return records


def _verdict_point(model, spec: SweepSpec, f: float, torque: float, state, **where):
    """(recorded response or None if failed, point record, Verdict) at one sweep point."""
    v = classify_operating_point(model, f, torque=torque, options=spec.verdict,
                                 initial_state=state)
    record, timing = verdict_record(v)
    res = v.record
    if res is not None and v.status == "ok":
        rec = point_record(res, coordinate=spec.coordinate, poincare_every=spec.poincare_every,
                           **where)
    else:   # the assessment or its record failed: no measured number
        opts = spec.options
        rec = failed_point_record(**where, mesh_frequency_hz=f, torque=torque, status=v.status,
                                  n_poincare=-(-opts.periods // spec.poincare_every),
                                  n_mesh=model.n_mesh, n_free=model.n)
        res = None
    budget = record.get("budget") or {}
    rec.update(verdict=record, seconds=float(timing.get("wall_seconds", 0.0)),
               rhs_evaluations=rec["rhs_evaluations"] + int(budget.get("rhs_evaluations") or 0))
    return res, rec, v


def assemble(spec: SweepSpec, records: dict[str, list[dict]], *, resumed: int,
             wall_seconds: float) -> SweepResult:
    """The :class:`SweepResult` of ``spec`` from its point records per direction."""
    model = build_model(spec.case)
    branches = tuple(SweepBranch.from_records(d, records[d]) for d in spec.directions)
    counters = branch_counters(branches)
    counters.update(points_resumed=int(resumed), points_computed=counters["points"] - int(resumed),
                    wall_seconds=float(wall_seconds))
    return SweepResult(parameter=spec.parameter, values=np.array(spec.values, dtype=float),
                       coordinate=spec.coordinate, poincare_every=spec.poincare_every,
                       branches=branches, case_name=spec.case.name,
                       case_toml=dumps_case(spec.case), options=spec.options,
                       mesh_names=model.mesh_names, dof_names=model.dof_names,
                       gearbif_version=__version__, status=summary_status(branches),
                       counters=counters, verdict_options=spec.verdict)


def progress_bar(total: int, initial: int, enabled: bool, desc: str):
    """A tqdm bar over sweep points; a silent stand-in when disabled or stderr is not a TTY."""
    show = bool(enabled) and hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, disable=not show, desc=desc, unit="pt",
                dynamic_ncols=True, leave=False)


def open_checkpoint(spec: SweepSpec) -> tuple[SweepCheckpoint | None, dict[str, list[dict]]]:
    """The checkpoint of ``spec`` (None without one) and the records already in it."""
    if spec.checkpoint is None:
        return None, {d: [] for d in spec.directions}
    from .fields import FieldError

    ckpt = SweepCheckpoint.open(spec.checkpoint, spec.header())
    model = build_model(spec.case)
    done = {d: ckpt.records(d, len(spec.values)) for d in spec.directions}
    n_poincare = -(-spec.options.periods // spec.poincare_every)
    for d, recs in done.items():
        grid = spec.grid(d)
        for rec in recs:
            try:
                check_point_record(rec, parameter=spec.parameter, value=grid[rec["index"]],
                                   n_free=model.n, n_mesh=model.n_mesh, n_poincare=n_poincare,
                                   verdict=spec.verdict is not None)
            except FieldError as exc:
                ckpt.close()
                raise CaseError(f"checkpoint {spec.checkpoint}: the {d} point {rec['index']} is "
                                f"damaged: {exc}; delete the checkpoint to start the sweep "
                                f"over") from None
    return ckpt, done


def run_sweep(spec: SweepSpec, progress: bool = True, keep=None) -> SweepResult:
    """Run every branch of ``spec`` in this process (see :func:`parallel_sweeps` for more).

    ``keep``: a keeper to fill (see :func:`run_branch`).
    """
    wall = time.perf_counter()
    model = build_model(spec.case)
    ckpt, done = open_checkpoint(spec)
    resumed = sum(len(r) for r in done.values())
    total = len(spec.values) * len(spec.directions)
    unit = "Hz" if spec.parameter == "mesh_frequency_hz" else "N m"
    records = {}
    try:
        with progress_bar(total, resumed, progress, f"{spec.case.name} sweep") as bar:
            def on_point(rec):
                if ckpt is not None:
                    ckpt.append(rec)
                bar.set_postfix_str(f"{rec['direction']} {rec[spec.parameter]:.6g} {unit}", refresh=False)
                bar.update(1)

            for d in spec.directions:
                records[d] = run_branch(spec, d, done[d], on_point, model=model, keep=keep)
    finally:
        if ckpt is not None:
            ckpt.close()
    return assemble(spec, records, resumed=resumed, wall_seconds=time.perf_counter() - wall)


def _run(spec: SweepSpec, progress: bool, workers) -> SweepResult:
    from .workers import check_workers

    if check_workers(workers) == 1 or len(spec.directions) == 1:
        return run_sweep(spec, progress)
    from .parallel import parallel_sweeps

    return parallel_sweeps([spec], workers=workers, progress=progress)[0]


def frequency_sweep(case, f_from: float, f_to: float, points: int, direction: str = "up", *,
                    torque: float | None = None, options: SimulationOptions | None = None,
                    coordinate: str = "sun.u", poincare_every: int = 1, progress: bool = True,
                    checkpoint=None, workers: int | None = 1,
                    verdict: VerdictOptions | None = None) -> SweepResult:
    """Sweep the mesh frequency over ``linspace(f_from, f_to, points)`` [Hz].

    Parameters
    ----------
    case : Case, GearModel or str (built-in name or case file)
    f_from, f_to : float
        Grid ends [Hz], 0 < f_from < f_to.
    points : int
        Number of grid points (>= 1).
    direction : {"up", "down", "both"}
        Visit order; "both" runs an up and a down branch, each from the
        equilibrium at its first point.
    torque : float, optional
        Sun torque [N m] (default: the case's).
    options : SimulationOptions, optional
        Per point (default: 950 transient + 50 recorded periods, 100 samples
        per period, as the paper's Fig. 4).
    coordinate : str
        Recorded quantity (see :meth:`SimulationResult.coordinate`).
    poincare_every : int
        Stroboscopic samples every this many mesh periods.
    progress : bool
        tqdm bar over points (only when stderr is a terminal).
    checkpoint : path, optional
        JSON-lines checkpoint; an existing one for the same sweep is resumed.
    workers : int or None
        Processes computing at once (:mod:`gearbif.sweeps.workers`): 1
        (default) in this process; N > 1 or None (the available cores) runs the
        two branches of "both" in parallel processes (at most one per branch).
    verdict : VerdictOptions, optional
        Run the regime verdict at every point, chained along the branch
        (``options`` must then be None: the verdict's record is recorded).

    Returns
    -------
    SweepResult
    """
    spec = frequency_sweep_spec(case, f_from, f_to, points, direction=direction, torque=torque,
                                options=options, coordinate=coordinate,
                                poincare_every=poincare_every, checkpoint=checkpoint,
                                verdict=verdict)
    return _run(spec, progress, workers)


def torque_sweep(case, mesh_frequency_hz: float, t_from: float, t_to: float, points: int,
                 direction: str = "up", *, options: SimulationOptions | None = None,
                 coordinate: str = "sun.u", poincare_every: int = 1, progress: bool = True,
                 checkpoint=None, workers: int | None = 1,
                 verdict: VerdictOptions | None = None) -> SweepResult:
    """Sweep the sun torque over ``linspace(t_from, t_to, points)`` [N m] at one mesh frequency.

    Parameters as :func:`frequency_sweep`; ``mesh_frequency_hz`` [Hz] is fixed,
    0 <= t_from < t_to (reverse drive, a negative torque, is not supported).
    """
    spec = torque_sweep_spec(case, mesh_frequency_hz, t_from, t_to, points, direction=direction,
                             options=options, coordinate=coordinate,
                             poincare_every=poincare_every, checkpoint=checkpoint,
                             verdict=verdict)
    return _run(spec, progress, workers)

