"""The main job: one call (``gearbif run CASE``) from a case to a full analysis report.

:func:`run_analysis` runs, with defaults sized for minutes on two cores:

1. **modes** of the linearised model (``modes.json``);
2. an **up and down frequency sweep** of the sun rotation ``sun.u`` over the
   interesting band (default from the modes: ``f_1 / 1.75`` to ``1.7 f_6``,
   ``f_1`` the lowest and ``f_6`` the sixth elastic natural frequency counting
   multiplicity, rounded to two significant digits; 1000-9000 Hz for
   ``masoumi2015-translational``), every point the regime verdict
   (:func:`gearbif.analysis.verdict.classify_operating_point`) from the previous
   point's final state (``sweep.npz``, resumable through
   ``sweep.checkpoint.jsonl``);
3. a small **speed × torque map** (torques 0.5, 1, 1.5 times the case torque,
   0.5 and 1 with ``--quick``; the map store ``map/``, resumable) if
   :mod:`gearbif.maps` is installed, every point a verdict as well;
4. **continuation of the primary resonance** (the largest sweep RMS): period-1
   orbits from 1.2 f_peak down to 0.75 f_peak, starting from the sweep's state
   there (``branch.json``) if :mod:`gearbif.bifurcation` is installed;
5. **examples**: for every distinct verdict of the sweep (regime, period,
   symmetry) the point of largest RMS, its verdict's recorded response saved
   (``examples/*.npz``): no classification of its own (``computed_again`` in
   its entry of ``run.json``: whether the response had to be computed again,
   see below);
6. the **report** ``report.html`` (+ ``report.json``), built from the saved
   files (its figures drawn on the workers: the examples' from the moment they
   are saved, the sections' while this process draws what they have not started),
   every figure of it also as PNG with the data drawn as NPZ in ``figures/``,
   and ``run.json``, the manifest of the run (case, options, gearbif version,
   command line, timings, files, the verdicts of the examples and a digest of the sweep's and the
   map's verdicts: counts, every undetermined / not settled point with its
   reason, coexisting attractors).

Steps 2-5 share one pool of warm worker processes, whose fork server is
started before this process imports the pipeline (:mod:`gearbif.sweeps.server`):
the sweep's two branches are submitted first (the longest chains), the map's
points queue behind them and run while the sweep goes on, the continuation
starts when the first branch is done, from the resonance found so far (kept
if the whole sweep's resonance gives the same start, else started again:
:mod:`gearbif.pipeline_continuation`), and the examples take the recorded
responses the sweep's verdicts made. Nothing is computed twice: when the map has the sweep's
frequencies and budgets and the case torque is one it computes (``--quick``:
torques 0.5 and 1 times the case torque, the smaller scaled from the larger),
its chains at the case torque *are* the sweep's branches, so the sweep hands
them their points (:mod:`gearbif.maps.from_sweep`) and the map, run after
it, computes only what is left; only a point resumed from an earlier run,
whose response or verdict was not kept, is computed again from its start
state. ``timings`` in ``run.json``: ``modes``; ``sweep``, ``map`` and
``computation`` (sweep, map, continuation and examples all done), each the
wall seconds after the computation began (they overlap); ``report``;
``total``. A missing optional piece is skipped with a
note in ``run.json`` and in the report. Running again into the same folder
resumes the sweep and the map (same case and options required) and recomputes
the rest.
"""

from __future__ import annotations

import concurrent.futures as cf
import datetime as _dt
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ._version import __version__
from .model.case import Case, CaseError
from .pipeline_continuation import (continuation_available, continuation_plan,
                                    continuation_task, submit_continuation)
from .pipeline_examples import collect_jobs, draw_examples_ahead, example_label, example_task
from .pipeline_map import map_chains_of_sweep, map_grid, run_map
from .pipeline_summary import format_summary, run_summary, verdict_digest  # noqa: F401 (re-exported)

RUN_FORMAT = "gearbif.run"


