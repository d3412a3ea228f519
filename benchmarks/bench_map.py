"""Stability-map throughput: points per second with 1 and 2 worker processes, parallel efficiency.

Case ``masoumi2015-rotational``; a small grid (default 8 mesh frequencies x 2
torques = 32 points in 4 sweeps) computed by :func:`gearbif.maps.compute_map`
into fresh stores, in this one run:

* **warm**: on a spawn ``ProcessPoolExecutor`` whose workers already imported
  gearbif and ran one point (numba code loaded), passed as ``scheduler`` -- the
  steady-state rate of the scheduling loop and the workers;
* **cold**: ``compute_map(workers=w)`` end to end, as a user runs ``gearbif map
  --workers w``: ``w = 1`` computes in this process (no worker process to start),
  ``w = 2`` includes starting the worker processes and loading the compiled code
  in each, so the cold efficiency says what a second process buys on a grid of
  this size.

Parallel efficiency E = t(1 worker) / (2 t(2 workers)) of the same grid; both
maps are checked to be identical. "workers busy" is the time the workers spent
inside points over workers x wall time: near 1 means the scheduling loop keeps
every worker fed, so a low E comes from the cores (contention), not the loop. The machine's load average is printed: on a
shared machine other jobs take cores and lower E.

Usage::

    python benchmarks/bench_map.py [--frequencies 8] [--transient 200] [--periods 50] [--max-periods 4000]

Every point is a regime verdict (``MapOptions.verdict``) with these budgets.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

from gearbif.analysis.verdict import VerdictOptions
from gearbif.maps import MapGrid, MapOptions, compute_map, compute_point, deterministic_fields
from gearbif.model.casefile import dumps_case, load_case


def _warm_worker(case_toml: str, options: MapOptions) -> int:
    """One point in each worker so that imports and numba code loading are done."""
    compute_point(case_toml, 1500.0, 1130.0, None, options)
    time.sleep(0.5)  # keep this worker busy so the next warm-up task spawns another one
    return os.getpid()


def warm_pool(workers: int, case_toml: str, options: MapOptions) -> cf.ProcessPoolExecutor:
    ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    pids = {f.result() for f in [ex.submit(_warm_worker, case_toml, options) for _ in range(workers)]}
    if len(pids) != workers:
        print(f"  note: warm-up reached {len(pids)} of {workers} workers")
    return ex


def run(case, grid, options, scheduler=None, workers=None) -> tuple[float, list]:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = compute_map(case, grid, options, Path(d) / "map", scheduler=scheduler, workers=workers,
                          progress=False)
        dt = time.perf_counter() - t0
    assert res.status == "ok", res.status
    return dt, [deterministic_fields(p) for p in res.points], res.counters["point_seconds"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frequencies", type=int, default=8, help="mesh frequencies (1000..3000 Hz)")
    parser.add_argument("--transient", type=int, default=200)
    parser.add_argument("--periods", type=int, default=50, help="recorded periods per point")
    parser.add_argument("--max-periods", type=int, default=VerdictOptions().max_periods,
                        help="evidence budget of each point's verdict")
    opts = parser.parse_args()

    case = load_case("masoumi2015-rotational")
    grid = MapGrid.from_specs(case, mesh_frequency=f"1000:3000:{opts.frequencies}", torque="500:1130:2")
    options = MapOptions(verdict=VerdictOptions(transient_periods=opts.transient,
                                                record_periods=opts.periods,
                                                max_periods=opts.max_periods))
    n = grid.size
    toml = dumps_case(case)
    print(f"map benchmark: {case.name}, {grid.shape[1]} frequencies x {grid.shape[0]} torques = {n} "
          f"points in {2 * grid.shape[0]} sweeps, transient {opts.transient}, periods {opts.periods}, "
          f"evidence budget {opts.max_periods}; cpu_count {os.cpu_count()}, "
          f"load average {os.getloadavg()[0]:.2f}")

    times, maps, busy = {}, {}, {}
    for w in (1, 2):
        ex = warm_pool(w, toml, options)
        try:
            times[("warm", w)], maps[("warm", w)], busy[("warm", w)] = run(case, grid, options,
                                                                           scheduler=ex)
        finally:
            ex.shutdown()
    for w in (1, 2):
        times[("cold", w)], maps[("cold", w)], busy[("cold", w)] = run(case, grid, options, workers=w)
    same = all(m == maps[("warm", 1)] for m in maps.values())

    for kind in ("warm", "cold"):
        t1, t2 = times[(kind, 1)], times[(kind, 2)]
        print(f"{kind}: 1 worker {t1:7.2f} s = {n / t1:6.2f} points/s | 2 workers {t2:7.2f} s = "
              f"{n / t2:6.2f} points/s | speed-up {t1 / t2:.2f}, efficiency {t1 / (2 * t2):.2f} | "
              f"workers busy {busy[(kind, 1)] / t1:.2f} / {busy[(kind, 2)] / (2 * t2):.2f}")
    print(f"maps identical across runs: {same}; load average now {os.getloadavg()[0]:.2f}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
