"""``gearbif classify`` and ``gearbif lyapunov``: regime and exponents of one operating point."""

from __future__ import annotations

import argparse
import math
import os
import sys

from gearbif.cli.condensing import add_condense_option, with_condensation
from gearbif.cli.cmd_simulate import (RTOL_HELP, TORQUE_HELP, check_coordinate_option,
                                      positive_frequency)
from gearbif.integrate.result import FailedRunError

_CASE_HELP = "a built-in case name (see 'gearbif cases') or a TOML case file"


def register(subparsers) -> None:
    from gearbif.analysis.verdict_options import VerdictOptions

    d = VerdictOptions()
    p = subparsers.add_parser(
        "classify", help="the regime verdict of one operating point",
        description="The verdict pipeline: a transient from the static equilibrium, Newton "
                    "shooting for periodic orbits (a converged orbit with every Floquet "
                    "multiplier inside the unit circle is the proof of a periodic regime), "
                    "then blocks of evidence (largest Lyapunov exponent with its error, "
                    "stroboscopic section, 0-1 test) until the sign of the exponent is resolved "
                    "or the budget ends; then the spectrum and the sun bearing imbalance. The "
                    "verdict is periodic (period k), quasiperiodic, chaotic, not_settled or "
                    "undetermined (with the reason), with the symmetry beside it.")
    p.add_argument("case", metavar="CASE", help=_CASE_HELP)
    add_condense_option(p)
    p.add_argument("--mesh-frequency", type=float, required=True, metavar="HZ",
                   help="mesh frequency f_m [Hz]")
    p.add_argument("--torque", type=float, metavar="NM", help=TORQUE_HELP)
    p.add_argument("--transient", type=int, default=d.transient_periods, metavar="N",
                   help=f"mesh periods integrated first, from the static equilibrium "
                        f"(default {d.transient_periods})")
    p.add_argument("--early-orbit", type=int, default=d.early_orbit_periods, metavar="N",
                   help=f"the transient runs in blocks of N mesh periods; once a block repeats "
                        f"with a period to 1e-3 of the state scale, a stable periodic orbit "
                        f"proven there ends it (default {d.early_orbit_periods}; 0: always "
                        f"the whole transient)")
    p.add_argument("--max-periods", type=int, default=d.max_periods, metavar="N",
                   help=f"budget of mesh periods for the evidence after the transient "
                        f"(default {d.max_periods}); when it ends unresolved the verdict is "
                        f"'undetermined' with the reason")
    p.add_argument("--record-periods", type=int, default=d.record_periods, metavar="N",
                   help=f"mesh periods recorded at the end for the spectrum, the imbalance and "
                        f"the figures (default {d.record_periods})")
    p.add_argument("--samples-per-period", type=int, default=d.samples_per_period, metavar="N",
                   help=f"samples per mesh period of the record (default {d.samples_per_period})")
    p.add_argument("--rtol", type=float, default=d.rtol, metavar="X",
                   help=RTOL_HELP)
    p.add_argument("--method", default=d.method, choices=("dop853", "dp5"),
                   help=f"integrator (default {d.method})")
    p.add_argument("--no-shooting", action="store_true",
                   help="do not look for periodic orbits by shooting (evidence from the "
                        "trajectory only)")
    p.add_argument("--coordinate", default="sun.u", metavar="NAME",
                   help="coordinate of the figures (default sun.u = sun rotation x base "
                        "radius [m])")
    p.add_argument("--json", action="store_true", help="print the verdict as JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--plot", metavar="DIR",
                   help="folder for time history, spectrum, phase portrait, Poincare section "
                        "and bearing force orbit PNGs")
    p.set_defaults(handler=run_classify)

    q = subparsers.add_parser(
        "lyapunov", help="Lyapunov exponents of one operating point",
        description="Benettin/QR Lyapunov exponents [1/s] of the steady state (contact events "
                    "and saltation handled as in simulation).")
    q.add_argument("case", metavar="CASE", help=_CASE_HELP)
    add_condense_option(q)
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


def verdict_options_from(args: argparse.Namespace):
    """VerdictOptions from the classify options, errors naming the option."""
    from gearbif.analysis.verdict_options import VerdictOptions
    from gearbif.model.case import CaseError
    from gearbif.model.limits import check_rtol

    for flag, value, least in (("--transient", args.transient, 0),
                               ("--early-orbit", args.early_orbit, 0),
                               ("--max-periods", args.max_periods, 0),
                               ("--record-periods", args.record_periods, 1),
                               ("--samples-per-period", args.samples_per_period, 4)):
        _check_count(flag, value, least)
    check_rtol(args.rtol, "--rtol")
    if args.torque is not None and not math.isfinite(args.torque):
        raise CaseError(f"--torque: must be a finite number of N m, got {args.torque}")
    return VerdictOptions(transient_periods=args.transient, max_periods=args.max_periods,
                          early_orbit_periods=args.early_orbit,
                          record_periods=args.record_periods,
                          samples_per_period=args.samples_per_period, rtol=args.rtol,
                          method=args.method, shooting=not args.no_shooting)


