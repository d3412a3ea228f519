"""Independent sweep branches in parallel processes.

:func:`parallel_sweeps` splits every :class:`SweepSpec` into its branches (an
up and a down branch for ``direction="both"``) and runs the branches in a
``concurrent.futures.ProcessPoolExecutor``. A branch is sequential by nature
(each point continues from the previous one), so the parallelism is over
branches: several torques, up and down, several cases. Workers send every
finished point to the parent through a queue; the parent alone updates the
progress bar and writes the checkpoints, and assembles results that are
bit-identical to :func:`run_sweep` in one process.

Start method: ``forkserver`` where available (else ``spawn``); never ``fork``
of a parent that may hold threads. The forkserver preloads
:mod:`gearbif.sweeps._warmup`, which imports gearbif and runs a tiny
simulation once in the server (loading the numba kernels from their cache, or
compiling them if the cache is cold or stale), so every worker forked from it
starts warm, and later pools of the same session reuse the server. With
``spawn`` each worker warms up in its initializer. The fork server and the
workers exit when the main process dies (:mod:`gearbif.sweeps.worker_guard`;
the server preloads :mod:`gearbif.sweeps._forkserver_guard` first).

A :class:`WorkerPool` is such a pool kept for more than sweeps: a
:class:`SweepRun` submits the branches of its sweeps to it and collects their
points while the caller gives the same workers other tasks (``gearbif run``
computes its map there while the sweep runs, then the continuation).

As with any spawn/forkserver pool, a script that calls :func:`parallel_sweeps`
must guard its entry point with ``if __name__ == "__main__":`` (the workers
import the main module).
"""

from __future__ import annotations

import os
import queue as queue_mod
import time
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait

from ..model.case import CaseError
from .sweep import SweepSpec, assemble, open_checkpoint, progress_bar, run_branch, run_sweep
from .server import GUARD_MODULE, WARMUP_MODULE, context  # noqa: F401  (re-exported)
from .worker_guard import guarded_initializer
from .workers import check_workers, process_count

_QUEUE = None  # set in each worker by _init_worker


def warm_up() -> None:
    """Compile the simulation kernels in this process (a tiny run of a built-in case).

    On a cold start the compile helper is started first, so that it has set up
    numba by the time the run hands it the integrator
    (:func:`gearbif.kernels.compile_ahead.warm_up`).
    """
    from ..integrate.result import SimulationOptions
    from ..integrate.simulate import simulate
    from ..kernels import compile_ahead, rk

    try:
        compile_ahead.warm_up(rk.integrate)
        simulate("masoumi2015-rotational", 2000.0,
                 options=SimulationOptions(transient_periods=1, periods=1, samples_per_period=2))
    except Exception:  # pragma: no cover - warming is an optimisation only
        pass


def _context(name: str | None):
    try:
        return context(name)
    except ValueError as exc:
        raise CaseError(str(exc)) from None


def _init_worker(q, warm: bool) -> None:
    global _QUEUE
    _QUEUE = q
    if warm:  # spawn: each worker compiles for itself
        warm_up()


def _run_task(task: int, spec: SweepSpec, direction: str, done: list[dict],
              keep=None) -> tuple:
    """One branch in a worker: (number of records, the keeper ``keep`` it filled, or None).

    ``keep`` is an empty keeper (``parent_keeper.empty()``) or None.
    """
    def on_point(rec):
        _QUEUE.put((task, rec))

    records = run_branch(spec, direction, done, on_point, keep=keep)
    return len(records), keep


def _terminate(pool) -> None:
    """Stop the pool's worker processes now (on error or interrupt)."""
    procs = getattr(pool, "_processes", None) or {}
    for p in list(procs.values()):
        try:
            p.terminate()
        except Exception:  # pragma: no cover
            pass
    pool.shutdown(wait=False, cancel_futures=True)


