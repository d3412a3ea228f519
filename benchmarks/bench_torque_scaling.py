"""Torque-scaled map against computing every torque (issue 7), measured in one run.

The paper's rotational case satisfies the torque-proportional law, so a map with
``torque_scaling=True`` computes only the largest torque and scales the other
rows (checking each scaled point); the baseline computes every point. Both run
in this process (``workers=0``) on the same grid; the script prints both times,
their ratio and the largest relative RMS difference between the two maps.

    python benchmarks/bench_torque_scaling.py [--points 12 --torques 4]
"""

import argparse
import tempfile
import time
from pathlib import Path

from gearbif.analysis.verdict import VerdictOptions
from gearbif.maps import compute_map
from gearbif.maps.grid import MapGrid
from gearbif.maps.point import MapOptions
from gearbif.model import load_case


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="masoumi2015-rotational")
    ap.add_argument("--points", type=int, default=12)
    ap.add_argument("--torques", type=int, default=4)
    ap.add_argument("--transient", type=int, default=300)
    ap.add_argument("--periods", type=int, default=50)
    a = ap.parse_args()
    case = load_case(a.case)
    grid = MapGrid.from_specs(case, torque=f"300:1130:{a.torques}",
                              mesh_frequency=f"1500:2300:{a.points}")
    base = dict(verdict=VerdictOptions(transient_periods=a.transient, record_periods=a.periods))
    # warm the kernels once so that neither run pays the compilation
    compute_map(case, MapGrid.from_specs(case, torque="1130", mesh_frequency="1500"),
                MapOptions(**base), Path(tempfile.mkdtemp()) / "warm", workers=0, progress=False)
    times, maps = {}, {}
    for scaled in (False, True):
        out = Path(tempfile.mkdtemp()) / ("scaled" if scaled else "full")
        t0 = time.perf_counter()
        maps[scaled] = compute_map(case, grid, MapOptions(**base, torque_scaling=scaled), out,
                                   workers=0, progress=False)
        times[scaled] = time.perf_counter() - t0
    pairs = list(zip(maps[True].points, maps[False].points))
    per = [abs(p["rms"] / q["rms"] - 1) for p, q in pairs if q["regime"] == "periodic"]
    other = [abs(p["rms"] / q["rms"] - 1) for p, q in pairs if q["regime"] != "periodic"]
    n = grid.size
    print(f"{a.case}: {a.points} frequencies x {a.torques} torques x 2 directions = {n} points, "
          f"a verdict per point ({a.transient} transient, {a.periods} recorded periods)")
    print(f"  every torque computed : {times[False]:7.2f} s ({maps[False].counters['computed']} points)")
    print(f"  torque-scaled         : {times[True]:7.2f} s ({maps[True].counters['computed']} computed, "
          f"{maps[True].counters['torque_scaling'].get('scaled_points')} scaled)")
    print(f"  speed-up {times[False] / times[True]:.2f}x")
    print(f"  max relative RMS difference, scaled vs computed: periodic points "
          f"{max(per, default=float('nan')):.2e} ({len(per)}), other points "
          f"{max(other, default=float('nan')):.2e} ({len(other)}; round-off grows there)")


if __name__ == "__main__":
    main()
