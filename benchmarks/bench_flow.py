"""The integrator's cost per mesh period: a plain flow and λ₁ with its tangent vector, two trees.

What every verdict, map point and simulation pays for: DOP853 at rtol 1e-8 (the
verdicts' settings) on the translational paper case, from a state on the
attractor (200 periods from the static equilibrium, the sweep's way up: each
frequency from the previous one's end state), at 2100 Hz (contact loss), 4500,
5000 and 8500 Hz. Timed per run: 100 periods of the plain flow
(``integrate_gear``) and 100 one-period chunks of the largest Lyapunov exponent
(``benettin_qr_gear``, the tangent vector in the state), process CPU seconds,
best of ``--repeat``.

With ``--compare SRC`` the same measurement runs on another tree (a checkout of
an earlier commit: ``git worktree add /tmp/before <commit>``), each tree in a
process of its own, the trees taking turns; printed per frequency: each tree's
best times, their ratio, the steps, and whether the end state and λ₁T are the
same bit for bit (a change of the arithmetic's order shows there).

Usage::

    python benchmarks/bench_flow.py [--compare SRC] [--repeat 5] [--turns 2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
FREQS = (2100.0, 4500.0, 5000.0, 8500.0)


def measure(repeat: int) -> list[dict]:
    """Best CPU seconds of the plain flow and of λ₁ per frequency, in this process's gearbif."""
    import time

    import numpy as np

    from gearbif.integrate.flow import default_atol, divergence_bound, gear_flow, initial_mode
    from gearbif.kernels import codes
    from gearbif.kernels import gear_integrate as gi
    from gearbif.kernels.codes import step_control
    from gearbif.model.casefile import load_case
    from gearbif.model.gear_model import build_model

    model = build_model(load_case("masoumi2015-translational"))
    T = model.case.sun_torque
    n = 2 * model.n
    rtol = 1e-8
    ctrl = step_control("dop853", rtol, default_atol(model, rtol, 1.0), n,
                        y_bound=divergence_bound(model))
    ev_dir = np.zeros(2 * model.n_mesh, dtype=np.int64)
    ev_term = np.zeros(2 * model.n_mesh, dtype=np.bool_)
    no_log, no_index = np.zeros(0), np.zeros(0, dtype=np.int64)
    q = np.arange(1.0, n + 1.0)
    q /= np.linalg.norm(q)
    y = model.equilibrium_state(T)
    rows = []
    for f in FREQS:
        args = model.args(f, T)
        y = gear_flow(model, args, y, 0.0, 200.0, rtol=rtol, atol=ctrl.atol[0], max_events=0).y_end
        best_flow = best_lyap = np.inf
        for _ in range(repeat):
            mode = initial_mode(model, args, 0.0, y)
            cnt = np.zeros(codes.N_COUNTERS, dtype=np.int64)
            c0 = time.process_time()
            _, y_end, status, _ = gi.integrate_gear(
                args, 0.0, 100.0, y, mode, np.zeros((n, 0)), ctrl, np.zeros(0), np.zeros((0, n)),
                np.zeros((0, mode.size), dtype=np.int64), ev_dir, ev_term, no_log, no_index,
                no_index, cnt)
            best_flow = min(best_flow, time.process_time() - c0)
            assert status == codes.STATUS_OK
            mode = initial_mode(model, args, 0.0, y)
            Q = q.reshape(n, 1).copy()
            hist = np.empty((100, 1))
            cnt_l = np.zeros(codes.N_COUNTERS, dtype=np.int64)
            c0 = time.process_time()
            _, status, done = gi.benettin_qr_gear(args, 0.0, 0.0, y, mode, Q, 1.0, 100, 0, ctrl,
                                                  ev_dir, np.empty(n), np.empty((100, 1)), hist,
                                                  np.empty((100, n)), cnt_l)
            best_lyap = min(best_lyap, time.process_time() - c0)
            assert status == codes.STATUS_OK and done == 100
        rows.append({"f": f, "flow": best_flow, "lyapunov": best_lyap,
                     "steps": int(cnt[codes.C_NSTEP]), "events": int(cnt[codes.C_NEVENT]),
                     "y_end": y_end.tobytes().hex(), "lam": float(hist[-1, 0]).hex()})
    return rows


def run_tree(src: Path, repeat: int) -> list[dict]:
    """:func:`measure` in a fresh interpreter on the gearbif of ``src`` (its own kernel cache)."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    code = (f"import json, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            f"import bench_flow; print(json.dumps(bench_flow.measure({repeat})))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--compare", type=Path, metavar="SRC", help="another tree's src folder")
    ap.add_argument("--repeat", type=int, default=5, help="runs per frequency in one process")
    ap.add_argument("--turns", type=int, default=2, help="processes per tree, taking turns")
    a = ap.parse_args(argv)
    trees = [SRC] + ([a.compare.resolve()] if a.compare else [])
    best: dict = {}
    for _ in range(a.turns):
        for src in trees:
            for row in run_tree(src, a.repeat):
                key = (str(src), row["f"])
                old = best.get(key)
                best[key] = row if old is None else {**row, "flow": min(row["flow"], old["flow"]),
                                                     "lyapunov": min(row["lyapunov"],
                                                                     old["lyapunov"])}
    print(f"masoumi2015-translational, DOP853 rtol 1e-8, 100 periods per run, best of "
          f"{a.repeat} x {a.turns} turns (CPU ms)")
    head = f"{'f_m [Hz]':>9} {'flow':>8} {'lambda_1':>9} {'steps':>7} {'events':>7}"
    if a.compare:
        head += f" {'flow before':>12} {'lambda_1 before':>16} {'ratios':>12} {'same y, lambda_1':>17}"
    print(head)
    for f in FREQS:
        r = best[(str(SRC), f)]
        line = (f"{f:9.0f} {1e3 * r['flow']:8.1f} {1e3 * r['lyapunov']:9.1f} {r['steps']:7d} "
                f"{r['events']:7d}")
        if a.compare:
            b = best[(str(trees[1]), f)]
            same = r["y_end"] == b["y_end"] and r["lam"] == b["lam"] and r["steps"] == b["steps"]
            line += (f" {1e3 * b['flow']:12.1f} {1e3 * b['lyapunov']:16.1f} "
                     f"{r['flow'] / b['flow']:5.2f} {r['lyapunov'] / b['lyapunov']:5.2f} "
                     f"{'bit for bit' if same else 'differ':>17}")
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
