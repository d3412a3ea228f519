"""Steady-state response benchmark: gearbif's dp5 against scipy and numbalsoda at equal accuracy.

Problem: the full 18-DOF model (``masoumi2015-translational``) from its static
equilibrium over N mesh periods (the paper's 950 transient + 50 recorded =
1000), at one mesh frequency with contact loss and one without.

Method (every number is measured in this run):

1. Reference: dp5 at rtol 1e-12 over [0, N]; cross-checked against numbalsoda's
   DOP853 at 1e-13 (at N and at N_scan) and against scipy Radau at 1e-10 over a
   short span on the attractor. Their largest disagreement is the error floor:
   errors below ~2x the floor cannot be resolved (targets are raised to it).
2. Error of a run: ``max(|dz|/|z_ref|, |dz'|/|z'_ref|)`` (infinity norms) of the
   kernel state at the end of the run against the reference.
3. Tolerance scan (rtol = 1e-4 ... 1e-12 in half decades, atol tied to rtol as
   gearbif's default): every integrator over [0, N_scan] (default 100) from the
   static equilibrium; Radau (too slow for that) over K periods on the attractor
   (from the reference state at N), where dp5 is scanned too. The targets are
   dp5's errors at rtol 1e-6 and 1e-9 on the same span; an integrator is matched
   at the loosest rtol whose error, and that of every tighter scanned rtol, is at
   or below the target.
4. Timed runs at the matched tolerances over [0, N] from the static equilibrium
   (runs under 1 s repeated 3x, fastest kept; error at N reported as a check).
   Radau's time is EXTRAPOLATED as N/K times its K-period run on the attractor,
   scipy's solve_ivp LSODA's as N/N_scan times its scan run (the same
   extrapolations of dp5 are reported next to dp5's measured time). Times are
   process CPU seconds (robust to a loaded machine), BLAS on one thread.
5. Throughput of dp5 against the RHS-evaluation bound (RHS cost from a jitted
   loop x RHS evaluations), and a 2-process parallel efficiency.

Run ``python benchmarks/run_all.py`` (``--periods 100`` for a quick look;
``--save`` writes ``benchmarks/results/steady_state.json``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")      # one core: BLAS inside Radau/LSODA single-threaded

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import integrators as I  # noqa: E402

CASE = "masoumi2015-translational"
LADDER = [10.0 ** (-e) for e in np.arange(4.0, 12.01, 0.5)]
EXTRAPOLATED = ("Radau",)          # scanned and timed on K periods of the attractor
EXTRAPOLATED_SCAN = ("LSODA",)     # solve_ivp LSODA: timed on the [0, N_scan] scan run
SLOW_SCAN_LIMIT = 150.0      # s: stop scanning an integrator after a run this long


CONDENSE_ABOVE_HZ = None   # --condense-above: every integrator runs the condensed model


def _model(condensed=True):
    from gearbif.integrate.simulate import as_model
    from gearbif.model.casefile import load_case

    return as_model(load_case(CASE).with_(condense_above_hz=CONDENSE_ABOVE_HZ if condensed
                                          else None))


def condensation_model_error(model, f_hz, N, y_ref):
    """End state of the condensed model against the full one's (both dp5 at 1e-12, same start)."""
    from gearbif.integrate.flow import gear_flow

    full = _model(condensed=False)
    fprob = I.Problem(full, f_hz)
    fl = gear_flow(full, fprob.args, fprob.y0, 0.0, N, rtol=1e-12, atol=fprob.atol(1e-12))
    nf = full.n
    keep = np.asarray(model.state_index)
    return I.state_error(y_ref, np.concatenate([fl.y_end[:nf][keep], fl.y_end[nf:][keep]]))


def _log(msg):
    print(msg, flush=True)


def scan(prob, names, y_start, tau0, tau1, y_ref, floor, label):
    """Errors at tau1 (from y_start at tau0) for every integrator over the rtol ladder."""
    out = {}
    for name in names:
        rows = []
        for rtol in LADDER:
            if name == "Radau" and rtol < 1e-10:
                break
            y, sec, info = I.run(name, prob, y_start, tau0, tau1, rtol)
            err = I.state_error(y, y_ref) if info.get("ok", True) else float("inf")
            rows.append({"rtol": rtol, "error": err, "seconds": sec, **info})
            _log(f"  scan[{label}] {name:9s} rtol={rtol:.1e} err={err:.2e} t={sec:.3f}s")
            if sec > SLOW_SCAN_LIMIT or (name != "dp5" and err <= 2.0 * floor):
                break
        out[name] = rows
    return out


