"""The largest Lyapunov exponent's kernel: the tangent vector in the state against the matrix path.

``gearbif.kernels.gear_integrate.benettin_qr_gear`` with one tangent vector on a
full model carries the vector in the state (``kernels/gear_tangent.py``: one
callable per stage computes f(y) and J(y) v); the matrix path carries it as a
one-column matrix beside the state (a second stage array and callable). Both
run here in one process, taking turns, on the translational paper case at
rtol 1e-8 (the verdicts' settings): 100 chunks of one mesh period from a state
on the attractor (after 200 periods from the static equilibrium along the
sweep's way up: from the previous frequency's end state). Printed per
frequency: best CPU time of each path, their ratio, the steps, whether the
trajectories agree bit for bit, and the difference of lambda_1 T.

Usage::

    python benchmarks/bench_tangent.py [--freqs 2000 4500 5000 8500] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gearbif.integrate.flow import default_atol, divergence_bound, gear_flow, initial_mode
from gearbif.kernels import codes
from gearbif.kernels import gear_integrate as gi
from gearbif.kernels.codes import step_control
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model


def run(model, args, y0, ctrl, q, chunks, matrix: bool):
    """(CPU seconds, steps, y_chunks, lambda_1 T) of one Benettin run on one path."""
    original = gi._tangent_in_state
    if matrix:
        gi._tangent_in_state = lambda *a: False
    try:
        n = y0.size
        mode = initial_mode(model, args, 0.0, y0)
        Q = q.reshape(n, 1).copy()
        y_end, log_r, hist = np.empty(n), np.empty((chunks, 1)), np.empty((chunks, 1))
        y_chunks = np.empty((chunks, n))
        cnt = np.zeros(codes.N_COUNTERS, dtype=np.int64)
        ev = np.zeros(2 * model.n_mesh, dtype=np.int64)
        c0 = time.process_time()
        _, status, done = gi.benettin_qr_gear(args, 0.0, 0.0, y0, mode, Q, 1.0, chunks, 0, ctrl,
                                              ev, y_end, log_r, hist, y_chunks, cnt)
        cpu = time.process_time() - c0
    finally:
        gi._tangent_in_state = original
    assert status == codes.STATUS_OK and done == chunks
    return cpu, int(cnt[codes.C_NSTEP]), int(cnt[codes.C_NEVENT]), y_chunks, float(hist[-1, 0])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", default="masoumi2015-translational")
    ap.add_argument("--freqs", type=float, nargs="+", default=[2000.0, 4500.0, 5000.0, 8500.0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--chunks", type=int, default=100)
    a = ap.parse_args(argv)
    model = build_model(load_case(a.case))
    T = model.case.sun_torque
    n = 2 * model.n
    ctrl = step_control("dop853", 1e-8, default_atol(model, 1e-8, 1.0), n,
                        y_bound=divergence_bound(model))
    q = np.arange(1.0, n + 1.0)
    q /= np.linalg.norm(q)
    y = model.equilibrium_state(T)
    print(f"{a.case}, rtol 1e-8, {a.chunks} periods of lambda_1 per run, best of {a.repeat} "
          "(CPU s, the two paths taking turns)")
    print(f"{'f_m [Hz]':>9} {'matrix':>8} {'in state':>9} {'ratio':>6} {'steps':>7} {'events':>7}"
          f" {'same y':>7} {'d(lambda1 T)':>13}")
    total = {True: 0.0, False: 0.0}
    for f in sorted(a.freqs):
        args = model.args(f, T)
        fr = gear_flow(model, args, y, 0.0, 200.0, rtol=1e-8, atol=ctrl.atol[0], max_events=0)
        y = fr.y_end
        best = {True: np.inf, False: np.inf}
        for _ in range(a.repeat):
            for matrix in (True, False):
                cpu, steps, events, y_chunks, lam = run(model, args, y, ctrl, q, a.chunks, matrix)
                best[matrix] = min(best[matrix], cpu)
                if matrix:
                    ref = (steps, y_chunks, lam)
                else:
                    same = steps == ref[0] and np.array_equal(y_chunks, ref[1])
                    d_lam = abs(lam - ref[2])
        for k in total:
            total[k] += best[k]
        print(f"{f:9.0f} {best[True]:8.3f} {best[False]:9.3f} {best[False] / best[True]:6.2f} "
              f"{steps:7d} {events:7d} {str(same):>7} {d_lam:13.2e}")
    print(f"{'all':>9} {total[True]:8.3f} {total[False]:9.3f} {total[False] / total[True]:6.2f}")


if __name__ == "__main__":
    main()
