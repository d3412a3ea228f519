"""Start-up time of the ``gearbif`` commands that need no kernels.

Each command runs as ``python -m gearbif.cli ARGS`` in a fresh interpreter
(stdout discarded) ``--repeat`` times; the script prints the median and the
fastest wall time and their ratio against two baselines measured in the same
run: an empty interpreter (``python -c pass``) and one that imports numpy (which
reading a case file needs). ``gearbif --help`` and ``gearbif cases`` should stay
under 0.5 s on an idle machine (they load neither numba nor scipy nor
matplotlib; ``tests/cli/test_cli_startup.py`` checks the imports, not the times).
``case check`` assembles the model and so loads scipy (the modal analysis).

Usage::

    python benchmarks/bench_startup.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

BASELINES = {"python -c pass": ["-c", "pass"], "python -c 'import numpy'": ["-c", "import numpy"]}
COMMANDS = {
    "gearbif --help": ["--help"],
    "gearbif --version": ["--version"],
    "gearbif cases": ["cases"],
    "gearbif case show masoumi2015-rotational": ["case", "show", "masoumi2015-rotational"],
    "gearbif case check masoumi2015-rotational": ["case", "check", "masoumi2015-rotational"],
}
TARGET_SECONDS = 0.5
"""Target for ``gearbif --help`` and ``gearbif cases`` (issue 12)."""


def wall_times(argv: list[str], repeat: int) -> list[float]:
    """Wall seconds of ``python ARGV`` run ``repeat`` times (after one unmeasured warm-up run)."""
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    times = []
    for i in range(repeat + 1):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, *argv], env=env, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, check=True)
        if i:   # the first run fills the OS file cache and the .pyc files
            times.append(time.perf_counter() - t0)
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, metavar="N",
                        help="measured runs per command (default %(default)s)")
    args = parser.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load average {load:.2f}, "
          f"{args.repeat} runs each (median, fastest)")
    base = {}
    for name, argv in BASELINES.items():
        t = wall_times(argv, args.repeat)
        base[name] = statistics.median(t)
        print(f"  {name:<44} {statistics.median(t):6.3f} s {min(t):6.3f} s   (baseline)")
    empty, numpy_ = base.values()
    print(f"  {'':<44} {'median':>8} {'fastest':>8}  x empty  x numpy")
    for name, argv in COMMANDS.items():
        t = wall_times(["-m", "gearbif.cli", *argv], args.repeat)
        med = statistics.median(t)
        flag = ""
        if name in ("gearbif --help", "gearbif cases"):
            flag = "  ok" if med < TARGET_SECONDS else f"  above the {TARGET_SECONDS} s target"
        print(f"  {name:<44} {med:6.3f} s {min(t):6.3f} s  {med / empty:6.2f}  {med / numpy_:6.2f}"
              + flag)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