def matched(rows, target):
    """Loosest scanned rtol whose error, and that of every tighter scanned rtol, is <= target."""
    best = None
    for r in reversed(rows):
        if r["error"] <= target:
            best = r
        else:
            break
    return best


def timed(name, prob, y0, tau0, tau1, rtol, repeat_below=1.0, repeats=3):
    """Run; short runs are repeated and the fastest time kept."""
    y, sec, info = I.run(name, prob, y0, tau0, tau1, rtol)
    k = 1
    while sec < repeat_below and k < repeats:
        _, s2, _ = I.run(name, prob, y0, tau0, tau1, rtol)
        sec = min(sec, s2)
        k += 1
    return y, sec, info


def bench_frequency(f_hz, names, N, N_scan, K_radau):
    from gearbif.integrate import simulate
    from gearbif.integrate.flow import gear_flow

    model = _model()
    prob = I.Problem(model, f_hz)
    _log(f"\n== {CASE}, f_m = {f_hz:g} Hz, N = {N:g} periods, scan over [0, {N_scan:g}], "
         f"Radau on the attractor over {K_radau:g} ==")
    t = time.perf_counter()
    prob.scipy_callables()
    if any(n.startswith("nb-") for n in names):
        prob.cfunc_address()
    I.run("dp5", prob, prob.y0, 0.0, 1.0, 1e-6)
    _log(f"  compiled the baselines' callables in {time.perf_counter() - t:.1f}s (not timed)")

    # 1. reference over [0, N] (sampled at N_scan too)
    t = time.perf_counter()
    fl = gear_flow(model, prob.args, prob.y0, 0.0, N, rtol=1e-12, atol=prob.atol(1e-12),
                   tau_out=np.array([N_scan]), max_events=0)
    t_ref = time.perf_counter() - t
    y_ref, y_ref_scan = fl.y_end, fl.y_out[0]
    _log(f"  reference dp5 rtol=1e-12 over [0, {N:g}]: {t_ref:.1f}s, {int(fl.counters[2])} steps")
    floors = {}
    if I.have_numbalsoda():
        y_x, _, _ = I.run("nb-dop853", prob, prob.y0, 0.0, N, 1e-13)
        floors["dp5(1e-12) vs nb-dop853(1e-13) at N"] = I.state_error(y_x, y_ref)
        y_x, _, _ = I.run("nb-dop853", prob, prob.y0, 0.0, N_scan, 1e-13)
        floors["dp5(1e-12) vs nb-dop853(1e-13) at N_scan"] = I.state_error(y_x, y_ref_scan)
    y_ref_K, _, _ = I.run("dp5", prob, y_ref, N, N + K_radau, 1e-12)
    y_rc, _, _ = I.run("Radau", prob, y_ref, N, N + K_radau, 1e-10)
    floors[f"dp5(1e-12) vs Radau(1e-10) on the attractor over {K_radau:g}"] = I.state_error(y_rc, y_ref_K)
    for k, v in floors.items():
        _log(f"  floor: {k}: {v:.2e}")
    floor = max(floors.values())
    model_error = None
    if model.condensation is not None:
        model_error = condensation_model_error(model, f_hz, N, y_ref)
        _log(f"  {model.condensation.summary()}")
        _log(f"  condensed against the full model at N (both dp5 at rtol 1e-12): state error "
             f"{model_error:.2e} (the reduction's own error; every integrator below runs the "
             f"condensed model)")
    res = simulate(model, f_hz, transient_periods=0, periods=10, rtol=1e-10,
                   initial_state=model.from_kernel_state(y_ref, f_hz))
    sep = max(v["separated"] + v["back"] for v in res.contact_fractions().values())
    _log(f"  attractor: {len(res.events)} contact events in 10 periods, max loss fraction {sep:.3f}, "
         f"rms sun.u {res.rms():.6e} m")

    # 2. tolerance scans
    fast = [n for n in names if n not in EXTRAPOLATED]
    slow = [n for n in names if n in EXTRAPOLATED]
    rows = scan(prob, fast, prob.y0, 0.0, N_scan, y_ref_scan, floor, f"0-{N_scan:g}")
    rows_att = scan(prob, ["dp5"] + slow, y_ref, N, N + K_radau, y_ref_K, floor, "attractor")
    out = {"mesh_frequency_hz": f_hz, "contact_events_per_10_periods": len(res.events),
           "max_contact_loss_fraction": sep, "reference_seconds": t_ref, "floors": floors,
           "floor": floor, "scan": rows, "scan_attractor": rows_att, "targets": [],
           "condensation": None if model.condensation is None else
           {**model.condensation.to_dict(), "state_error_vs_full": model_error}}

    # 3. matched tolerances and timed runs over [0, N]
    for rtol_target in (1e-6, 1e-9):
        def dp5_err(rws):
            return next(r for r in rws["dp5"] if abs(np.log10(r["rtol"] / rtol_target)) < 1e-9)
        d_scan, d_att = dp5_err(rows), dp5_err(rows_att)
        target = max(d_scan["error"], 2.0 * floor)
        target_att = max(d_att["error"], 2.0 * floor)
        entry = {"dp5_rtol": rtol_target, "target_error": target,
                 "target_error_attractor": target_att, "runs": {}}
        _log(f"  -- accuracy of dp5 at rtol {rtol_target:.0e}: error {d_scan['error']:.2e} over "
             f"[0, {N_scan:g}] (target {target:.2e}), {d_att['error']:.2e} on the attractor "
             f"(target {target_att:.2e})")
        for name in names:
            rws, tgt = (rows_att, target_att) if name in slow else (rows, target)
            m = matched(rws[name], tgt)
            if m is None:
                best = min(rws[name], key=lambda r: r["error"])
                entry["runs"][name] = {"reached": False, "best_error": best["error"],
                                       "best_rtol": best["rtol"]}
                _log(f"     {name:9s} does not reach the target (best {best['error']:.2e} at "
                     f"rtol {best['rtol']:.1e})")
                continue
            rtol = m["rtol"]
            if name in EXTRAPOLATED_SCAN:
                sec = m["seconds"] * N / N_scan
                run = {"reached": True, "rtol": rtol, "seconds": sec, "scan_error": m["error"],
                       "error_at_N": None, "extrapolated_from_periods": N_scan,
                       "extrapolated_from": f"the [0, {N_scan:g}] run"}
            elif name in slow:
                sec = m["seconds"] * N / K_radau
                run = {"reached": True, "rtol": rtol, "seconds": sec, "scan_error": m["error"],
                       "error_at_N": None, "extrapolated_from_periods": K_radau,
                       "extrapolated_from": f"{K_radau:g} periods on the attractor"}
            else:
                y, sec, info = timed(name, prob, prob.y0, 0.0, N, rtol)
                run = {"reached": True, "rtol": rtol, "seconds": sec, "scan_error": m["error"],
                       "error_at_N": I.state_error(y, y_ref), **info}
            entry["runs"][name] = run
            eN = run["error_at_N"]
            _log(f"     {name:9s} rtol={rtol:.1e} scan err={m['error']:.2e} "
                 f"err@N={'-' if eN is None else f'{eN:.2e}'} time({N:g})={sec:.2f}s"
                 + (f" [EXTRAPOLATED from {run['extrapolated_from']}]"
                    if "extrapolated_from" in run else ""))
        # dp5 at exactly the nominal rtol as well (the matched run may be looser when the
        # target is raised to the floor)
        if entry["runs"]["dp5"].get("rtol") != rtol_target:
            y, sec, info = timed("dp5", prob, prob.y0, 0.0, N, rtol_target)
            entry["dp5_nominal"] = {"rtol": rtol_target, "seconds": sec,
                                    "error_at_N": I.state_error(y, y_ref), **info}
            _log(f"     dp5 at rtol {rtol_target:.0e} itself: err@N={entry['dp5_nominal']['error_at_N']:.2e} "
                 f"time({N:g})={sec:.2f}s")
        t_dp5 = entry["runs"]["dp5"]["seconds"]
        # the same extrapolation applied to dp5 (checks the extrapolation)
        entry["dp5_extrapolated_like_radau_seconds"] = d_att["seconds"] * N / K_radau
        entry["dp5_extrapolated_like_lsoda_seconds"] = d_scan["seconds"] * N / N_scan
        _log(f"     (dp5 extrapolated the same ways: {entry['dp5_extrapolated_like_radau_seconds']:.2f}s "
             f"from the attractor, {entry['dp5_extrapolated_like_lsoda_seconds']:.2f}s from [0, "
             f"{N_scan:g}]; measured {entry['runs']['dp5']['seconds']:.2f}s)")
        for name, run in entry["runs"].items():
            if run.get("reached"):
                run["ratio_vs_dp5"] = run["seconds"] / t_dp5
        out["targets"].append(entry)

    # 4. throughput against the RHS bound (dp5 runs at the two accuracies)
    t_rhs, t_ev = I.rhs_cost(prob, y_ref)
    out["rhs_seconds"] = t_rhs
    out["event_function_seconds"] = t_ev
    out["throughput"] = []
    for entry in out["targets"]:
        r = entry["runs"]["dp5"]
        bound = r["nfev"] * t_rhs
        per_step = (r["seconds"] - bound) / r["steps"]
        out["throughput"].append({
            "rtol": r["rtol"], "periods_per_second": N / r["seconds"],
            "rhs_per_period": r["nfev"] / N, "steps_per_period": r["steps"] / N,
            "rhs_bound_seconds": bound, "fraction_of_time_in_rhs": bound / r["seconds"],
            "non_rhs_seconds_per_step": per_step})
        _log(f"  throughput dp5 rtol {r['rtol']:.1e}: {N / r['seconds']:.1f} periods/s, "
             f"{r['steps'] / N:.0f} steps and {r['nfev'] / N:.0f} RHS per period; RHS "
             f"{t_rhs * 1e9:.0f} ns (event functions {t_ev * 1e9:.0f} ns) -> RHS bound "
             f"{bound:.2f}s of {r['seconds']:.2f}s ({100 * bound / r['seconds']:.0f}% in the RHS), "
             f"{per_step * 1e9:.0f} ns/step outside the RHS")
    return out


