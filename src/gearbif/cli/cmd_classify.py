"""``gearbif classify`` and ``gearbif lyapunov``: regime and exponents of one operating point."""

from __future__ import annotations

import argparse
import os
import sys

from gearbif.cli.cmd_simulate import (RTOL_HELP, TORQUE_HELP, add_integration_options,
                                      check_coordinate_option, options_from, positive_frequency)
from gearbif.integrate.result import FailedRunError

_CASE_HELP = "a built-in case name (see 'gearbif cases') or a TOML case file"
MIN_CLASSIFY_PERIODS = 3
"""The classifier needs at least three stroboscopic samples (one per recorded mesh period)."""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "classify", help="classify the regime of one operating point",
        description="Simulate to the steady state, compute the largest Lyapunov exponent, the "
                    "stroboscopic section, the spectrum, the 0-1 test and the sun bearing "
                    "imbalance, and classify the regime: periodic (with its period), "
                    "quasiperiodic, chaotic or not_settled.")
    p.add_argument("case", metavar="CASE", help=_CASE_HELP)
    p.add_argument("--mesh-frequency", type=float, required=True, metavar="HZ",
                   help="mesh frequency f_m [Hz]")
    add_integration_options(p, transient=950, periods=100)
    p.add_argument("--lyapunov-periods", type=int, default=200, metavar="N",
                   help="mesh periods averaged for the largest exponent (default %(default)s; "
                        "0: skip)")
    p.add_argument("--json", action="store_true", help="print the record as JSON")
    p.add_argument("--plot", metavar="DIR",
                   help="folder for time history, spectrum, phase portrait, Poincare section "
                        "and bearing force orbit PNGs")
    p.set_defaults(handler=run_classify)

    q = subparsers.add_parser(
        "lyapunov", help="Lyapunov exponents of one operating point",
        description="Benettin/QR Lyapunov exponents [1/s] of the steady state (contact events "
                    "and saltation handled as in simulation).")
    q.add_argument("case", metavar="CASE", help=_CASE_HELP)
    q.add_argument("--mesh-frequency", type=float, required=True, metavar="HZ",
                   help="mesh frequency f_m [Hz]")
    q.add_argument("--torque", type=float, metavar="NM", help=TORQUE_HELP)
    q.add_argument("--exponents", type=int, default=None, metavar="M",
                   help="number of exponents computed (default: all 2n, n the free coordinates)")
    q.add_argument("--transient", type=int, default=500, metavar="N",
                   help="mesh periods integrated and discarded before the averaging "
                        "(default %(default)s)")
    q.add_argument("--periods", type=int, default=200, metavar="N",
                   help="mesh periods averaged (default %(default)s)")
    q.add_argument("--rtol", type=float, default=1e-8, metavar="X", help=RTOL_HELP)
    q.add_argument("--json", action="store_true", help="print the exponents as JSON")
    q.set_defaults(handler=run_lyapunov)


def _check_count(flag, value, least):
    from gearbif.model.case import CaseError

    if value is not None and value < least:
        raise CaseError(f"{flag}: must be an integer >= {least}, got {value}")


