"""Compile once: a user system's first process (empty cache) against later processes.

Runs ``examples/duffing.py`` (continuation of x'' + 0.1 x' + x + x^3 = 0.2 cos(omega t)
from omega = 0.8 to 2.0, through both folds) in fresh interpreters:

1. ``empty caches``: ``NUMBA_CACHE_DIR`` and ``GEARBIF_CACHE_DIR`` both fresh, so that
   numba compiles everything (the shared user-system integrator
   ``gearbif.kernels.user_integrate`` and the system's own functions);
2. ``new system``: a fresh ``GEARBIF_CACHE_DIR`` with the numba cache of run 1 (the
   shared integrator cached: what a user's first run of a new system costs once
   gearbif's kernels are compiled);
3. ``second process``: both caches warm (the acceptance target: under 3 s on 2 cores).

Each wall time is printed with its ratio to the baseline ``python -c "import numba,
scipy.integrate"`` measured in the same run (the imports no gearbif run avoids), and
the ratio of the first to the second process. Targets (issue 14): second process
< 3 s, new system < 10 s on an idle 2-core machine.

Usage::

    python benchmarks/bench_system_compile.py [--repeat 3]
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
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
EXAMPLE = ROOT / "examples" / "duffing.py"


def timed(args, env) -> tuple[float, str]:
    wall = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env)
    seconds = time.perf_counter() - wall
    if proc.returncode != 0:
        raise SystemExit(f"bench_system_compile: {' '.join(args)} failed:\n{proc.stderr}")
    return seconds, proc.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of the warm cases (median)")
    opts = ap.parse_args()
    base_env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC),
                                                             os.environ.get("PYTHONPATH", "")])}
    with tempfile.TemporaryDirectory() as tmp:
        numba_cache = Path(tmp) / "numba"
        env = {**base_env, "NUMBA_CACHE_DIR": str(numba_cache),
               "GEARBIF_CACHE_DIR": str(Path(tmp) / "gearbif-1")}
        baseline = statistics.median(
            timed(["-c", "import numba, scipy.integrate"], env)[0] for _ in range(opts.repeat))
        empty, out = timed([str(EXAMPLE)], env)
        folds = json.loads(out.strip().splitlines()[-1])["folds"]
        env_new = {**env, "GEARBIF_CACHE_DIR": str(Path(tmp) / "gearbif-2")}
        new_system, _ = timed([str(EXAMPLE)], env_new)
        second = statistics.median(timed([str(EXAMPLE)], env_new)[0]
                                   for _ in range(opts.repeat))
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"examples/duffing.py end to end (folds {folds}), load average {load:.1f}")
    print(f"{'run':<34}{'seconds':>9}{'x baseline':>12}")
    for name, s in (("baseline: import numba, scipy", baseline),
                    ("1. empty caches (all compiled)", empty),
                    ("2. new system (kernels cached)", new_system),
                    ("3. second process (median)", second)):
        print(f"{name:<34}{s:>9.2f}{s / baseline:>12.2f}")
    print(f"first / second process: {empty / second:.1f}x (empty caches), "
          f"{new_system / second:.1f}x (new system)")


if __name__ == "__main__":
    main()