def _worker(args):
    f_hz, N, rtol = args
    from gearbif.integrate.flow import default_atol, gear_flow

    model = _model()
    a = model.args(f_hz)
    y0 = model.equilibrium_state()
    gear_flow(model, a, y0, 0.0, 1.0, rtol=rtol, atol=default_atol(model, rtol), max_events=0)
    if N == 0:
        return 0.0, 0.0
    t = I.clock()
    gear_flow(model, a, y0, 0.0, float(N), rtol=rtol, atol=default_atol(model, rtol), max_events=0)
    return I.since(t)


def parallel_efficiency(f_hz, N, rtol=1e-8):
    """Two independent dp5 runs: sequential in this process vs two worker processes."""
    seq0 = time.perf_counter()
    _worker((f_hz, N, rtol))
    _worker((f_hz, N, rtol))
    seq = time.perf_counter() - seq0
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        pool.map(_worker, [(f_hz, 0, rtol)] * 2)          # load the compiled kernels
        par0 = time.perf_counter()
        inner = pool.map(_worker, [(f_hz, N, rtol)] * 2)
        par = time.perf_counter() - par0
    eff = seq / (2.0 * par)
    load = os.getloadavg()
    _log(f"\n== parallel: 2 x dp5 rtol {rtol:.0e}, {N:g} periods at {f_hz:g} Hz: sequential "
         f"{seq:.2f}s wall, 2 processes {par:.2f}s wall (per process CPU "
         f"{inner[0][0]:.2f}/{inner[1][0]:.2f}s, wall {inner[0][1]:.2f}/{inner[1][1]:.2f}s) -> "
         f"speed-up {seq / par:.2f}, efficiency {100 * eff:.0f}% (load average {load[0]:.1f} "
         f"on {os.cpu_count()} cores)")
    return {"mesh_frequency_hz": f_hz, "periods": N, "rtol": rtol, "sequential_wall_seconds": seq,
            "parallel_wall_seconds": par, "per_process_cpu_wall_seconds": inner,
            "speedup": seq / par, "efficiency": eff, "cpu_count": os.cpu_count(),
            "load_average": load}