@dataclass(frozen=True)
class RunOptions:
    """Settings of :func:`run_analysis` (defaults: the full job; :meth:`quick`: a fast look).

    Every sweep and map point is a regime verdict (:class:`VerdictOptions` with
    these budgets; everything else at the defaults of ``gearbif classify``).

    Parameters
    ----------
    band : (f_from, f_to) [Hz] of the sweep and the map, or None (from the modes).
    points : sweep grid points.
    transient_periods, max_periods, record_periods : per sweep point (mesh periods):
        transient before the evidence, evidence budget, recorded response.
    rtol : integrator tolerance of sweep, map and examples.
    map_points : map mesh frequencies over the band (0: no map).
    map_torque_factors : map torques as multiples of the case torque.
    map_transient_periods, map_max_periods, map_record_periods : per map point.
    continuation_steps : steps of the primary-resonance branch (0: no continuation).
    max_examples : examples (one per distinct verdict of the sweep).
    """

    band: tuple | None = None
    points: int = 41
    transient_periods: int = 200
    max_periods: int = 4000
    record_periods: int = 50
    rtol: float = 1e-8
    map_points: int = 13
    map_torque_factors: tuple = (0.5, 1.0, 1.5)
    map_transient_periods: int = 200
    map_max_periods: int = 4000
    map_record_periods: int = 50
    continuation_steps: int = 150
    max_examples: int = 6

    @classmethod
    def quick(cls, **changes) -> "RunOptions":
        """A first look: coarser grids, fewer torques, a smaller evidence budget.

        The map has the sweep's frequencies and budgets and its torques are at most
        the case torque, so its chains at the case torque are the sweep's branches,
        computed once (:func:`run_analysis`), and the other torques are scaled
        from them where the response is torque-proportional.
        """
        points = changes.get("points", 17)
        base = cls(points=points, max_periods=2000, map_points=points,
                   map_torque_factors=(0.5, 1.0), map_max_periods=2000, continuation_steps=40,
                   max_examples=4)
        return replace(base, **changes)

    def __post_init__(self):
        for name in ("points", "transient_periods", "max_periods", "record_periods", "map_points",
                     "map_transient_periods", "map_max_periods", "map_record_periods",
                     "continuation_steps", "max_examples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise CaseError(f"options.{name}: must be a non-negative integer, got {v!r}")
        if self.points < 2:
            raise CaseError(f"options.points: need at least 2 points, got {self.points}")
        self.verdict_options()   # the budgets are valid verdict options (CaseError naming them)
        if self.map_points:
            self.verdict_options(map_=True)
        if self.band is not None:
            lo, hi = (float(x) for x in self.band)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise CaseError(f"band: needs 0 < f_from < f_to [Hz], got {self.band!r}")

    def verdict_options(self, map_: bool = False):
        """The VerdictOptions of a sweep point (or, with ``map_``, of a map point)."""
        from .analysis.verdict import VerdictOptions

        pre = "map_" if map_ else ""
        return VerdictOptions(transient_periods=getattr(self, pre + "transient_periods"),
                              max_periods=getattr(self, pre + "max_periods"),
                              record_periods=getattr(self, pre + "record_periods"),
                              rtol=self.rtol)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RunResult:
    """What :func:`run_analysis` produced (paths relative to ``out_dir`` in ``files``)."""

    out_dir: str
    report: str
    files: dict
    summary: dict
    timings: dict
    notes: tuple
    status: str = "ok"


# --------------------------------------------------------------------------- choices
def _nice(x: float, up: bool) -> float:
    """x rounded to two significant digits (up or down)."""
    e = 10.0 ** (math.floor(math.log10(x)) - 1)
    return (math.ceil(x / e - 1e-9) if up else math.floor(x / e + 1e-9)) * e


def default_band(modal) -> tuple[float, float]:
    """Sweep band [Hz] from the modes: f_1 / 1.75 to 1.7 f_6 (module docstring)."""
    f = np.sort(np.asarray(modal.frequencies_hz, dtype=float))
    f = f[f > 0]
    if f.size == 0:
        raise CaseError("band: the case has no elastic modes; give the band explicitly")
    return _nice(f[0] / 1.75, up=False), _nice(1.7 * f[min(5, f.size - 1)], up=True)


PRIORITY = ("chaotic", "quasiperiodic", "periodic", "not_settled", "undetermined")
"""Which verdicts get an example first when there are more than ``max_examples``."""


def representative_points(sweep, limit: int = 6) -> list[dict]:
    """One sweep point per distinct verdict (regime, period, symmetry): the largest RMS.

    Chaotic and quasiperiodic first, then periodic by period, then not settled
    and undetermined. Each entry has the verdict key, where the point is
    (``origin``; ``direction`` and ``index`` of its branch; ``mesh_frequency_hz``,
    ``torque``), its stored ``verdict`` and ``seconds``, and the state it
    started from (``start``: the previous point's final state, or None for the
    static equilibrium), from which the same verdict is computed again when
    the sweep did not keep its recorded response (a point resumed from an
    earlier run).
    """
    from .sweeps.verdicts import verdict_key

    best = {}
    for b in sweep.branches:
        for i, v in enumerate(b.verdicts or ()):
            key = verdict_key(v)
            if b.status[i] != "ok" or key[0] not in PRIORITY or not np.isfinite(b.rms[i]):
                continue
            start = None if b.start[i] == "equilibrium" else (b.final_q[i - 1], b.final_v[i - 1])
            cand = {"key": key, "origin": f"sweep {b.direction} point {i}", "rms": float(b.rms[i]),
                    "direction": b.direction, "index": i, "seconds": float(b.seconds[i]),
                    "mesh_frequency_hz": float(b.mesh_frequency_hz[i]),
                    "torque": float(b.torque[i]), "verdict": v, "start": start}
            if key not in best or cand["rms"] > best[key]["rms"]:
                best[key] = cand
    order = sorted(best, key=lambda k: (PRIORITY.index(k[0]), k[1] or 0, str(k[2])))
    return [best[k] for k in order][:limit]


# --------------------------------------------------------------------------- worker tasks
def _done(fn, *args) -> cf.Future:
    """A finished future of ``fn(*args)`` computed here (its exception kept, as a pool's)."""
    f = cf.Future()
    try:
        f.set_result(fn(*args))
    except Exception as exc:  # noqa: BLE001 - reported as a note by collect_jobs
        f.set_exception(exc)
    return f


# --------------------------------------------------------------------------- the run
def _workers(workers) -> int:
    if workers is None:
        try:
            return len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CaseError(f"--workers: must be an integer >= 1, got {workers!r}")
    return workers


def _prepare_dir(out_dir, case_toml: str, opts: RunOptions) -> Path:
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise CaseError(f"{out}: exists and is not a directory")
    if (out / "run.json").is_file():
        try:
            old = json.loads((out / "run.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = {}
        if old.get("case_toml") != case_toml or old.get("options") != _jsonable(opts.to_dict()):
            raise CaseError(f"{out}: holds a gearbif run of another case or with other options "
                            "(e.g. --quick); use another --out or delete that folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "run.json").exists() \
            and not (out / "sweep.checkpoint.jsonl").exists():
        raise CaseError(f"{out}: directory is not empty and holds no gearbif run; "
                        "use an empty or new directory")
    (out / "examples").mkdir(parents=True, exist_ok=True)
    return out



def run_analysis(case, out_dir, quick: bool = False, workers: int | None = None, *,
                 options: RunOptions | None = None, progress: bool = True, log=None,
                 command_line=None) -> RunResult:
    """Run the whole analysis of ``case`` into ``out_dir`` (module docstring) and write the report.

    Parameters
    ----------
    case : Case, case name or TOML path
    out_dir : path of the output folder (created; a previous run there is resumed)
    quick : use :meth:`RunOptions.quick` (ignored when ``options`` is given)
    workers : processes (default: all cores)
    options : RunOptions, optional
    progress : tqdm bars on the long parts (only when stderr is a terminal)
    log : callable(str) for one-line stage messages (default: silent)
    command_line : recorded in the provenance (default ``sys.argv``)

    Returns
    -------
    RunResult

    Notes
    -----
    With ``workers > 1`` the work runs in spawn/forkserver process pools, so a
    script calling this must guard its entry point with
    ``if __name__ == "__main__":``.
    """
    from .sweeps.server import start_early

    t_start = time.perf_counter()
    n_workers = _workers(workers)
    start_early(n_workers)      # the workers' fork server imports while this process does
    from .io import save_json, save_result
    from .model.casefile import dumps_case, load_case
    from .model.gear_model import build_model
    from .io.branches import branch_document
    from .sweeps import frequency_sweep_spec, run_sweep
    from .sweeps.parallel import SweepRun, WorkerPool
    from .sweeps.verdicts import Keepers, RepresentativeResponses

    say = log or (lambda msg: None)
    case = case if isinstance(case, Case) else load_case(case)
    opts = options or (RunOptions.quick() if quick else RunOptions())
    case_toml = dumps_case(case)
    out = _prepare_dir(out_dir, case_toml, opts)
    cmd = list(sys.argv if command_line is None else command_line)
    timings, notes, files = {}, [], {}
    created = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")

    def stage(name, t0):
        timings[name] = round(time.perf_counter() - t0, 3)

    # 1. modes
    t0 = time.perf_counter()
    model = build_model(case)
    modal = model.modal
    save_json({"format": "gearbif.modes", "case": case.name, "gearbif_version": __version__,
               **modal.to_dict()}, out / "modes.json")
    files["modes"] = "modes.json"
    lo, hi = opts.band if opts.band is not None else default_band(modal)
    stage("modes", t0)
    say(f"modes: {', '.join(f'{g.frequency_hz:.0f}' for g in modal.groups[:6])} Hz; "
        f"band {lo:g}-{hi:g} Hz")

    # 2-5. sweep, map, continuation, examples: one pool of warm workers for all of them
    t0 = time.perf_counter()
    vo = opts.verdict_options()
    say(f"sweep: {opts.points} points up and down, a verdict at each ({vo.transient_periods} "
        f"transient, evidence up to {vo.max_periods}, {vo.record_periods} recorded periods)")
    spec = frequency_sweep_spec(case, lo, hi, opts.points, direction="both", verdict=vo,
                                checkpoint=out / "sweep.checkpoint.jsonl")
    kept = RepresentativeResponses()    # the examples' recorded responses, from the sweep
    grid = map_grid(case, opts, lo, hi, notes)
    shared = map_chains_of_sweep(case, case_toml, model, opts, spec, grid)
    keep = kept if shared is None else Keepers(kept, shared)
    if shared is not None:
        say(f"map: its chains at {case.sun_torque:g} N m are the sweep's branches (the same "
            f"frequencies and budgets): computed once, by the sweep")
    pool = sweep_run = threads = map_job = None
    jobs, drawn, early = {}, {}, {}

    def start_continuation_early(records):
        # a branch is done and its worker free while the other runs: start the continuation
        # from the resonance found so far (taken if the whole sweep's is the same; it queues
        # behind the map points already submitted)
        if early or not continuation_available(opts, []):
            return
        from .sweeps.result import SweepBranch

        try:
            branches = [SweepBranch.from_records(d, records[0][d]) for d in spec.directions]
            plan = continuation_plan(branches, spec.values, model, case, case_toml, opts, lo,
                                     hi, complete=False)
        except Exception:  # noqa: BLE001 - an early start only: the sweep's end starts it then
            return
        if plan is not None:
            early["continuation"] = (plan, pool.executor.submit(continuation_task, *plan[1]))

    def submit(name, fn, *args):
        if pool is not None:
            jobs[name] = pool.executor.submit(fn, *args)
        else:
            jobs[name] = _done(fn, *args)

    def map_stage():
        try:
            given = None if shared is None else \
                shared.given(grid.torque.index(float(case.sun_torque)))
            result = run_map(case, opts, grid, out, None if pool is None else pool.executor,
                              n_workers, progress, cmd, say, given)
        except CaseError:
            raise  # e.g. a map of other settings in DIR/map: the user must choose
        except Exception as exc:  # noqa: BLE001 - the rest of the run still gets its report
            result = None
            notes.append(f"map: failed ({type(exc).__name__}: {exc})")
        return result, round(time.perf_counter() - t0, 3)

    try:
        if n_workers > 1:
            sweep_run = SweepRun([spec], progress, keep)
            pool = WorkerPool(n_workers)
            sweep_run.start(pool)     # the sweep's branches first: the longest chains
            if shared is None:        # the map's points queue behind the branches
                threads = cf.ThreadPoolExecutor(max_workers=1)
                map_job = threads.submit(map_stage)
            sweep = sweep_run.collect(start_continuation_early)[0]
        else:
            sweep = run_sweep(spec, progress, keep=keep)
        save_result(sweep, out / "sweep.npz", command_line=cmd)
        files["sweep"] = "sweep.npz"
        stage("sweep", t0)
        peak = submit_continuation(sweep, model, case, case_toml, opts, lo, hi, notes, say,
                                    submit, jobs, early.get("continuation"))
        map_result, timings["map"] = map_job.result() if map_job is not None else map_stage()
        if map_result is not None:
            files["map"] = "map"
        reps = representative_points(sweep, opts.max_examples)
        where = ", ".join(f"{example_label(r['key'])} at {r['mesh_frequency_hz']:g} Hz" for r in reps)
        say(f"examples: {len(reps)} representative points ({where})")
        for k, r in enumerate(reps):
            response = kept.get(r["direction"], r["index"])
            if response is not None:    # the sweep kept its verdict's recorded response
                jobs[f"example{k}"] = _done(lambda r=r, sim=response: {
                    "verdict": r["verdict"], "seconds": r["seconds"], "simulation": sim,
                    "status": "ok", "computed_again": False})
            else:                       # (a resumed point) its verdict again, same start
                submit(f"example{k}", example_task, case_toml, r["mesh_frequency_hz"],
                       r["torque"], r["start"], vo.to_dict())
        def draw_ahead(entries):
            # the report's example figures, on the workers while the continuation runs
            if pool is not None and entries:
                try:
                    drawn.update(draw_examples_ahead(entries, case_toml, out, pool.executor))
                except Exception as exc:  # noqa: BLE001 - the report then draws them itself
                    notes.append(f"report: the examples' figures were not started early "
                                 f"({type(exc).__name__}: {exc}); drawn with the report")

        examples, branch = collect_jobs(jobs, reps, case, out, cmd, notes, files, progress,
                                         draw_ahead)
    except BaseException:
        if pool is not None:
            pool.terminate()
        raise
    finally:
        if sweep_run is not None:
            sweep_run.close()
        if threads is not None:
            threads.shutdown(wait=True)
    if branch is not None:
        br, copts = branch
        save_json(branch_document(br, case, copts, cmd), out / "branch.json")
        files["branch"] = "branch.json"
    stage("computation", t0)

    # 6. manifest and report (examples' figures and contact section drawn on workers meanwhile)
    try:
        t0 = time.perf_counter()
        summary = run_summary(case, modal, sweep, lo, hi, peak, map_result, branch, examples)
        manifest = {"format": RUN_FORMAT, "format_version": 1, "gearbif_version": __version__,
                    "created": created, "command_line": cmd, "case": case.name,
                    "case_toml": case_toml, "quick": bool(quick and options is None),
                    "workers": n_workers, "options": opts.to_dict(), "files": files,
                    "timings": timings, "notes": notes, "summary": summary,
                    "report": "report.html"}
        save_json(_jsonable(manifest), out / "run.json")
        say("report: building")
        from .plotting.report import build_report, publish   # (matplotlib: not before the pool)

        # from the saved files (the provenance lists them); every figure also as PNG + NPZ
        rep = build_report([out], out / "report.html", title=f"gearbif analysis of {case.name}",
                           figure_dir=out / "figures",
                           executor=None if pool is None else pool.executor, drawn=drawn)
    except BaseException:
        if pool is not None:
            pool.terminate()
        raise
    if pool is not None:
        pool.close()
    files["report"] = "report.html"
    files["figures"] = sorted(Path(p).relative_to(out).as_posix() for p in rep.figure_files)
    stage("report", t0)
    timings["total"] = round(time.perf_counter() - t_start, 3)
    manifest["timings"] = timings
    save_json(_jsonable(manifest), out / "run.json")
    publish(*(p for p in out.rglob("*") if p.is_file()))
    return RunResult(str(out), rep.path, files, summary, timings, tuple(notes))


def _jsonable(value):
    from .sweeps.fields import jsonable   # (the report's JSON hygiene; no matplotlib)

    return jsonable(value)
