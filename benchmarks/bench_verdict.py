"""Cost of a regime verdict per regime: the verdict pipeline against the previous fixed budget.

The previous classification of an operating point simulated the paper's 950
transient + 50 recorded mesh periods, then 200 periods of the largest Lyapunov
exponent from the end state, whatever the regime (and then decided on that
evidence, resolved or not). The verdict pipeline
(:func:`gearbif.analysis.verdict.classify_operating_point`, default options)
spends what the evidence needs: a periodic point is proven by shooting in a
few periods; a chaotic one is integrated until the sign of lambda_1 is
resolved. Both are measured here in the same run, on the full paper model from
its static equilibrium.

Usage::

    python benchmarks/bench_verdict.py [--points 5300 4975 8200] [--case masoumi2015-translational]
"""

from __future__ import annotations

import argparse
import time

from gearbif import build_model, load_case, simulate
from gearbif.analysis.lyapunov import gear_lyapunov
from gearbif.analysis.verdict import classify_operating_point


def fixed_budget(model, f: float) -> tuple[float, int]:
    """The previous evidence: 950 + 50 simulated periods, then 200 Lyapunov periods."""
    t = time.perf_counter()
    sim = simulate(model, f, transient_periods=950, periods=50, samples_per_period=100)
    gear_lyapunov(model, f, m=1, transient_periods=0, periods=200, initial_state=sim)
    return time.perf_counter() - t, 1200


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="masoumi2015-translational")
    ap.add_argument("--points", type=float, nargs="+", default=[5300.0, 4975.0, 8200.0])
    args = ap.parse_args()
    model = build_model(load_case(args.case))
    classify_operating_point(model, args.points[0])          # compile / load the caches
    fixed_budget(model, args.points[0])
    print(f"{args.case}; wall seconds on this machine (compiled)")
    print(f"{'f_m [Hz]':>9s} {'verdict':30s} {'pipeline periods':>17s} {'pipeline s':>10s} "
          f"{'fixed periods':>13s} {'fixed s':>8s} {'fixed / pipeline':>16s}")
    for f in args.points:
        t = time.perf_counter()
        v = classify_operating_point(model, f)
        t_new = time.perf_counter() - t
        t_old, p_old = fixed_budget(model, f)
        print(f"{f:9.1f} {v.label:30s} {v.budget['periods']:17d} {t_new:10.2f} "
              f"{p_old:13d} {t_old:8.2f} {t_old / t_new:16.2f}")


if __name__ == "__main__":
    main()