def run_classify(args: argparse.Namespace) -> int:
    from gearbif.analysis.operating_point import classify_operating_point
    from gearbif.cli.outputs import check_output_folder
    from gearbif.io.results import dumps_json
    from gearbif.model.casefile import load_case
    from gearbif.model.gear_model import build_model

    f = positive_frequency("--mesh-frequency", args.mesh_frequency)
    _check_count("--lyapunov-periods", args.lyapunov_periods, 0)
    _check_count("--periods", args.periods, MIN_CLASSIFY_PERIODS)
    opts = options_from(args)
    check_output_folder("--plot", args.plot)
    model = build_model(load_case(args.case))
    check_coordinate_option(model, args.coordinate)
    point = classify_operating_point(model, f, torque=args.torque, options=opts,
                                     lyapunov_periods=args.lyapunov_periods)
    rec = point.to_dict()
    if args.plot and point.simulation.success:
        rec["plots"] = save_classify_plots(point, args.plot, args.coordinate)
    if args.json:
        sys.stdout.write(dumps_json(rec))
    else:
        lam = rec["largest_lyapunov"]
        lines = [f"case {rec['case']}: f_m = {f:g} Hz, T = {rec['torque']:g} N m",
                 f"regime: {rec['regime']}" + (f" (period {rec['period']})" if rec["period"] else "")
                 + f", confidence {rec['confidence']:.2f}",
                 "largest Lyapunov exponent: " + ("n/a" if lam is None else
                 f"{lam:.4g} 1/s ({rec['largest_lyapunov_per_period']:.3g} per mesh period)"),
                 "sun bearing imbalance RMS: " + ("n/a" if rec["imbalance_force_rms"] is None else
                 f"{rec['imbalance_force_rms']:.4g} N ({rec['imbalance_force_rms_relative']:.2%} "
                 f"of the nominal mesh force), symmetry index {rec['symmetry_index']:.2e}")]
        lines += [f"  rule: {r}" for r in rec["rules"]]
        sys.stdout.write("\n".join(lines) + "\n")
    if point.status != "ok":
        raise FailedRunError(f"classify: {point.status}"
                             + (f"; not written: {args.plot}" if args.plot and "plots" not in rec else ""))
    return 0


def save_classify_plots(point, folder: str, coordinate: str) -> list[str]:
    from gearbif import plotting
    from gearbif.plotting.imbalance import plot_bearing_orbit

    os.makedirs(folder, exist_ok=True)
    sim = point.simulation
    figs = {"time_history": plotting.plot_time_history(sim, coordinate),
            "spectrum": plotting.plot_spectrum(sim, coordinate),
            "phase_portrait": plotting.plot_phase_portrait(sim, coordinate),
            "poincare": plotting.plot_poincare(sim, coordinate)}
    if point.imbalance is not None and point.imbalance.status == "ok":
        figs["imbalance_orbit"] = plot_bearing_orbit(point.imbalance, "sun")
    out = []
    for name, fig in figs.items():
        path = os.path.join(folder, f"{name}.png")
        fig.savefig(path)
        out.append(path)
    return out


def run_lyapunov(args: argparse.Namespace) -> int:
    from gearbif.analysis.lyapunov import gear_lyapunov
    from gearbif.io.results import dumps_json
    from gearbif.model.case import CaseError
    from gearbif.model.casefile import load_case
    from gearbif.model.gear_model import build_model
    from gearbif.model.limits import check_rtol, check_torque

    f = positive_frequency("--mesh-frequency", args.mesh_frequency)
    _check_count("--exponents", args.exponents, 1)
    _check_count("--transient", args.transient, 0)
    _check_count("--periods", args.periods, 1)
    check_rtol(args.rtol, "--rtol")
    if args.torque is not None:
        check_torque(args.torque, "--torque")
    model = build_model(load_case(args.case))
    if args.exponents is not None and args.exponents > 2 * model.n:
        raise CaseError(f"--exponents: at most {2 * model.n} for this case (2 x free coordinates)")
    res = gear_lyapunov(model, f, torque=args.torque, m=args.exponents,
                        transient_periods=args.transient, periods=args.periods, rtol=args.rtol)
    rec = {"case": model.case.name, "mesh_frequency_hz": f,
           "torque": model.case.sun_torque if args.torque is None else args.torque,
           "status": res.status, "exponents": [float(x) for x in res.exponents],
           "errors": [float(x) for x in res.error],
           "exponents_per_period": [float(x) / f for x in res.exponents],
           "unit": "1/s", "periods": args.periods, "transient_periods": args.transient,
           "counters": res.counters}
    if args.json:
        sys.stdout.write(dumps_json(rec))
    else:
        sys.stdout.write(
            f"case {rec['case']}: f_m = {f:g} Hz, T = {rec['torque']:g} N m, status {res.status}\n"
            f"averaged over {args.periods} mesh periods ({args.periods / f:.4g} s) after "
            f"{args.transient} transient periods\n" + "\n".join(
            f"  lambda_{i + 1} = {x:+.5g} 1/s  (+- {e:.2g})" for i, (x, e) in
            enumerate(zip(rec["exponents"], rec["errors"]))) + "\n")
    if not res.success:
        raise FailedRunError(f"lyapunov: {res.status}")
    return 0