class WorkerPool:
    """Worker processes that run sweep branches (streaming their points back) and any other task.

    ``executor`` is a ``ProcessPoolExecutor`` of ``workers`` processes started as
    described in the module docstring (forkserver with warm kernels, workers
    that die with this process); besides the branches of a :class:`SweepRun`
    it accepts any picklable task, e.g. map points (``compute_map(...,
    scheduler=pool.executor)``) or a continuation, so that one set of warm
    workers serves a whole job. One :class:`SweepRun` at a time per pool.
    """

    def __init__(self, workers: int, mp_context: str | None = None):
        ctx = _context(mp_context)
        self.queue = ctx.Queue()
        warm = ctx.get_start_method() != "forkserver"
        self.workers = int(workers)
        self.executor = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                            initializer=guarded_initializer,
                                            initargs=(os.getpid(), _init_worker,
                                                      (self.queue, warm)))
        self.sweeping = False

    def close(self) -> None:
        """Wait for the submitted tasks, then stop the workers."""
        self.executor.shutdown(wait=True)

    def terminate(self) -> None:
        """Stop the workers now (on error or interrupt)."""
        _terminate(self.executor)


class SweepRun:
    """The branches of several sweeps on a :class:`WorkerPool`: :meth:`start`, then :meth:`collect`.

    Creating it opens the checkpoints (the finished points are resumed, never
    recomputed); :meth:`start` submits every unfinished branch to the pool;
    :meth:`collect` receives the points as the workers finish them (the parent
    alone writes the checkpoints and the progress bar), waits for the branches
    and assembles the results, bit-identical to :func:`run_sweep`. Between the
    two the caller may submit other tasks to the same pool. With ``keep`` (a keeper,
    e.g. :class:`~gearbif.sweeps.verdicts.RepresentativeResponses`) every branch fills
    an empty copy of it in its worker (the recorded responses of its representative
    verdict points, say), merged into ``keep`` by :meth:`collect`.
    """

    def __init__(self, specs: list[SweepSpec], progress: bool = True, keep=None):
        self.specs = list(specs)
        self.progress = progress
        self.keep = keep
        self.wall = time.perf_counter()
        self.tasks = [(i, d) for i, s in enumerate(self.specs) for d in s.directions]
        self.ckpts, done = [], []
        try:
            for s in self.specs:
                c, d = open_checkpoint(s)
                self.ckpts.append(c)
                done.append(d)
        except BaseException:
            self.close()
            raise
        self.records = {t: list(done[i][d]) for t, (i, d) in enumerate(self.tasks)}
        self.resumed = [sum(len(v) for v in d.values()) for d in done]
        self.remaining = {t: len(self.specs[i].values) - len(self.records[t])
                          for t, (i, _) in enumerate(self.tasks)}
        self.pending = {t for t, n in self.remaining.items() if n > 0}
        self.futures: dict = {}
        self.pool: WorkerPool | None = None

    def start(self, pool: WorkerPool) -> None:
        """Submit every unfinished branch to ``pool`` (nothing if the sweeps are finished)."""
        if not self.pending:
            return
        if pool.sweeping:
            raise RuntimeError("this pool is already running a SweepRun")
        pool.sweeping = True
        self.pool = pool
        for t in sorted(self.pending):
            keep = None if self.keep is None else self.keep.empty()
            i, d = self.tasks[t]
            self.futures[pool.executor.submit(_run_task, t, self.specs[i], d,
                                              list(self.records[t]), keep)] = t

    def collect(self, on_branch_done=None) -> list:
        """Receive the points until every branch is finished; the SweepResults, in order.

        ``on_branch_done(records)``, if given, is called in this process each time a
        branch has all its points while others are still running, with
        ``records[i][direction]`` the point records of spec i received so far (copies,
        each branch's in computation order): e.g. to start work on the free worker.
        """
        try:
            if self.futures:
                self._receive(on_branch_done)
        finally:
            self.close()
        elapsed = time.perf_counter() - self.wall
        out = []
        for i, s in enumerate(self.specs):
            recs = {d: self.records[t] for t, (j, d) in enumerate(self.tasks) if j == i}
            out.append(assemble(s, recs, resumed=self.resumed[i], wall_seconds=elapsed))
        return out

    def _receive(self, on_branch_done=None) -> None:
        q, futures = self.pool.queue, self.futures
        total = sum(len(s.values) * len(s.directions) for s in self.specs)
        branch_left = dict(self.remaining)
        with progress_bar(total, sum(self.resumed), self.progress, "sweeps") as bar:
            left = sum(self.remaining.values())
            while left > 0:
                try:
                    t, rec = q.get(timeout=0.5)
                except queue_mod.Empty:
                    done, _ = wait(futures, timeout=0, return_when=FIRST_EXCEPTION)
                    for fut in done:
                        if fut.exception() is not None:
                            raise fut.exception()
                    continue
                self.records[t].append(rec)
                ckpt = self.ckpts[self.tasks[t][0]]
                if ckpt is not None:
                    ckpt.append(rec)
                left -= 1
                bar.update(1)
                branch_left[t] -= 1
                if on_branch_done is not None and branch_left[t] == 0 and left > 0:
                    on_branch_done(self._records_so_far())
        for fut in futures:
            _, kept = fut.result()
            if kept is not None:
                self.keep.update(kept)
        self.pool.sweeping = False

    def _records_so_far(self) -> list[dict]:
        """``[{direction: records}]`` per spec, copies of what has been received."""
        out = [{d: [] for d in s.directions} for s in self.specs]
        for t, (i, d) in enumerate(self.tasks):
            out[i][d] = list(self.records[t])
        return out

    def close(self) -> None:
        """Close the checkpoint files (collect does it)."""
        for c in self.ckpts:
            if c is not None:
                c.close()
        self.ckpts = [None] * len(self.ckpts)


