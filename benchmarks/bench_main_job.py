"""The main job, ``gearbif run CASE --quick``, timed and its verdicts compared point by point.

Every run is a fresh ``python -m gearbif.cli run CASE --quick`` (with
``--full``: the full job, ``gearbif run CASE``) on one source
tree, with caches of its own (``NUMBA_CACHE_DIR``, ``GEARBIF_CACHE_DIR``) that
persist between its runs. The first run of each tree fills them (its wall time
is printed as *first*: with empty caches it includes compiling the kernels);
the ``--repeat`` measured runs follow, the trees taking turns, so that a change
of the machine's load affects them alike. Printed per tree: the best and median
wall time, the CPU seconds of its processes (polled from /proc every 0.1 s: the
last tenth of a second of a process can be missed), the run's own timings from
``run.json`` (sweep done, map done, all
computed, report, as seconds after the computation began), the work of the
verdicts (periods integrated, with the tangent vector, and field evaluations,
over the sweep's points and the map points computed by the map itself: the cost
of the evidence apart from the speed of the integration), the ratio to the
issue's target (20 s quick, 60 s full) and to the first tree, and whether
every verdict (regime, period and symmetry of the 34 sweep and 68 map points
of the quick job, 82 and 78 of the full one; map points by torque, direction
and frequency, so that trees with other map grids are compared where their
points meet) is the same as in the first tree's first run; the points that
differ are listed.

``--compare SRC`` adds another tree (a checkout of an earlier commit:
``git worktree add /tmp/before <commit>`` and ``--compare /tmp/before/src``).

Usage::

    python benchmarks/bench_main_job.py [--repeat 2] [--compare SRC] [--workers 2] [--full]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
TARGET_SECONDS = {"quick": 20.0, "full": 60.0}
"""``gearbif run masoumi2015-translational [--quick]`` once compiled (issue 13)."""


def verdicts(out: Path) -> dict:
    """(regime, period, symmetry) of every sweep and map point of the run in ``out``."""
    found = {}
    for line in (out / "sweep.checkpoint.jsonl").read_text().splitlines():
        row = json.loads(line)
        if "verdict" in row:
            v = row["verdict"]
            found[("sweep", row["direction"], row["mesh_frequency_hz"])] = (
                v["regime"], v["period"], v["symmetry"])
    for path in sorted((out / "map" / "points").glob("*.json")):
        p = json.loads(path.read_text())
        v = p["verdict"]   # by operating point: trees with other map grids compare where they meet
        found[("map", p["torque"], p["direction"], p["mesh_frequency_hz"])] = (
            v["regime"], v["period"], v["symmetry"])
    return found


def work(out: Path) -> dict:
    """Periods, tangent periods and field evaluations the run's verdicts integrated.

    Every sweep point, and every map point the map computed itself (not scaled from
    another torque, not given by the sweep): what the verdicts' evidence cost, apart
    from the speed of the integration.
    """
    budgets = []
    for line in (out / "sweep.checkpoint.jsonl").read_text().splitlines():
        row = json.loads(line)
        if "verdict" in row:
            budgets.append(row["verdict"].get("budget") or {})
    for path in sorted((out / "map" / "points").glob("*.json")):
        p = json.loads(path.read_text())
        if p.get("scaled_from_torque") is None and p["cost"].get("computed_by") != "sweep":
            budgets.append(p["verdict"].get("budget") or {})
    return {k: sum(int(b.get(k) or 0) for b in budgets)
            for k in ("periods", "tangent_periods", "rhs_evaluations")}


def _tree_cpu(root: int, seen: dict) -> None:
    """Record in ``seen`` the CPU seconds so far of ``root`` and its descendants (Linux /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    parent, cpu = {}, {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(entry.name)] = int(fields[1])
        cpu[int(entry.name)] = (int(fields[11]) + int(fields[12])) / tick
    for pid in cpu:
        p = pid
        while p > 1 and p != root:
            p = parent.get(p, 0)
        if p == root:
            seen[pid] = max(seen.get(pid, 0.0), cpu[pid])


def run_job(src: Path, caches: Path, out: Path, case: str, workers: int,
            quick: bool = True) -> dict:
    """Wall and CPU seconds, ``run.json`` timings and verdicts of one main job on ``src``.

    CPU: of the run's process tree (the command, its workers and the compiling
    process), polled every 0.1 s; nan where /proc is missing.
    """
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_CACHE_DIR": str(caches / "numba"),
           "GEARBIF_CACHE_DIR": str(caches / "gearbif")}
    argv = [sys.executable, "-m", "gearbif.cli", "run", case, *(["--quick"] if quick else []),
            "--out", str(out), "--no-progress", "--workers", str(workers)]
    load = os.getloadavg()[0]
    seen: dict = {}
    polled = Path("/proc/self/stat").exists()
    wall = time.perf_counter()
    with tempfile.TemporaryFile("w+") as log:
        proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=log, text=True)
        while proc.poll() is None:
            if polled:
                _tree_cpu(proc.pid, seen)
            time.sleep(0.1)
        wall = time.perf_counter() - wall
        if proc.returncode != 0:
            log.seek(0)
            raise SystemExit(f"bench_main_job: {' '.join(argv)} failed:\n{log.read()[-3000:]}")
    timings = json.loads((out / "run.json").read_text())["timings"]
    cpu = sum(seen.values()) if polled else float("nan")
    return {"wall": wall, "cpu": cpu, "load": load, "timings": timings, "verdicts": verdicts(out),
            "work": work(out)}


