"""Cold start: the first gearbif commands with empty caches, against the same commands warm.

Every run is a fresh interpreter; a *cold* run has empty ``NUMBA_CACHE_DIR`` and
``GEARBIF_CACHE_DIR`` (nothing compiled yet), the *warm* run repeats it on the
caches the cold run filled. Measured, with wall and CPU seconds (``getrusage`` of
the children: the command's process and every process it waited for, the
compile helper of :mod:`gearbif.kernels.compile_ahead` included since it is
waited for at exit) and the ratio of the wall time to the baseline:

* baseline: ``python -c "import numba, scipy"`` (what every kernel command imports);
* compile: a script that builds the translational paper case and times, inside
  the process (CPU seconds), its first plain flow (the integrator, the DOP853
  pair, the vector field and event functions) and then its first flow with the
  variational equations (adds the Jacobian product);
* ``gearbif simulate masoumi2015-translational --mesh-frequency 3000 --transient 2
  --periods 1``, ``gearbif continue masoumi2015-translational --from 7500 --to
  7450 --max-steps 1``, ``gearbif lyapunov masoumi2015-translational
  --mesh-frequency 3000 --transient 2 --periods 2 --exponents 2`` (the Benettin
  kernel) and ``gearbif classify masoumi2015-translational --mesh-frequency 3000
  --transient 2 --max-periods 100 --record-periods 2`` (a verdict: a plain
  transient first, then the Benettin kernel, as in ``sweep``, ``map`` and ``run``): short
  runs, so that the cold wall time is the time to the first result, almost all of
  it before the computation begins; cold - warm is what the empty cache costs.

``--compare SRC`` measures another source tree the same way in the same run (a
checkout of an earlier commit: ``git worktree add /tmp/before <commit>`` and
``--compare /tmp/before/src``), prints the ratios, and times the warm kernels of
both trees: a 200-period DOP853 flow and a 20-period monodromy (V = I) of the
translational case at 8500 Hz and 200 periods of lambda_1 with one tangent vector
at 5000 Hz (the verdicts' evidence), best of ``--repeat`` in CPU seconds, so that a
faster start is not paid for by slower integration.

Usage::

    python benchmarks/bench_cold_start.py [--repeat 3] [--compare SRC]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
TARGET_SECONDS = 15.0
"""Cold start of any command before its computation begins (issue 13)."""

COMPILE = """
import time
import numpy as np
from gearbif.integrate.flow import gear_flow
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model
model = build_model(load_case("masoumi2015-translational"))
args = model.args(3000.0)
y0 = model.equilibrium_state()
t0 = time.process_time()
gear_flow(model, args, y0, 0.0, 1.0, rtol=1e-8, atol=1e-14)
t1 = time.process_time()
gear_flow(model, args, y0, 0.0, 1.0, rtol=1e-8, atol=1e-14, V0=np.eye(y0.size))
t2 = time.process_time()
print(t1 - t0, t2 - t1)
"""

WARM_KERNELS = """
import sys, time
import numpy as np
from gearbif.integrate.flow import default_atol, gear_flow
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model
model = build_model(load_case("masoumi2015-translational"))
args = model.args(8500.0)
y0 = model.equilibrium_state()
atol = default_atol(model, 1e-9, 1.0)
gear_flow(model, args, y0, 0.0, 1.0, rtol=1e-9, atol=atol, V0=np.eye(y0.size))
out = []
for periods, V0 in ((200.0, None), (20.0, np.eye(y0.size))):
    best = np.inf
    for _ in range(int(sys.argv[1])):
        t = time.process_time()
        r = gear_flow(model, args, y0, 0.0, periods, rtol=1e-9, atol=atol, V0=V0)
        best = min(best, time.process_time() - t)
    out += [best, int(r.counters[2])]
from gearbif.analysis.lyapunov import gear_lyapunov
best = np.inf
for _ in range(int(sys.argv[1])):
    t = time.process_time()
    r = gear_lyapunov(model, 5000.0, m=1, transient_periods=0, periods=200, align_periods=10)
    best = min(best, time.process_time() - t)
