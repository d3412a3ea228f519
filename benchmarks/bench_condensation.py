"""Quasi-static condensation of the stiff support modes: speed and error against the full model.

On ``masoumi2015-translational``, in one run and with compiled kernels, the
full model against the model condensed above ``--cutoffs`` (default 1e5 Hz:
the ring rotation, 183 kHz; 3e4 Hz: also the carrier rotation, 53 kHz):

1. steady state: N mesh periods from the static equilibrium at each frequency
   and tolerance: steps per period, CPU seconds and their ratio, and the error
   of the reduction: RMS of the sun rotation and of the mesh forces over the
   last 50 periods, relative to the full model's;
2. a periodic orbit by shooting (3000 Hz, the monodromy with it): CPU seconds
   and the largest difference of the multipliers (the leading 12 by modulus);
3. continuation of the 7500 -> 7000 Hz branch: points per CPU second and the
   largest relative distance of the special points (matched by kind and mesh);
4. a regime verdict at 3000 Hz and 5300 Hz: the verdicts and CPU seconds.

Times are process CPU seconds (other jobs on the machine change them less than
wall time), best of ``--repeat`` for the steady state.

    python benchmarks/bench_condensation.py [--periods 1000] [--cutoffs 1e5 3e4]
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

CASE = "masoumi2015-translational"


def cpu():
    return time.process_time()


def models(cutoffs):
    from gearbif import build_model, load_case

    case = load_case(CASE)
    out = {"full": build_model(case)}
    for c in cutoffs:
        out[f"condensed {c:g} Hz"] = build_model(case.with_(condense_above_hz=c))
    return out


def steady_state(ms, freqs, rtols, periods, repeat):
    from gearbif import simulate
    from gearbif.integrate.result import rms_about_mean

    print(f"\n1. steady state, {periods} periods from the static equilibrium (last 50 recorded)")
    print(f"   {'f [Hz]':>7} {'rtol':>7} {'model':22} {'steps/period':>12} {'CPU s':>8} "
          f"{'speed-up':>8} {'RMS sun err':>11} {'RMS force err':>13}")
    rows = []
    for f in freqs:
        for rtol in rtols:
            ref = None
            for name, m in ms.items():
                best = None
                for _ in range(repeat):
                    t = cpu()
                    r = simulate(m, f, transient_periods=periods - 50, periods=50, rtol=rtol)
                    sec = cpu() - t
                    best = sec if best is None else min(best, sec)
                sun = rms_about_mean(r.q[:, r.dof_names.index("sun.theta")])
                force = np.array([rms_about_mean(r.mesh_force[:, j]) for j in range(m.n_mesh)])
                if ref is None:
                    ref = (best, sun, force)
                    e_sun = e_force = 0.0
                else:
                    e_sun = abs(sun / ref[1] - 1.0)
                    e_force = float(np.max(np.abs(force / ref[2] - 1.0)))
                steps = r.counters["steps"] / periods
                print(f"   {f:7g} {rtol:7.0e} {name:22} {steps:12.0f} {best:8.3f} "
                      f"{ref[0] / best:8.2f} {e_sun:11.1e} {e_force:13.1e}", flush=True)
                rows.append((f, rtol, name, steps, best, ref[0] / best, e_sun, e_force))
    return rows


def shooting(ms, f=3000.0):
    from gearbif.periodic.gear_orbits import gear_periodic_orbit

    print(f"\n2. periodic orbit at {f:g} Hz by shooting (monodromy included)")
    ref = None
    for name, m in ms.items():
        gear_periodic_orbit(m, f)          # warm (compiled kernels, same start)
        t = cpu()
        o = gear_periodic_orbit(m, f)
        sec = cpu() - t
        mu = np.sort(np.abs(o.multipliers))[::-1][:12]
        if ref is None:
            ref = (sec, mu)
        print(f"   {name:22} {o.status:10} {sec:7.3f} CPU s  speed-up {ref[0] / sec:5.2f}  "
              f"max |d|mu|| {np.max(np.abs(mu - ref[1])):.1e}", flush=True)


def continuation(ms, p_from=7500.0, p_to=7000.0):
    from gearbif.bifurcation.orbit_branch import continue_orbits

    print(f"\n3. continuation {p_from:g} -> {p_to:g} Hz (default options)")
    ref = None
    for name, m in ms.items():
        t = cpu()
        br = continue_orbits(m, p_from, p_to)
        sec = cpu() - t
        pts = len(br.mesh_frequency_hz)
        sps = list(br.special_points)
        if ref is None:
            ref = (pts / sec, sps)
            worst = 0.0
        else:
            worst = 0.0
            for s in sps:
                match = [r for r in ref[1] if (r.kind, r.mesh) == (s.kind, s.mesh)]
                if match:
                    d = min(abs(s.mesh_frequency_hz / r.mesh_frequency_hz - 1.0) for r in match)
                    worst = max(worst, d)
        print(f"   {name:22} {pts:4d} points {pts / sec:7.1f} points per CPU s "
              f"(x{pts / sec / ref[0]:.2f}), {len(sps)} special points, largest location "
              f"difference {worst:.1e}", flush=True)


def verdicts(ms, freqs=(3000.0, 5300.0)):
    from gearbif.analysis.verdict import classify_operating_point

    print("\n4. regime verdicts (default options)")
    classify_operating_point(next(iter(ms.values())), freqs[0])   # compile outside the timings
    for f in freqs:
        for name, m in ms.items():
            t = cpu()
            v = classify_operating_point(m, f)
            sec = cpu() - t
            label = v.regime + (f" {v.period}" if v.period else "") + f", {v.symmetry}"
            print(f"   {f:7g} Hz {name:22} {label:36} {sec:7.2f} CPU s", flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--periods", type=int, default=1000)
    p.add_argument("--freqs", type=float, nargs="+", default=[2100.0, 5000.0])
    p.add_argument("--rtols", type=float, nargs="+", default=[1e-6, 1e-9])
    p.add_argument("--cutoffs", type=float, nargs="+", default=[1e5, 3e4])
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--skip", nargs="*", default=[],
                   choices=["steady", "shooting", "continuation", "verdicts"])
    a = p.parse_args(argv)
    ms = models(a.cutoffs)
    for name, m in ms.items():
        if m.condensation is not None:
            print(f"{name}: {m.condensation.summary()}")
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    from gearbif import simulate

    for m in ms.values():            # compile outside the timings
        simulate(m, 3000.0, transient_periods=1, periods=1)
    if "steady" not in a.skip:
        steady_state(ms, a.freqs, a.rtols, a.periods, a.repeat)
    if "shooting" not in a.skip:
        shooting(ms)
    if "continuation" not in a.skip:
        continuation(ms)
    if "verdicts" not in a.skip:
        verdicts(ms)
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