def summary(found: dict) -> str:
    counts = Counter(f"{part} {'period %d' % p if r == 'periodic' else r}"
                     for (part, *_), (r, p, _s) in found.items())
    return ", ".join(f"{k} {n}" for k, n in sorted(counts.items()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="masoumi2015-translational")
    ap.add_argument("--repeat", type=int, default=2, help="measured runs per tree")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--compare", type=Path, help="another source tree, measured the same way")
    ap.add_argument("--full", action="store_true", help="the full job instead of --quick")
    a = ap.parse_args()
    job = "full" if a.full else "quick"
    target = TARGET_SECONDS[job]
    if a.repeat < 1 or a.workers < 1:
        print("bench_main_job: --repeat and --workers must be >= 1", file=sys.stderr)
        return 2
    trees = [SRC] + ([a.compare.resolve()] if a.compare else [])
    with tempfile.TemporaryDirectory(prefix="gearbif-main-job-") as tmp:
        tmp = Path(tmp)
        first = [run_job(src, tmp / f"caches{k}", tmp / f"first{k}", a.case, a.workers,
                         not a.full) for k, src in enumerate(trees)]
        runs = [[] for _ in trees]
        for i in range(a.repeat):
            for k, src in enumerate(trees):
                runs[k].append(run_job(src, tmp / f"caches{k}", tmp / f"run{k}_{i}", a.case,
                                       a.workers, not a.full))
    reference = first[0]["verdicts"]
    print(f"gearbif run {a.case}{'' if a.full else ' --quick'}, {a.workers} workers, {os.cpu_count()} cores; "
          f"wall seconds; the run's timings after the computation began")
    best0 = min(r["wall"] for r in runs[0])
    for k, src in enumerate(trees):
        walls = [r["wall"] for r in runs[k]]
        best = min(runs[k], key=lambda r: r["wall"])
        t = best["timings"]
        common = set(reference).intersection(*(r["verdicts"] for r in [first[k], *runs[k]]))
        same = all(r["verdicts"][key] == reference[key] for r in [first[k], *runs[k]]
                   for key in common)
        only = len(set(reference) ^ set(best["verdicts"]))
        label = "this tree" if k == 0 else f"compare ({src})"
        print(f"{label}:")
        loads = ", ".join(f"{r['load']:.2f}" for r in runs[k])
        print(f"  first run {first[k]['wall']:.1f} s (load average {first[k]['load']:.2f}); "
              f"measured runs {', '.join(f'{w:.1f}' for w in walls)} s (load average {loads})")
        cpus = ", ".join(f"{r['cpu']:.1f}" for r in runs[k])
        print(f"  CPU seconds of the run's processes: {cpus}")
        w = best["work"]
        per = ", ".join(f"{r['cpu'] / max(r['work']['rhs_evaluations'], 1) * 1e6:.2f}"
                        for r in runs[k])
        print(f"  the verdicts integrated {w['periods']} periods ({w['tangent_periods']} with the "
              f"tangent vector), {w['rhs_evaluations'] / 1e6:.1f} million field evaluations; "
              f"CPU seconds per million: {per}")
        print(f"  best {min(walls):.1f} s, median {statistics.median(walls):.1f} s: sweep done "
              f"{t.get('sweep', float('nan')):.1f}, map done {t.get('map', float('nan')):.1f}, "
              f"all computed {t.get('computation', float('nan')):.1f}, report "
              f"{t.get('report', float('nan')):.1f} s")
        print(f"  best / target {target:.0f} s: {min(walls) / target:.2f}"
              + ("" if k == 0 else f"; best / this tree's best: {min(walls) / best0:.2f}"))
        print(f"  verdicts: {summary(best['verdicts'])}; "
              f"{'the same' if same else 'NOT the same'} as this tree's first run at all "
              f"{len(common)} points both have" + (f" ({only} points in one of them only)"
                                                   if only else ""))
        differ = sorted({key for r in [first[k], *runs[k]] for key, v in r["verdicts"].items()
                         if key in common and reference[key] != v}, key=str)
        for key in differ[:12]:
            seen = sorted({str(r["verdicts"].get(key)) for r in [first[k], *runs[k]]})
            print(f"    differs at {key}: {reference.get(key)} in the first run, here {', '.join(seen)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
