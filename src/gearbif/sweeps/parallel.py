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

As with any spawn/forkserver pool, a script that calls :func:`parallel_sweeps`
must guard its entry point with ``if __name__ == "__main__":`` (the workers
import the main module).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import time
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait

from ..model.case import CaseError
from .sweep import SweepSpec, assemble, open_checkpoint, progress_bar, run_branch, run_sweep
from .worker_guard import guarded_initializer
from .workers import check_workers, process_count

WARMUP_MODULE = "gearbif.sweeps._warmup"
GUARD_MODULE = "gearbif.sweeps._forkserver_guard"
_QUEUE = None  # set in each worker by _init_worker


def warm_up() -> None:
    """Compile the simulation kernels in this process (a tiny run of a built-in case)."""
    from ..integrate.result import SimulationOptions
    from ..integrate.simulate import simulate

    try:
        simulate("masoumi2015-rotational", 2000.0,
                 options=SimulationOptions(transient_periods=1, periods=1, samples_per_period=2))
    except Exception:  # pragma: no cover - warming is an optimisation only
        pass


def _context(name: str | None):
    methods = mp.get_all_start_methods()
    if name is None:
        name = "forkserver" if "forkserver" in methods else "spawn"
    if name not in methods:
        raise CaseError(f"mp_context: start method '{name}' not available here ({', '.join(methods)})")
    ctx = mp.get_context(name)
    if name == "forkserver":
        ctx.set_forkserver_preload([GUARD_MODULE, "__main__", WARMUP_MODULE])
    return ctx


def _init_worker(q, warm: bool) -> None:
    global _QUEUE
    _QUEUE = q
    if warm:  # spawn: each worker compiles for itself
        warm_up()


def _run_task(task: int, spec: SweepSpec, direction: str, done: list[dict]) -> int:
    def on_point(rec):
        _QUEUE.put((task, rec))

    records = run_branch(spec, direction, done, on_point)
    return len(records)


def _terminate(pool) -> None:
    """Stop the pool's worker processes now (on error or interrupt)."""
    procs = getattr(pool, "_processes", None) or {}
    for p in list(procs.values()):
        try:
            p.terminate()
        except Exception:  # pragma: no cover
            pass
    pool.shutdown(wait=False, cancel_futures=True)


def parallel_sweeps(specs: list[SweepSpec], workers: int | None = None, progress: bool = True,
                    mp_context: str | None = None) -> list:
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
    wall = time.perf_counter()
    tasks = [(i, d) for i, s in enumerate(specs) for d in s.directions]
    n_workers = process_count(workers, len(tasks))
    if n_workers == 1:
        return [run_sweep(s, progress) for s in specs]

    ckpts, done = [], []
    try:
        for s in specs:
            c, d = open_checkpoint(s)
            ckpts.append(c)
            done.append(d)
        records = {t: list(done[i][d]) for t, (i, d) in enumerate(tasks)}
        resumed = [sum(len(v) for v in d.values()) for d in done]
        remaining = {t: len(specs[i].values) - len(records[t]) for t, (i, _) in enumerate(tasks)}
        total = sum(len(s.values) * len(s.directions) for s in specs)
        _pool_loop(specs, tasks, records, remaining, ckpts, n_workers, mp_context, progress,
                   total, sum(resumed))
    finally:
        for c in ckpts:
            if c is not None:
                c.close()
    elapsed = time.perf_counter() - wall
    out = []
    for i, s in enumerate(specs):
        recs = {d: records[t] for t, (j, d) in enumerate(tasks) if j == i}
        out.append(assemble(s, recs, resumed=resumed[i], wall_seconds=elapsed))
    return out


def _pool_loop(specs, tasks, records, remaining, ckpts, n_workers, mp_context, progress,
               total, initial) -> None:
    pending = {t for t, n in remaining.items() if n > 0}
    if not pending:
        return
    ctx = _context(mp_context)
    q = ctx.Queue()
    warm = ctx.get_start_method() != "forkserver"
    pool = ProcessPoolExecutor(max_workers=min(n_workers, len(pending)), mp_context=ctx,
                               initializer=guarded_initializer,
                               initargs=(os.getpid(), _init_worker, (q, warm)))
    try:
        futures = {pool.submit(_run_task, t, specs[tasks[t][0]], tasks[t][1], list(records[t])): t
                   for t in sorted(pending)}
        with progress_bar(total, initial, progress, "sweeps") as bar:
            left = sum(remaining.values())
            while left > 0:
                try:
                    t, rec = q.get(timeout=0.5)
                except queue_mod.Empty:
                    done, _ = wait(futures, timeout=0, return_when=FIRST_EXCEPTION)
                    for fut in done:
                        if fut.exception() is not None:
                            raise fut.exception()
                    continue
                records[t].append(rec)
                ckpt = ckpts[tasks[t][0]]
                if ckpt is not None:
                    ckpt.append(rec)
                left -= 1
                bar.update(1)
        for fut in futures:
            fut.result()
    except BaseException:
        _terminate(pool)
        raise
    pool.shutdown(wait=True)