def parallel_sweeps(specs: list[SweepSpec], workers: int | None = None, progress: bool = True,
                    mp_context: str | None = None, keep=None) -> list:
    """Run the branches of several sweeps in parallel processes.

    Parameters
    ----------
    specs : list of SweepSpec
        From :func:`frequency_sweep_spec` / :func:`torque_sweep_spec`. Specs
        with checkpoints must use distinct files.
    workers : int, optional
        Processes computing at once (:mod:`gearbif.sweeps.workers`): default
        the available cores, at most one per branch; 1 runs everything in this
        process.
    progress : bool
        One tqdm bar over all points (only when stderr is a terminal).
    mp_context : {"forkserver", "spawn"}, optional
        Process start method (default forkserver, else spawn).
    keep : a keeper, optional
        E.g. RepresentativeResponses: filled with the recorded responses of the
        representative verdict points (see :class:`SweepRun`).

    Returns
    -------
    list of SweepResult, in the order of ``specs``.
    """
    specs = list(specs)
    if not all(isinstance(s, SweepSpec) for s in specs):
        raise CaseError("specs: expected a list of SweepSpec (see frequency_sweep_spec)")
    paths = [os.path.abspath(s.checkpoint) for s in specs if s.checkpoint is not None]
    if len(paths) != len(set(paths)):
        raise CaseError("checkpoint: two sweeps share one checkpoint file")
    check_workers(workers)
    tasks = [(i, d) for i, s in enumerate(specs) for d in s.directions]
    n_workers = process_count(workers, len(tasks))
    if n_workers == 1:
        return [run_sweep(s, progress, keep=keep) for s in specs]
    run = SweepRun(specs, progress, keep)
    if not run.pending:
        return run.collect()
    pool = WorkerPool(min(n_workers, len(run.pending)), mp_context)
    try:
        run.start(pool)
        results = run.collect()
    except BaseException:
        run.close()
        pool.terminate()
        raise
    pool.close()
    return results
