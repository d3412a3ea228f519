"""Cost of the monodromy and of Newton shooting for gear periodic orbits.

For each case and mesh frequency: one plain period of the flow map, one period
with the variational equations (V0 = I, 2n columns: the monodromy), their
ratio (wall time, and per accepted step), the monodromy cost against the
2n + 1 plain periods a one-sided finite-difference monodromy would need, and
the full Newton solve from a 20-period transient (iterations, flow
evaluations, wall time).

Both monodromy paths are timed in the same run: ``joint`` (the variational
equations integrated with the state at rtol, one pass) and ``split``
(``GearFlowMap(monodromy_rtol=...)``: the plain pass at rtol plus a pass with
the variational equations at the looser monodromy_rtol); ``split ratio`` is
(plain + monodromy pass) / plain, ``|dmu|`` the largest distance between the
two paths' multipliers. Both carry the columns in the modal coordinates of the
mean-stiffness model where the model has them (``var_basis="auto"``); ``phys
ratio`` is the split ratio with the columns in the state's coordinates (the
previous path, ``var_basis="physical"``), timed in the same run, and ``|dM|``
the largest entry of the difference of the two split monodromies relative to
the largest entry of M.

Usage::

    python benchmarks/bench_periodic.py [--repeat 5] [--rtol 1e-10]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model
from gearbif.periodic import GearFlowMap, floquet, gear_periodic_orbit

POINTS = [("masoumi2015-rotational", 1800.0), ("masoumi2015-translational", 3000.0),
          ("masoumi2015-translational", 8500.0)]


def best_times(fns, repeat: int) -> list[float]:
    """Best CPU time of each callable, the callables run in turn in every round (so that a
    slower spell of the machine falls on all of them alike)."""
    best = [np.inf] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.process_time()
            fn()
            best[i] = min(best[i], time.process_time() - t0)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="repetitions (best time is kept)")
    parser.add_argument("--rtol", type=float, default=1e-10, help="flow-map tolerance")
    parser.add_argument("--monodromy-rtol", type=float, default=1e-7,
                        help="tolerance of the split path's monodromy pass")
    opts = parser.parse_args()
    print(f"rtol {opts.rtol:g}, split monodromy_rtol {opts.monodromy_rtol:g}; times are the "
          f"best of {opts.repeat} in process CPU seconds (the machine may be shared)")
    header = (f"{'case':28s} {'f_m':>6s} {'2n':>3s} {'plain ms':>9s} {'monod ms':>9s} "
              f"{'ratio':>6s} {'FD ratio':>8s} {'split ms':>8s} {'split ratio':>11s} "
              f"{'|dmu|':>7s} {'phys ratio':>10s} {'|dM|':>7s} {'steps':>6s} {'Newton it':>9s} "
              f"{'flows':>5s} {'Newton s':>8s} {'transient s':>11s}")
    print(header)
    for name, f in POINTS:
        model = build_model(load_case(name))
        fm = GearFlowMap(model, 1, rtol=opts.rtol)
        x = model.equilibrium_state()
        for _ in range(20):                      # near the orbit; also compiles / loads the cache
            x, _, _ = fm(x, f)
        fm(x, f, True)
        split = GearFlowMap(model, 1, rtol=opts.rtol, monodromy_rtol=opts.monodromy_rtol)
        phys = GearFlowMap(model, 1, rtol=opts.rtol, monodromy_rtol=opts.monodromy_rtol,
                           var_basis="physical")
        split(x, f, True)
        phys(x, f, True)
        # the split maps get a fresh state every repetition: no reuse of the plain pass
        t_plain, t_mono, t_split, t_phys = best_times(
            [lambda: fm(x, f, False), lambda: fm(x, f, True),
             lambda: split(x * (1.0 + 1e-14 * np.random.rand()), f, True),
             lambda: phys(x * (1.0 + 1e-14 * np.random.rand()), f, True)], opts.repeat)
        _, M, info = fm(x, f, True)
        _, M_split, _ = split(x, f, True)
        _, M_phys, _ = phys(x, f, True)
        dM = float(np.max(np.abs(M_split - M_phys)) / np.max(np.abs(M_phys)))
        mu, mu_s = floquet(M)[0], floquet(M_split)[0]
        dmu = max(float(np.min(np.abs(mu_s - m))) for m in mu)
        orbit = gear_periodic_orbit(model, f, transient_periods=20, rtol=opts.rtol)
        c = orbit.counters
        n2 = 2 * model.n
        print(f"{name:28s} {f:6.0f} {n2:3d} {1e3 * t_plain:9.2f} {1e3 * t_mono:9.2f} "
              f"{t_mono / t_plain:6.1f} {t_mono / ((n2 + 1) * t_plain):8.2f} "
              f"{1e3 * t_split:8.2f} {t_split / t_plain:11.1f} {dmu:7.1e} "
              f"{t_phys / t_plain:10.1f} {dM:7.1e} "
              f"{info.counters['steps']:6d} {orbit.iterations:9d} {c['flow_evaluations']:5d} "
              f"{c['newton_seconds']:8.3f} {c['transient_seconds']:11.3f}   {orbit.status}")
    print("ratio: joint monodromy period / plain period; FD ratio: joint monodromy / (2n + 1) "
          "plain periods; split ratio: (plain + monodromy pass) / plain period; phys ratio: "
          "the same with the columns in the state's coordinates")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
