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

Each branch is traced three times in the same run:

* the **former** path: the monodromy integrated together with the state at
  ``rtol`` (``monodromy_rtol=None``), dF/df by a central difference, tangent
  predictor, derivatives of the last point, regula falsi location, two
  integrations per grazing-margin evaluation, the monodromy's columns in the
  state's coordinates (``var_basis="physical"``);
* the **previous** default: the former with the split monodromy
  (``OrbitContinuationOptions().monodromy_rtol``) and the forward difference;
* the **default** path: the previous one with the cubic Hermite predictor, the
  derivatives extrapolated to the predicted point, location by inverse
  quadratic interpolation with Hermite guesses, the margins' brackets of the
  last orbit sampled with the coarse samples, the monitor's samples
  integrated with the corrector's last residual, and the monodromy's columns
  in the modal coordinates of the mean-stiffness model (``var_basis="auto"``).

Printed: the speed-ups against both, and the largest relative difference of
the special points' locations (folds, grazings, ...: matched by kind, mesh and
order) against each.

Usage::

    python benchmarks/bench_continuation.py [--quick] [--repeat N] [--case NAME ...]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gearbif.bifurcation import OrbitContinuationOptions, continue_orbits
from gearbif.bifurcation.orbit_branch import REFERENCE_PATHS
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


# OrbitContinuationOptions() is the default path
PATHS = (("former", REFERENCE_PATHS["former"]), ("previous", REFERENCE_PATHS["previous"]),
         ("default", {}))


def trace(model, name: str, quick: bool, path: dict):
    """(branch, process CPU seconds) of one run of the case's branch on ``path``."""
    f_from, f_to, steps, quick_steps = RUNS[name]
    opts = OrbitContinuationOptions(max_steps=quick_steps if quick else steps, **path)
    cpu = time.process_time()
    br = continue_orbits(model, f_from, f_to, options=opts)
    return br, time.process_time() - cpu


def bench(name: str, quick: bool, repeat: int) -> dict:
    """Every path of PATHS traced ``repeat`` times, in turns (the best CPU time of each)."""
    f_from, f_to = RUNS[name][:2]
    model = build_model(load_case(name))
    runs = {}
    for label, path in PATHS:      # warm-up: loads the compiled kernels of every path
        continue_orbits(model, f_from, f_to, options=OrbitContinuationOptions(max_steps=2, **path))
        runs[label] = {"cpu": np.inf}
    for _ in range(repeat):
        for label, path in PATHS:
            br, cpu = trace(model, name, quick, path)
            if cpu < runs[label]["cpu"]:
                runs[label].update(cpu=cpu, branch=br)
    out = {}
    for label, path in PATHS:
        br, cpu = runs[label]["branch"], runs[label]["cpu"]
        opts = OrbitContinuationOptions(**path)
        c = br.counters
        fm = GearFlowMap(model, 1, rtol=opts.rtol, monodromy_rtol=opts.monodromy_rtol)
        x, f = br.states[0], br.mesh_frequency_hz[0]
        t_plain = best_time(lambda: fm(x, f, False))
        t_mono = best_time(lambda: (fm(x, f, False), fm(x, f, True)))   # the split path reuses
        n_mono = c["monodromy_evaluations"]
        out[label] = {
            "case": name, "n": 2 * model.n, "range": (f_from, f_to), "points": len(br),
            "status": br.status, "specials": br.special_points, "c": c, "cpu": cpu,
            "t_plain": t_plain, "t_mono": t_mono - t_plain,
            "n_plain": c["flow_evaluations"] - n_mono, "n_mono": n_mono, "path": f"{label} path (monodromy_rtol {opts.monodromy_rtol}, dF/df "
            f"{opts.dfdp_difference}, predictor {opts.predictor}, extrapolated derivatives "
            f"{opts.extrapolate_derivatives}, location {opts.locate_method}, margin brackets "
            f"reused {opts.reuse_margin_brackets}, monitor with the residual "
            f"{opts.monitor_with_residual}, monodromy columns {opts.var_basis})"}
    return out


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
          f"evaluations (orbit samples for the RMS, grazing margins, eigenvalues), "
          f"{c.get('margin_evaluations', 0)} grazing margins of which "
          f"{c.get('margin_second_passes', 0)} with a second integration; "
          f"rest {max(wall - flow - mon, 0.0):.2f} s (event location bookkeeping, linear algebra)")
    print(f"  per point: {(c['rhs_evaluations'] + c['monitor_rhs_evaluations']) / m:.0f} rhs "
          f"evaluations ({c['rhs_evaluations'] / m:.0f} in the flow map, "
          f"{c['monitor_rhs_evaluations'] / m:.0f} in {c['monitor_integrations'] / m:.1f} "
          f"monitor integrations), {c['jacobian_products'] / m:.0f} Jacobian products, "
          f"{(c['steps'] + c['monitor_steps']) / m:.0f} RK steps, {c['events'] / m:.1f} located "
          f"events")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short branches")
    ap.add_argument("--case", nargs="*", default=list(RUNS), choices=list(RUNS))
    ap.add_argument("--repeat", type=int, default=1,
                    help="trace every branch this many times, the paths in turns, and report "
                         "the best CPU time of each (steadier on a shared machine)")
    args = ap.parse_args(argv)
    for name in args.case:
        runs = bench(name, args.quick, args.repeat)
        for label, _ in PATHS:
            report(runs[label])
        new = runs["default"]
        rate = new["points"] / new["cpu"]
        for label in ("former", "previous"):
            old = runs[label]
            worst, matched, unmatched = location_difference(old["specials"], new["specials"])
            r = old["points"] / old["cpu"]
            print(f"  => default / {label}: {rate / r:.2f}x points per CPU second ({r:.2f} -> "
                  f"{rate:.2f}; wall {old['points'] / old['c']['seconds']:.2f} -> "
                  f"{new['points'] / new['c']['seconds']:.2f} points/s); special points: "
                  f"{matched} matched, {unmatched} unmatched, largest relative location "
                  f"difference {worst:.1e}")
        print(f"  monodromy fallbacks (default path) {new['c'].get('monodromy_fallbacks', 0)}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
