"""Continuation speed: points per second of gear orbit branches, with the cost breakdown.

For each case a branch of period-1 orbits is traced over a mesh-frequency
range (after a two-step warm-up run that loads the compiled kernels). Reported
per branch: accepted points, continuation steps and rejections, wall time and
points per second, and points per process CPU second (steadier on a shared
machine); flow-map evaluations (plain periods: predictor-corrector
residuals, dF/df differences; with the monodromy: Jacobians), their counted
seconds; the monitor (multipliers, orbit samples for the RMS, grazing
margins) and its seconds; and per point the flows, monodromies and right-hand
side evaluations. The plain-period and monodromy costs are also timed once
at the start orbit, to split the flow seconds between the two.

Each branch is traced twice in the same run: on the former path (the
monodromy integrated together with the state at ``rtol``,
``monodromy_rtol=None``, and dF/df by a central difference,
``dfdp_difference="central"``) and on the default path (monodromy pass at
``OrbitContinuationOptions().monodromy_rtol``, forward difference). Printed: the speed-up, and
the largest relative difference of the special points' locations (folds,
grazings, ...: matched by kind, mesh and order) between the two.

Usage::

    python benchmarks/bench_continuation.py [--quick] [--case NAME ...]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gearbif.bifurcation import OrbitContinuationOptions, continue_orbits
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model
from gearbif.periodic import GearFlowMap

# (case, from, to, max_steps, quick max_steps): ranges with folds and grazings
RUNS = {
    "masoumi2015-rotational": (1500.0, 1950.0, 400, 60),
    "masoumi2015-translational": (7500.0, 7000.0, 60, 15),
}


def best_time(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


FORMER = {"monodromy_rtol": None, "dfdp_difference": "central"}


def bench(name: str, quick: bool, path: dict) -> dict:
    f_from, f_to, steps, quick_steps = RUNS[name]
    model = build_model(load_case(name))
    opts = OrbitContinuationOptions(max_steps=quick_steps if quick else steps, **path)
    monodromy_rtol = opts.monodromy_rtol
    continue_orbits(model, f_from, f_to,
                    options=OrbitContinuationOptions(max_steps=2, **path))  # warm-up
    cpu = time.process_time()
    br = continue_orbits(model, f_from, f_to, options=opts)
    cpu = time.process_time() - cpu
    c = br.counters
    fm = GearFlowMap(model, 1, rtol=opts.rtol, monodromy_rtol=monodromy_rtol)
    x, f = br.states[0], br.mesh_frequency_hz[0]
    t_plain = best_time(lambda: fm(x, f, False))
    t_mono = best_time(lambda: (fm(x, f, False), fm(x, f, True)))   # the split path reuses
    n_mono = c["monodromy_evaluations"]
    n_plain = c["flow_evaluations"] - n_mono
    return {"case": name, "n": 2 * model.n, "range": (f_from, f_to), "points": len(br),
            "status": br.status, "specials": br.special_points, "c": c, "cpu": cpu,
            "t_plain": t_plain, "t_mono": t_mono - t_plain, "n_plain": n_plain,
            "n_mono": n_mono, "path": f"{'former' if path else 'default'} path (monodromy_rtol "
            f"{monodromy_rtol}, dF/df {opts.dfdp_difference})"}


def location_difference(a, b) -> tuple[float, int, int]:
    """(largest relative difference of matched special points, matched, unmatched)."""
    def keyed(points):
        out, seen = {}, {}
        for sp in points:
            k = (sp.kind, sp.mesh, sp.side)
            seen[k] = seen.get(k, 0) + 1
            out[k + (seen[k],)] = sp.mesh_frequency_hz
        return out
    ka, kb = keyed(a), keyed(b)
    common = set(ka) & set(kb)
    worst = max((abs(ka[k] - kb[k]) / abs(ka[k]) for k in common), default=0.0)
    return worst, len(common), len(set(ka) ^ set(kb))


def report(r: dict) -> None:
    c = r["c"]
    m, wall = r["points"], c["seconds"]
    flow, mon = c["flow_seconds"], c.get("monitor_seconds", 0.0)
    est_plain = r["n_plain"] * r["t_plain"]
    est_mono = r["n_mono"] * r["t_mono"]
    print(f"{r['case']} (state {r['n']}), {r['range'][0]:g} -> {r['range'][1]:g} Hz, "
          f"{r['path']}: {m} points, {len(r['specials'])} special points, "
          f"status {r['status']}")
    print(f"  wall {wall:.2f} s -> {m / wall:.2f} points/s; CPU {r['cpu']:.2f} s -> "
          f"{m / r['cpu']:.2f} points per CPU second "
          f"({c['continuation_steps']} steps, {c['continuation_rejected']} rejected)")
    print(f"  flow map {flow:.2f} s ({flow / wall:.0%}): {r['n_plain']} plain periods "
          f"({r['n_plain'] / m:.1f}/point, {r['t_plain'] * 1e3:.2f} ms each, ~{est_plain:.2f} s) "
          f"and {r['n_mono']} monodromies ({r['n_mono'] / m:.1f}/point, "
          f"{r['t_mono'] * 1e3:.2f} ms each = {r['t_mono'] / r['t_plain']:.1f} plain periods "
          f"beyond the residual's, "
          f"~{est_mono:.2f} s)")
    print(f"  monitor {mon:.2f} s ({mon / wall:.0%}): {c.get('monitor_evaluations', 0)} "
          f"evaluations (orbit samples for the RMS, grazing margins, eigenvalues); "
          f"rest {max(wall - flow - mon, 0.0):.2f} s (event location bookkeeping, linear algebra)")
    print(f"  per point: {c['rhs_evaluations'] / m:.0f} rhs evaluations, "
          f"{c['jacobian_products'] / m:.0f} Jacobian products, {c['steps'] / m:.0f} RK steps, "
          f"{c['events'] / m:.1f} located events")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short branches")
    ap.add_argument("--case", nargs="*", default=list(RUNS), choices=list(RUNS))
    args = ap.parse_args(argv)
    for name in args.case:
        joint = bench(name, args.quick, FORMER)
        report(joint)
        split = bench(name, args.quick, {})
        report(split)
        worst, matched, unmatched = location_difference(joint["specials"], split["specials"])
        pj = joint["points"] / joint["cpu"]
        ps = split["points"] / split["cpu"]
        print(f"  => default / former: {ps / pj:.2f}x points per CPU second ({pj:.2f} -> {ps:.2f}; "
              f"wall {joint['points'] / joint['c']['seconds']:.2f} -> "
              f"{split['points'] / split['c']['seconds']:.2f} points/s); special "
              f"points: {matched} matched, {unmatched} unmatched, largest relative location "
              f"difference {worst:.1e}; monodromy fallbacks "
              f"{split['c'].get('monodromy_fallbacks', 0)}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
