"""Stability maps over speed x torque: chains of points on an executor, safe resume.

For every torque T_j the map runs two frequency sweeps ("chains"): *up* over
f_0 < f_1 < ... and *down* in the reverse order. Each point is the regime
verdict (:func:`gearbif.analysis.verdict.classify_operating_point`) from the
final state of the previous point of its chain (the first from the static
equilibrium), so the two sweeps follow coexisting branches and reveal
hysteresis (:meth:`MapResult.coexisting_attractors`); different chains are
independent and run in parallel.

Scheduling is one short loop: the next point of every chain is submitted to a
``concurrent.futures`` executor; whenever one finishes
(``wait(..., return_when=FIRST_COMPLETED)``) the main process writes it to the
store and submits the next point of that chain. The executor is a spawn
``ProcessPoolExecutor`` (``workers`` as in :mod:`gearbif.sweeps.workers`: default
one per available core, at most one per chain, 1 in this process; its workers exit when
the main process dies, see :mod:`gearbif.sweeps.worker_guard`), the executor of a Dask
``distributed.Client`` (``client.get_executor()``), or any executor you pass.

Where the response is torque-proportional (:mod:`gearbif.maps.scaled`), only
the sweeps at the largest torque are computed and the others are scaled from
them, each scaled point checked (its sweep is computed from the first point
where the law fails); scaled points carry ``scaled_from_torque``.

On resume the finished points are loaded from the store -- never recomputed --
and each chain restarts after its last finished point from the stored final
state (exact: JSON floats round-trip), so an interrupted and resumed map equals
an uninterrupted one in every field except the timings under ``"cost"``.

Points computed elsewhere with the same inputs -- the chain at the sweep's
torque that ``gearbif run`` computes as its frequency sweep -- can be *given*
(``compute_map(..., given=...)``, :mod:`gearbif.maps.from_sweep`): a given point
is stored in place of computing it when its start state is exactly the one the
chain would start it from, so the map is the same as without it.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from ..model.case import Case, CaseError
from ..sweeps.worker_guard import guarded_initializer
from ..sweeps.workers import check_workers, process_count
from .grid import MapGrid
from .point import MapOptions, _model, compute_point
from .store import DIRECTIONS, MapStore, StoreError, load_points, new_manifest, read_manifest

MAP_FORMAT = "gearbif-map"


@dataclass(frozen=True)
class MapResult:
    """A computed (or loaded) stability map.

    Attributes
    ----------
    grid : MapGrid
    points : list of dict
        Point records sorted by (torque index, direction, frequency index);
        see docs/MAP_STORE.md for the fields.
    status : str
        ``"ok"`` when every point simulated successfully, otherwise
        ``"failed points: k of n"``.
    counters : dict
        ``points``, ``loaded``, ``computed``, ``given`` (stored from
        ``given``), ``failed``, ``workers``, ``executor``, ``seconds`` (wall),
        ``point_seconds`` (sum over the computed points), ``points_per_second``.
    out_dir : str
    case_name : str
    options : MapOptions
    """

    grid: MapGrid
    points: list
    status: str
    counters: dict = field(default_factory=dict)
    out_dir: str = ""
    case_name: str = ""
    options: MapOptions = field(default_factory=MapOptions)

    @property
    def success(self) -> bool:
        return self.status == "ok"

    def point(self, torque_index: int, direction: str, frequency_index: int) -> dict:
        for p in self.points:
            if (p["torque_index"], p["direction"], p["frequency_index"]) == (
                    torque_index, direction, frequency_index):
                return p
        raise KeyError((torque_index, direction, frequency_index))

    def coexisting_attractors(self) -> list[dict]:
        """Points where the up and down sweeps disagree, each attractor with its own evidence.

        See :func:`gearbif.sweeps.verdicts.coexisting_attractors` (RMS of the sun
        rotation, 5 % tolerance).
        """
        from ..sweeps.verdicts import coexisting_attractors

        return coexisting_attractors(self.points)

    def to_dict(self) -> dict:
        """JSON-serialisable map; ``"points"`` holds every record without its final state."""
        return {"format": MAP_FORMAT, "out": self.out_dir, "case": self.case_name,
                "grid": self.grid.to_dict(), "options": self.options.to_dict(),
                "status": self.status, "counters": dict(self.counters),
                "coexisting_attractors": self.coexisting_attractors(),
                "points": [{k: v for k, v in p.items() if k != "final_state"} for p in self.points]}


# --------------------------------------------------------------------------- chains
def chain_order(n_frequencies: int, direction: str) -> list[int]:
    """Frequency indices of a chain in sweep order."""
    up = list(range(n_frequencies))
    return up if direction == "up" else up[::-1]


def _resume_positions(done: dict, grid: MapGrid, out_dir) -> dict:
    """Per chain (ti, direction): number of finished points (they must form a prefix)."""
    nt, nf = grid.shape
    pos = {}
    for ti in range(nt):
        for d in DIRECTIONS:
            order = chain_order(nf, d)
            k = 0
            while k < nf and (ti, d, order[k]) in done:
                k += 1
            later = [fi for fi in order[k:] if (ti, d, fi) in done]
            if later:
                raise StoreError(f"store '{out_dir}': sweep t{ti:04d}_{d} misses frequency "
                                 f"index {order[k]} but has later points (e.g. f{later[0]:04d}); "
                                 f"delete the later points of that sweep to recompute them")
            pos[(ti, d)] = k
    return pos


def _check_loaded(done: dict, grid: MapGrid, out_dir) -> None:
    """Loaded points lie on the grid, at its values, at their place in their sweep."""
    nt, nf = grid.shape
    for (ti, d, fi), rec in done.items():
        name = f"t{ti:04d}_{d}_f{fi:04d}"
        if ti >= nt or fi >= nf:
            raise StoreError(f"store '{out_dir}': point {name} lies outside the grid")
        if (rec.get("mesh_frequency_hz") != grid.mesh_frequency_hz[fi]
                or rec.get("torque") != grid.torque[ti]):
            raise StoreError(f"store '{out_dir}': point {name} was computed at "
                             f"other values than the grid's")
        position = fi if d == "up" else nf - 1 - fi   # its index in chain_order(nf, d)
        if rec.get("chain_position") != position:
            raise StoreError(f"store '{out_dir}': point file {name}.json is damaged: field "
                             f"'chain_position' must be {position} (its place in the {d} sweep), "
                             f"got {rec.get('chain_position')!r}; delete it (and the later points "
                             f"of its sweep) to recompute that point")


def validate_request(model, grid: MapGrid) -> None:
    """Refuse (CaseError) a grid the model cannot compute, before any store is written.

    Every mesh frequency and torque goes through the checks of the simulation
    (:meth:`GearModel.args`, e.g. a torque outside a stiffness table) and the
    static equilibrium at every torque (where each sweep starts) must exist.
    """
    for f in grid.mesh_frequency_hz:
        model.par(f, grid.torque[0])
    for t in grid.torque:
        model.args(grid.mesh_frequency_hz[0], t)
        model.equilibrium_state(t)


def _record(point: dict, grid: MapGrid, ti: int, d: str, fi: int, k: int, run_id: str) -> dict:
    rec = {"torque_index": ti, "direction": d, "frequency_index": fi, "chain_position": k,
           "sun_speed_rpm": None if grid.sun_speed_rpm is None else grid.sun_speed_rpm[fi]}
    rec.update(point)
    rec["cost"] = {**point.get("cost", {}), "run_id": run_id}
    return rec


# --------------------------------------------------------------------------- executors
def _open_executor(workers, scheduler, n_chains: int):
    """(executor, description, shutdown(wait) function, number of workers) for a run."""
    if scheduler is None:
        # workers = 1 (0, the older spelling, too): in this process, one thread of it
        n = 1 if workers == 0 else process_count(workers, n_chains, "--workers")
        if n == 1:
            ex = cf.ThreadPoolExecutor(max_workers=1)
            return ex, "in-process", lambda wait: ex.shutdown(wait=True, cancel_futures=True), 0
        ex = cf.ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                    initializer=guarded_initializer, initargs=(os.getpid(),))
        return (ex, f"process pool ({n} workers)",
                lambda wait: ex.shutdown(wait=wait, cancel_futures=True), n)
    if isinstance(scheduler, cf.Executor):  # the caller's: left running
        return scheduler, f"given {type(scheduler).__name__}", lambda wait: None, None
    if hasattr(scheduler, "get_executor"):  # a distributed.Client: left open
        ex = scheduler.get_executor(pure=False)
        return (ex, f"dask client {_dask_address(scheduler)}",
                lambda wait: ex.shutdown(wait=False), _dask_workers(scheduler))
    raise CaseError(f"scheduler: expected an address, a distributed.Client or an executor, "
                    f"got {type(scheduler).__name__}")


def connect_scheduler(address: str):
    """A ``distributed.Client`` for a scheduler address (one-line CaseError if impossible)."""
    try:
        from distributed import Client
    except ImportError:
        raise CaseError("--scheduler: dask.distributed is not installed "
                        "(pip install 'gearbif[dask]')") from None
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise CaseError(f"--scheduler: cannot connect to {address!r} ({exc})") from None


def _dask_address(client) -> str:
    try:
        return str(client.scheduler.address)
    except Exception:  # noqa: BLE001 - informational only
        return ""


def _dask_workers(client):
    try:
        return len(client.scheduler_info().get("workers", {}))
    except Exception:  # noqa: BLE001 - informational only
        return None


def _progress_bar(total: int, initial: int, progress: bool):
    from tqdm import tqdm

    enabled = bool(progress) and sys.stderr.isatty()
    return tqdm(total=total, initial=initial, unit="pt", desc="map", disable=not enabled,
                file=sys.stderr, smoothing=0.1)


# --------------------------------------------------------------------------- the map
def _as_case(case) -> Case:
    if isinstance(case, Case):
        return case
    from ..model.casefile import load_case

    return load_case(case)


def compute_map(case, grid: MapGrid, options: MapOptions | None = None, out_dir=None, *,
                resume: bool = False, workers: int | None = None, scheduler=None,
                progress: bool = True, command_line=None, given=None) -> MapResult:
    """Compute (or continue) a stability map into the store ``out_dir``.

    Parameters
    ----------
    case : Case or str
        The gear case (a built-in name or a TOML path is loaded).
    grid : MapGrid
        Mesh frequencies x torques.
    options : MapOptions, optional
        Per-point simulation and analysis settings.
    out_dir : path
        Store directory (created; see :class:`gearbif.maps.store.MapStore`).
    resume : bool
        Continue the map already in ``out_dir`` (identical case, grid and
        options required); finished points are loaded, not recomputed.
    workers : int, optional
        Processes computing at once (:mod:`gearbif.sweeps.workers`): default
        the available cores, at most one per chain (torque and direction); 1
        computes in this process (0 is accepted as 1).
    scheduler : str, distributed.Client or concurrent.futures.Executor, optional
        A Dask scheduler address or client (``client.get_executor()``), or an
        executor to use as is; ``workers`` is then ignored.
    progress : bool
        tqdm bar with the time left (only when stderr is a terminal).
    command_line : list of str, optional
        Recorded in a new manifest (default ``sys.argv``).
    given : dict, optional
        Points computed elsewhere with the same inputs, ``(torque index,
        direction, frequency index) -> (start state, point)`` as
        :meth:`gearbif.maps.from_sweep.SweepMapPoints.given` builds them from a
        sweep's verdicts. A given point is stored instead of computed when its
        chain reaches it and its start state (None: the static equilibrium, else
        ``{"q": [...], "v": [...]}``) is, bit for bit, the final state of the
        chain's previous point (:func:`gearbif.maps.from_sweep.same_start`); the
        chain then goes on from it. Any other given point is ignored.

    Returns
    -------
    MapResult
    """
    from ..model.casefile import dumps_case

    if out_dir is None:
        raise CaseError("map: an output directory (--out DIR) is required")
    if not isinstance(grid, MapGrid):
        raise CaseError(f"grid: expected a MapGrid, got {type(grid).__name__}")
    if workers != 0:   # 0: the older spelling of 1 (in this process)
        check_workers(workers, "--workers")
    case = _as_case(case)
    opts = options or MapOptions()
    if not isinstance(opts, MapOptions):
        raise CaseError(f"options: expected MapOptions, got {type(opts).__name__}")
    case_toml = dumps_case(case)
    wall = time.perf_counter()
    validate_request(_model(case_toml), grid)  # before anything is written
    manifest = new_manifest(case_toml, grid.to_dict(), opts.to_dict(), command_line)
    own_client = None
    if isinstance(scheduler, str):  # connect first: a bad address must not create a store
        own_client = scheduler = connect_scheduler(scheduler)
    try:
        done, loaded, computed, n_given, point_seconds, executor_name, n_workers, scaling = _run(
            case_toml, grid, opts, out_dir, manifest, resume, workers, scheduler, progress,
            dict(given or {}))
    finally:
        if own_client is not None:
            own_client.close()
    seconds = time.perf_counter() - wall
    return _result(done, grid, opts, case.name, str(out_dir), {
        "loaded": loaded, "computed": computed, "given": n_given, "workers": n_workers,
        "executor": executor_name, "seconds": seconds, "point_seconds": point_seconds,
        "torque_scaling": scaling,
        "points_per_second": computed / seconds if computed and seconds > 0 else None})


def _run(case_toml, grid, opts, out_dir, manifest, resume, workers, scheduler, progress, given):
    """The scheduling loop (see the module docstring); returns the points and counters."""
    from .from_sweep import same_start
    from .scaled import scaling_plan, scaled_record

    model = _model(case_toml)
    plan, scaling_reasons = scaling_plan(model, grid, opts.torque_scaling)
    with MapStore.open(out_dir, manifest, resume=resume) as store:
        done = store.load_points(model.n, model.mesh_names)
        _check_loaded(done, grid, out_dir)
        positions = _resume_positions(done, grid, out_dir)
        loaded = len(done)
        nt, nf = grid.shape
        run_id = uuid.uuid4().hex
        # chains of other torques are scaled from the reference torque's until the law fails
        scaled_chains = set()
        if plan is not None:
            for (ti, d) in positions:
                chain_recs = [done[(ti, d, fi)] for fi in chain_order(nf, d)[:positions[(ti, d)]]]
                if ti != plan.reference_index and all(r.get("scaled_from_torque") is not None
                                                      for r in chain_recs):
                    scaled_chains.add((ti, d))
        todo = {c: p for c, p in positions.items() if p < nf}
        computed = 0
        n_given = 0
        n_scaled = 0
        point_seconds = 0.0
        executor_name, n_workers = "none (nothing to compute)", 0
        pending: dict = {}
        ex = None

        def store_record(rec, ti, d, fi, k):
            store.write_point(rec)
            done[(ti, d, fi)] = rec
            positions[(ti, d)] = k + 1

        def submit(chain):
            """Compute the chain's next point; a given point with the chain's start is stored."""
            nonlocal n_given
            ti, d = chain
            while positions[chain] < nf:
                k = positions[chain]
                fi = chain_order(nf, d)[k]
                prev = None
                if k > 0:
                    prev = done[(ti, d, chain_order(nf, d)[k - 1])].get("final_state")
                hit = given.get((ti, d, fi))
                if hit is not None and same_start(hit[0], prev):
                    store_record(_record(hit[1], grid, ti, d, fi, k, run_id), ti, d, fi, k)
                    n_given += 1
                    bar.update(1)
                    continue
                fut = ex.submit(compute_point, case_toml, grid.mesh_frequency_hz[fi],
                                grid.torque[ti], prev, opts)
                pending[fut] = (chain, k, fi)
                return

        def advance_scaled(bar):
            """Scale every point whose reference is done; switch failing chains to computing."""
            nonlocal n_scaled
            for chain in sorted(scaled_chains):
                ti, d = chain
                while positions[chain] < nf:
                    k = positions[chain]
                    fi = chain_order(nf, d)[k]
                    ref = done.get((plan.reference_index, d, fi))
                    if ref is None:
                        break
                    rec = scaled_record(ref, grid.torque[ti], plan)
                    if rec is None:
                        scaled_chains.discard(chain)
                        submit(chain)
                        break
                    store_record(_record(rec, grid, ti, d, fi, k, run_id), ti, d, fi, k)
                    n_scaled += 1
                    bar.update(1)

        if todo:
            ex, executor_name, close, n_workers = _open_executor(workers, scheduler, len(todo))
            bar = _progress_bar(grid.size, loaded, progress)
            try:
                for chain in sorted(todo):
                    if chain not in scaled_chains:
                        submit(chain)
                advance_scaled(bar)
                while pending:
                    finished, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
                    for fut in sorted(finished, key=lambda f: pending[f][:2]):
                        (ti, d), k, fi = pending.pop(fut)
                        rec = _record(fut.result(), grid, ti, d, fi, k, run_id)
                        store_record(rec, ti, d, fi, k)
                        computed += 1
                        point_seconds += float(rec["cost"].get("seconds", 0.0))
                        bar.update(1)
                        if (ti, d) not in scaled_chains:
                            submit((ti, d))
                    if plan is not None:
                        advance_scaled(bar)
            except BaseException:
                for fut in pending:
                    fut.cancel()
                bar.close()
                close(False)
                raise
            bar.close()
            close(True)
    scaling = ({"reference_torque": plan.reference_torque, "scaled_points": n_scaled}
               if plan is not None else {"reference_torque": None, "reasons": scaling_reasons})
    return done, loaded, computed, n_given, point_seconds, executor_name, n_workers, scaling


def _result(done: dict, grid: MapGrid, opts: MapOptions, case_name: str, out_dir: str,
            counters: dict) -> MapResult:
    points = [done[k] for k in sorted(done, key=lambda k: (k[0], DIRECTIONS.index(k[1]), k[2]))]
    failed = sum(1 for p in points if p.get("status") != "ok")
    status = "ok" if not failed else f"failed points: {failed} of {len(points)}"
    if len(points) < grid.size:
        status = f"incomplete: {len(points)} of {grid.size} points" + (
            "" if not failed else f", {failed} failed")
    return MapResult(grid=grid, points=points, status=status,
                     counters={"points": len(points), "failed": failed, **counters},
                     out_dir=out_dir, case_name=case_name, options=opts)


def read_map(out_dir) -> MapResult:
    """The map stored in ``out_dir`` as it is (finished or not), without computing anything."""
    from ..model.casefile import loads_case

    manifest = read_manifest(out_dir)
    grid = MapGrid.from_dict(manifest["grid"])
    opts = MapOptions.from_dict(manifest["options"])
    case_toml = manifest["case_toml"]
    case = loads_case(case_toml, f"{Path(out_dir) / 'manifest.json'}")
    try:
        model = _model(case_toml)
        n_free, mesh_names = model.n, model.mesh_names
    except CaseError:  # a stored case this gearbif cannot build: check what does not need it
        n_free = mesh_names = None
    done = load_points(out_dir, n_free, mesh_names)
    _check_loaded(done, grid, out_dir)
    return _result(done, grid, opts, case.name, str(out_dir),
                   {"loaded": len(done), "computed": 0, "workers": 0, "executor": "none",
                    "seconds": 0.0, "point_seconds": 0.0, "points_per_second": None})