def _progress(enabled: bool, total: int):
    """A tqdm bar over the evidence budget (stderr), or None."""
    if not enabled:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, unit="period", desc="verdict", file=sys.stderr, leave=False)

    def update(used, budget, text):
        bar.set_postfix_str(text)
        bar.update(max(int(used) - bar.n, 0))
    return bar, update


def format_verdict(v) -> str:
    """The text report of a verdict (``gearbif classify`` without --json)."""
    p = v.point
    lines = [f"case {p.get('case')}: f_m = {p.get('mesh_frequency_hz'):g} Hz, "
             f"T = {p.get('torque'):g} N m",
             f"verdict: {v.label} (confidence {v.confidence:.2f}, rule {v.rule})"]
    lines += [f"  because: {r}" for r in v.reasons]
    lines += [f"  but: {c}" for c in v.contradictions]
    lam = v.lyapunov
    if lam is not None:
        lines.append(f"largest Lyapunov exponent: {lam.exponent:.4g} +- {lam.error:.2g} 1/s "
                     f"({lam.per_period:.3g} per mesh period) over {lam.periods} periods")
    if v.orbit is not None:
        lines.append(f"periodic orbit: period {v.orbit.period}, max |mu| = "
                     f"{v.orbit.max_multiplier:.6f}")
    m = v.measures
    if m.get("imbalance_relative") is not None and v.symmetry != "not applicable":
        lines.append(f"sun bearing imbalance: {m['imbalance_rms']:.4g} N RMS "
                     f"({m['imbalance_relative']:.3g} of the nominal mesh force "
                     f"{m['nominal_mesh_force']:.4g} N), symmetry index {m['symmetry_index']:.2e}")
    b = v.budget
    lines.append(f"cost: {b['periods']} mesh periods integrated ({b['tangent_periods']} with "
                 f"the tangent vector), {b['shooting_attempts']} shooting attempt(s), "
                 f"{b['wall_seconds']:.1f} s")
    return "\n".join(lines) + "\n"


def run_classify(args: argparse.Namespace) -> int:
    from gearbif.analysis.verdict import classify_operating_point
    from gearbif.cli.outputs import check_output_folder
    from gearbif.io.results import dumps_json
    from gearbif.model.casefile import load_case
    from gearbif.model.gear_model import build_model

    f = positive_frequency("--mesh-frequency", args.mesh_frequency)
    opts = verdict_options_from(args)
    check_output_folder("--plot", args.plot)
    model = build_model(with_condensation(load_case(args.case), args))
    check_coordinate_option(model, args.coordinate)
    bar, update = _progress(not args.no_progress and sys.stderr.isatty(), opts.max_periods)
    try:
        verdict = classify_operating_point(model, f, torque=args.torque, options=opts,
                                           progress=update)
    finally:
        if bar is not None:
            bar.close()
    rec = verdict.to_dict()
    if args.plot and verdict.record is not None and verdict.record.success:
        rec["plots"] = save_classify_plots(model, verdict.record, args.plot, args.coordinate)
    if args.json:
        sys.stdout.write(dumps_json(rec))
    else:
        sys.stdout.write(format_verdict(verdict))
    if verdict.status != "ok":
        raise FailedRunError(f"classify: {verdict.status}"
                             + (f"; not written: {args.plot}" if args.plot and "plots" not in rec else ""))
    return 0


def save_classify_plots(model, sim, folder: str, coordinate: str) -> list[str]:
    from gearbif import plotting
    from gearbif.analysis.imbalance import imbalance
    from gearbif.plotting.imbalance import plot_bearing_orbit

    os.makedirs(folder, exist_ok=True)
    figs = {"time_history": plotting.plot_time_history(sim, coordinate),
            "spectrum": plotting.plot_spectrum(sim, coordinate),
            "phase_portrait": plotting.plot_phase_portrait(sim, coordinate),
            "poincare": plotting.plot_poincare(sim, coordinate)}
    imb = imbalance(sim, model)
    if imb.status == "ok":
        figs["imbalance_orbit"] = plot_bearing_orbit(imb, "sun")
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
    model = build_model(with_condensation(load_case(args.case), args))
    if args.exponents is not None and args.exponents > 2 * model.n:
        raise CaseError(f"--exponents: at most {2 * model.n} for this case (2 x free coordinates)")
    if args.exponents != 1:     # several exponents: the matrix path's kernels, not the verdicts'
        from gearbif.kernels.gear_integrate import compile_while_waiting
        compile_while_waiting("jacobian_product", "lyapunov_spectrum")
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