out += [best, int(r.counters["steps"])]
print(*out)
"""

COMMANDS = {
    "simulate": ["simulate", "masoumi2015-translational", "--mesh-frequency", "3000",
                 "--transient", "2", "--periods", "1"],
    "continue": ["continue", "masoumi2015-translational", "--from", "7500", "--to", "7450",
                 "--max-steps", "1", "--no-progress"],
    "lyapunov": ["lyapunov", "masoumi2015-translational", "--mesh-frequency", "3000",
                 "--transient", "2", "--periods", "2", "--exponents", "2"],
    "classify": ["classify", "masoumi2015-translational", "--mesh-frequency", "3000",
                 "--transient", "2", "--max-periods", "100", "--record-periods", "2",
                 "--no-progress"],
}


def run(argv: list[str], src: Path, caches: Path) -> tuple[float, float, str]:
    """(wall s, CPU s, stdout) of ``python ARGV`` on the tree ``src``, caches under ``caches``."""
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_CACHE_DIR": str(caches / "numba"),
           "GEARBIF_CACHE_DIR": str(caches / "gearbif")}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter()
    proc = subprocess.run([sys.executable, *argv], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - wall
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"bench_cold_start: {' '.join(argv)} failed:\n{proc.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stdout


def measure(trees: list[Path], repeat: int, tmp: Path) -> list[dict]:
    """Every measurement of the module docstring for each tree, the trees taking turns.

    Each step runs on every tree before the next step, so that a change of the
    machine's load affects them alike.
    """
    res = [{} for _ in trees]
    for k, src in enumerate(trees):
        res[k]["baseline"] = []
    for i in range(repeat):
        for k, src in enumerate(trees):
            res[k]["baseline"].append(run(["-c", "import numba, scipy"], src, tmp / f"b{k}{i}")[0])
    for k, src in enumerate(trees):
        res[k]["baseline"] = statistics.median(res[k]["baseline"])
        wall, cpu, out = run(["-c", COMPILE], src, tmp / f"compile{k}")
        plain, monodromy = (float(x) for x in out.split())
        res[k]["compile"] = (wall, cpu, plain, monodromy)
    for name, argv in COMMANDS.items():
        cold = [run(["-m", "gearbif.cli", *argv], src, tmp / f"{name}{k}")[:2]
                for k, src in enumerate(trees)]
        warm = [[] for _ in trees]
        for _ in range(repeat):
            for k, src in enumerate(trees):
                warm[k].append(run(["-m", "gearbif.cli", *argv], src, tmp / f"{name}{k}")[:2])
        for k in range(len(trees)):
            res[k][name] = (cold[k], (statistics.median(w for w, _ in warm[k]),
                                      statistics.median(c for _, c in warm[k])))
    return res


def warm_kernels(trees: list[Path], repeat: int, tmp: Path) -> list[tuple[float, ...]]:
    """(CPU s, steps) of each tree's warm plain flow, monodromy and Lyapunov run, flattened.

    Best of ``repeat`` rounds in which the trees take turns (one process each).
    """
    for k, src in enumerate(trees):
        run(["-c", WARM_KERNELS, "1"], src, tmp / f"warm{k}")      # compiles, fills the cache
    best = [None] * len(trees)
    for _ in range(repeat):
        for k, src in enumerate(trees):
            out = tuple(float(x) for x in run(["-c", WARM_KERNELS, "2"], src,
                                              tmp / f"warm{k}")[2].split())
            if best[k] is None:
                best[k] = out
            else:
                best[k] = tuple(min(b, o) if i % 2 == 0 else o
                                for i, (b, o) in enumerate(zip(best[k], out)))
    return best


def report(label: str, res: dict) -> None:
    b = res["baseline"]
    print(f"{label}: baseline python -c 'import numba, scipy' {b:.2f} s (median)")
    wall, cpu, plain, monodromy = res["compile"]
    print(f"  compile (first flows, CPU in the process): plain {plain:.2f} s, "
          f"+ variational {monodromy:.2f} s; process {wall:.2f} s wall, {cpu:.2f} s CPU, "
          f"{wall / b:.1f}x baseline")
    print(f"  {'command':<10}{'cold wall':>10}{'cold CPU':>10}{'warm wall':>10}{'warm CPU':>10}"
          f"{'cold-warm':>10}{'cold x base':>12}  target {TARGET_SECONDS:g} s")
    for name in COMMANDS:
        (cw, cc), (ww, wc) = res[name]
        ok = "met" if cw <= TARGET_SECONDS else "not met"
        print(f"  {name:<10}{cw:>10.2f}{cc:>10.2f}{ww:>10.2f}{wc:>10.2f}{cw - ww:>10.2f}"
              f"{cw / b:>12.1f}  {ok}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, metavar="N",
                        help="warm runs and baseline runs (median), warm kernel repetitions "
                             "(best) (default %(default)s)")
    parser.add_argument("--compare", type=Path, metavar="SRC",
                        help="another source tree (its src folder) measured the same way")
    opts = parser.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load average {load:.2f}")
    trees = [SRC] + ([opts.compare.resolve()] if opts.compare else [])
    labels = ["this tree", "compared"]
    with tempfile.TemporaryDirectory() as tmp:
        results = measure(trees, opts.repeat, Path(tmp))
        for label, src, res in zip(labels, trees, results):
            report(f"{label} ({src})", res)
        if not opts.compare:
            return 0
        new, old = results
        compile_new = new["compile"][2] + new["compile"][3]
        compile_old = old["compile"][2] + old["compile"][3]
        print("this tree / compared:")
        print(f"  compile of both first flows {compile_new:.2f} s vs {compile_old:.2f} s CPU "
              f"(ratio {compile_new / compile_old:.2f})")
        for name in COMMANDS:
            print(f"  {name}: cold wall {new[name][0][0] / old[name][0][0]:.2f}, "
                  f"cold CPU {new[name][0][1] / old[name][0][1]:.2f}, "
                  f"warm wall {new[name][1][0] / old[name][1][0]:.2f}")
        kn, ko = warm_kernels(trees, opts.repeat, Path(tmp))
    print(f"  warm kernels (best of {opts.repeat}, CPU): 200-period flow "
          f"{kn[0]:.3f} s vs {ko[0]:.3f} s (ratio {kn[0] / ko[0]:.2f}, steps {kn[1]:.0f} vs "
          f"{ko[1]:.0f}); 20-period monodromy {kn[2]:.3f} s vs {ko[2]:.3f} s (ratio "
          f"{kn[2] / ko[2]:.2f}, steps {kn[3]:.0f} vs {ko[3]:.0f}); 200 periods of lambda_1 "
          f"(one tangent vector) at 5000 Hz {kn[4]:.3f} s vs {ko[4]:.3f} s (ratio "
          f"{kn[4] / ko[4]:.2f}, steps {kn[5]:.0f} vs {ko[5]:.0f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