def print_table(results):
    _log(f"\n== summary: CPU seconds for N = {results['periods']:g} periods; ratio = time / dp5 "
         "time at equal accuracy ==")
    for fr in results["frequencies"]:
        _log(f"\nf_m = {fr['mesh_frequency_hz']:g} Hz (contact events per 10 periods: "
             f"{fr['contact_events_per_10_periods']}), error floor {fr['floor']:.1e}")
        for entry in fr["targets"]:
            _log(f"  accuracy of dp5 at rtol {entry['dp5_rtol']:.0e} (target error "
                 f"{entry['target_error']:.1e})")
            _log(f"    {'integrator':10s} {'rtol':>8s} {'err(scan)':>10s} {'err(N)':>10s} "
                 f"{'time [s]':>10s} {'ratio':>8s}")
            for name, r in entry["runs"].items():
                if not r.get("reached"):
                    best = "not reached, best " + format(r["best_error"], ".1e")
                    _log(f"    {name:10s} {'-':>8s} {best:>31s}")
                    continue
                eN = "extrap." if r["error_at_N"] is None else f"{r['error_at_N']:.1e}"
                tag = f"  (EXTRAPOLATED from {r['extrapolated_from']})" \
                    if "extrapolated_from" in r else ""
                _log(f"    {name:10s} {r['rtol']:8.1e} {r['scan_error']:10.1e} {eN:>10s} "
                     f"{r['seconds']:10.2f} {r['ratio_vs_dp5']:8.1f}{tag}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--periods", type=int, default=1000, help="N mesh periods (reported: 1000)")
    p.add_argument("--scan-periods", type=int, default=100,
                   help="tolerance scan over [0, min(N, this)] from the static equilibrium")
    p.add_argument("--radau-periods", type=int, default=5,
                   help="Radau's scan and timing span on the attractor (extrapolated to N)")
    p.add_argument("--freqs", type=float, nargs="+", default=[2100.0, 1500.0],
                   help="mesh frequencies [Hz] (default: 2100 with contact loss, 1500 without)")
    p.add_argument("--integrators", nargs="+", default=None, choices=I.ALL)
    p.add_argument("--save", action="store_true", help="write benchmarks/results/steady_state.json")
    p.add_argument("--no-parallel", action="store_true")
    p.add_argument("--condense-above", type=float, default=None, metavar="HZ",
                   help="run every integrator on the model condensed above HZ (e.g. 1e5: the "
                        "ring rotation); the condensation's own error is printed")
    a = p.parse_args(argv)
    global CONDENSE_ABOVE_HZ
    CONDENSE_ABOVE_HZ = a.condense_above
    names = a.integrators or [n for n in I.ALL if I.have_numbalsoda() or not n.startswith("nb-")]
    if "dp5" not in names:
        names = ["dp5"] + names
    import gearbif
    import numba
    import scipy

    results = {"case": CASE, "condense_above_hz": a.condense_above, "periods": a.periods, "scan_periods": min(a.scan_periods, a.periods),
               "radau_periods": a.radau_periods,
               "ladder": LADDER, "integrators": names,
               "versions": {"gearbif": getattr(gearbif, "__version__", "?"), "numpy": np.__version__,
                            "scipy": scipy.__version__, "numba": numba.__version__,
                            "python": platform.python_version()},
               "machine": {"cpu_count": os.cpu_count(), "processor": platform.processor(),
                           "platform": platform.platform()},
               "frequencies": []}
    wall = time.perf_counter()
    results["load_average_start"] = os.getloadavg()
    for f in a.freqs:
        results["frequencies"].append(
            bench_frequency(f, names, float(a.periods), float(min(a.scan_periods, a.periods)),
                            float(a.radau_periods)))
    if not a.no_parallel:
        results["parallel"] = parallel_efficiency(a.freqs[0], a.periods)
    results["wall_seconds"] = time.perf_counter() - wall
    results["load_average_end"] = os.getloadavg()
    print_table(results)
    if a.save:
        d = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
        os.makedirs(d, exist_ok=True)
        path = os.path.join(d, "steady_state.json" if a.condense_above is None else
                            f"steady_state_condensed_{a.condense_above:g}Hz.json")
        with open(path, "w") as fh:
            json.dump(results, fh, indent=1, default=float)
        _log(f"\nwrote {path}")
    return results


if __name__ == "__main__":
    main()
