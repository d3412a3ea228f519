"""``gearbif simulate CASE --mesh-frequency HZ``: one steady-state simulation.

Prints a summary (or ``--json``), optionally saves the result (``--out``:
``.json`` for the summary, anything else the NPZ result file of
docs/FILE_FORMAT.md) and plots (``--plot``: a ``.png`` file for the 2x2
overview, otherwise a folder that receives one PNG per plot), and says what it
wrote: a last line ``written: FILE, ...``, or with ``--json`` the key
``written`` (the list of files) of the printed object.

A simulation that fails (``--max-steps`` reached, step too small, diverged)
prints its summary with the status, writes the JSON summary if asked (it
records the failure) but no NPZ result file and no plots, and ends with one
line ``gearbif: failed: ...`` on stderr and exit status 3.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

from gearbif.cli.condensing import add_condense_option, with_condensation
from gearbif.integrate.result import FailedRunError, SimulationOptions
from gearbif.model.case import CaseError
from gearbif.model.limits import check_rtol, check_torque

_CASE_HELP = "a built-in case name (see 'gearbif cases') or a TOML case file"
TORQUE_HELP = "sun torque [N m], >= 0 (default: the case's load.sun_torque)"
RTOL_HELP = "relative tolerance of the integrator, dimensionless (default %(default)g)"
WORKERS_HELP = ("processes computing at once (default: the cores available; 1: in this process, "
                "no worker processes)")
METHODS = ("dop853", "dp5", "transition", "Radau", "LSODA", "BDF", "RK45", "DOP853", "RK23")


def add_integration_options(parser: argparse.ArgumentParser, transient: int, periods: int,
                            verdict_transient: int | None = None) -> None:
    """Options shared by ``simulate`` and ``sweep``: load, integration, coordinate.

    With ``verdict_transient`` (``sweep``) ``--transient`` defaults to None: the
    command resolves it with :func:`resolve_transient` (``transient`` for a plain
    run, ``verdict_transient`` with ``--verdict``, as ``gearbif classify``).
    """
    parser.add_argument("--torque", type=float, metavar="NM", help=TORQUE_HELP)
    if verdict_transient is None:
        parser.add_argument("--transient", type=int, default=transient, metavar="N",
                            help="mesh periods integrated and discarded first (default "
                                 "%(default)s)")
    else:
        parser.add_argument("--transient", type=int, default=None, metavar="N",
                            help=f"mesh periods integrated and discarded first (default "
                                 f"{transient}; with --verdict {verdict_transient}, that of "
                                 f"gearbif classify)")
        parser.set_defaults(plain_transient=transient, verdict_transient=verdict_transient)
    parser.add_argument("--periods", type=int, default=periods, metavar="N",
                        help="mesh periods recorded (default %(default)s)")
    parser.add_argument("--samples-per-period", type=int, default=100, metavar="N",
                        help="output samples per mesh period (default %(default)s)")
    parser.add_argument("--rtol", type=float, default=1e-8, metavar="X", help=RTOL_HELP)
    parser.add_argument("--max-steps", type=int, default=SimulationOptions().max_steps,
                        metavar="N",
                        help="integration steps allowed per simulation, transient included "
                             "(default %(default)s); a run that reaches it fails (exit status 3)")
    parser.add_argument("--method", default="dop853", choices=METHODS, metavar="METHOD",
                        help="integrator: dop853 (default) or dp5 (numba, located contact "
                             "events), transition (transition matrices over a grid of the "
                             "mesh period, dop853 across contact changes: long runs) or a "
                             f"scipy method ({', '.join(METHODS[3:])})")
    parser.add_argument("--coordinate", default="sun.u", metavar="NAME",
                        help="recorded coordinate (default %(default)s = sun rotation x base "
                             "radius [m]; e.g. planet1.u, sun.x [m], sun.theta [rad], "
                             "mesh:sun-planet1 [m], force:ring-planet2 [N])")


def resolve_transient(args: argparse.Namespace, verdict: bool) -> None:
    """Fill in a ``--transient`` left at None (see :func:`add_integration_options`)."""
    if args.transient is None:
        args.transient = args.verdict_transient if verdict else args.plain_transient


def options_from(args: argparse.Namespace) -> SimulationOptions:
    """SimulationOptions from the shared options, with errors naming the option."""
    for flag, value, least in (("--transient", args.transient, 0), ("--periods", args.periods, 1),
                               ("--samples-per-period", args.samples_per_period, 1),
                               ("--max-steps", args.max_steps, 1)):
        if value < least:
            raise CaseError(f"{flag}: must be an integer >= {least}, got {value}")
    check_rtol(args.rtol, "--rtol")
    if args.torque is not None:
        check_torque(args.torque, "--torque")
    return SimulationOptions(transient_periods=args.transient, periods=args.periods,
                             samples_per_period=args.samples_per_period, rtol=args.rtol,
                             method=args.method, max_steps=args.max_steps)


def check_coordinate_option(model, name: str) -> None:
    from gearbif.sweeps.result import check_coordinate

    try:
        check_coordinate(model, name)
    except CaseError as exc:
        raise CaseError(f"--coordinate: {exc}".replace("--coordinate: coordinate: ", "--coordinate: ")) from None


def check_operating_point(model, mesh_frequency_hz: float, torque: float | None) -> None:
    """:meth:`GearModel.par` and the static state at the torque, the messages naming the flags."""
    try:
        model.par(mesh_frequency_hz, torque)
        if torque is not None:
            model.equilibrium_state(torque)
    except CaseError as exc:
        text = str(exc)
        for field, flag in (("mesh_frequency_hz:", "--mesh-frequency:"), ("torque:", "--torque:")):
            if text.startswith(field):
                text = flag + text[len(field):]
        raise CaseError(text) from None
def check_outputs(args: argparse.Namespace) -> None:
    """``--out FILE`` and ``--plot`` (a .png file or a folder), before the run."""
    from gearbif.cli.outputs import check_output_file, check_output_folder

    check_output_file("--out", args.out)
    if args.plot is not None and args.plot.lower().endswith(".png"):
        check_output_file("--plot", args.plot)
    else:
        check_output_folder("--plot", args.plot)


def positive_frequency(flag: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise CaseError(f"{flag}: must be a positive finite frequency in Hz, got {value:g}")
    return value


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate", help="simulate one operating point (steady-state response)",
        description="Integrate a case at one mesh frequency from the static equilibrium, "
                    "discard the transient and report the recorded periods: RMS (mean removed) "
                    "and peak-to-peak of a coordinate in SI units, contact fractions, events, cost. "
                    "Exit status 3 if the integration failed (its status says what failed and "
                    "where; no NPZ file or plot is written then).")
    parser.add_argument("case", metavar="CASE", help=_CASE_HELP)
    add_condense_option(parser)
    parser.add_argument("--mesh-frequency", type=float, required=True, metavar="HZ",
                        help="mesh frequency f_m [Hz]")
    add_integration_options(parser, transient=950, periods=50)
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--compare-full", action="store_true",
                        help="with a condensed model: also run the full model from the same start "
                             "and print the differences of the RMS values and contact-time "
                             "fractions, and the cost ratio (the condensation's error)")
    parser.add_argument("--out", metavar="FILE",
                        help="save: FILE.json the summary, any other name the NPZ result file")
    parser.add_argument("--plot", metavar="PATH",
                        help="PATH.png: 2x2 overview; otherwise a folder for one PNG per plot")
    parser.set_defaults(handler=run)


def _report(s: dict) -> str:
    from gearbif.sweeps.result import si_scale

    def q(x):
        if x is None:
            return "n/a"
        f, u = si_scale([x], s["unit"])
        return f"{x * f:.6g} {u}"

    lines = [f"case {s['case']}: f_m = {s['mesh_frequency_hz']:g} Hz, T = {s['torque']:g} N m, "
             f"{s['options']['transient_periods']} transient + {s['recorded_periods']} recorded periods",
             f"status: {s['status']}",
             f"{s['coordinate']}: RMS (mean removed) {q(s['rms'])}, peak-to-peak {q(s['peak_to_peak'])}",
             f"contact events in the record: {s['events']}"]
    for mesh, fr in (s["contact_fractions"] or {}).items():
        if fr["drive"] < 1.0:
            lines.append(f"  {mesh}: separated {fr['separated']:.1%}, back contact {fr['back']:.1%}")
    c = s["counters"]
    lines.append(f"cost: {c.get('steps', 0)} steps, {c.get('rhs_evaluations', 0)} rhs evaluations, "
                 f"{c.get('seconds', 0.0):.2f} s")
    if "grid_steps" in c:
        lines.append(f"  transition matrices: {c['grid_points_per_period']} grid points per period, "
                     f"{c['grid_steps']} grid steps, {c['fallback_intervals']} sub-intervals "
                     f"integrated across contact changes (the steps above), "
                     f"{c['table_entries']} table entries in {c['table_seconds']:.2f} s")
    return "\n".join(lines)


def save_plots(result, path: str, coordinate: str) -> list[str]:
    """The overview PNG at ``path`` (.png) or one PNG per plot in folder ``path``."""
    from gearbif import plotting

    if path.lower().endswith(".png"):
        plotting.plot_simulation_overview(result, path, coordinate)
        return [path]
    os.makedirs(path, exist_ok=True)
    written = []
    plots = {"overview": lambda: plotting.plot_simulation_overview(result, None, coordinate),
             "time_history": lambda: plotting.plot_time_history(result, coordinate),
             "spectrum": lambda: plotting.plot_spectrum(result, coordinate)}
    from gearbif.sweeps.result import velocity_coordinate

    if velocity_coordinate(coordinate) is not None:
        plots["phase_portrait"] = lambda: plotting.plot_phase_portrait(result, coordinate)
        plots["poincare"] = lambda: plotting.plot_poincare(result, coordinate)
    for name, make in plots.items():
        out = os.path.join(path, f"{name}.png")
        make().savefig(out)
        written.append(out)
    return written


def run(args: argparse.Namespace) -> int:
    from gearbif.integrate.simulate import simulate
    from gearbif.io.results import dumps_json, save_json, save_result, simulation_summary
    from gearbif.model.casefile import load_case
    from gearbif.kernels.gear_integrate import compile_while_waiting
    from gearbif.model.gear_model import build_model

    if args.method == "transition":      # its loop, and the tables' Jacobian product
        compile_while_waiting("mesh_quantities", "transition", "jacobian_product")
    else:       # the samples' forces; no Jacobian product, no Benettin kernel
        compile_while_waiting("mesh_quantities")
    f = positive_frequency("--mesh-frequency", args.mesh_frequency)
    opts = options_from(args)
    check_outputs(args)
    case = with_condensation(load_case(args.case), args)
    model = build_model(case)
    check_operating_point(model, f, args.torque)
    opts.check_output_memory(model.n, model.n_mesh)
    check_coordinate_option(model, args.coordinate)
    result = simulate(model, f, torque=args.torque, options=opts)
    s = simulation_summary(result, args.coordinate)
    json_out = bool(args.out) and args.out.lower().endswith(".json")
    written = []
    if json_out:
        save_json(s, args.out)
        written.append(args.out)
    if result.success:
        if args.out and not json_out:
            save_result(result, args.out, case=case, command_line=list(sys.argv))
            written.append(args.out)
        if args.plot:
            written += save_plots(result, args.plot, args.coordinate)
    comparison = None
    if args.compare_full:
        if model.condensation is None:
            raise CaseError("--compare-full: the model condenses nothing (give --condense-above "
                            "or [constraints] condense_above_hz)")
        from gearbif.analysis.condensation_error import condensation_error

        comparison = condensation_error(model, f, torque=args.torque, options=opts,
                                        condensed_result=result)
    if args.json:
        extra = {} if comparison is None else {"condensation_error": comparison.to_dict()}
        sys.stdout.write(dumps_json({**s, **extra, "written": written}))
    else:
        sys.stdout.write(_report(s) + "\n"
                         + ("" if comparison is None else comparison.report() + "\n")
                         + (f"written: {', '.join(written)}\n" if written else ""))
    if not result.success:
        skipped = [p for p in (None if json_out else args.out, args.plot) if p]
        raise FailedRunError(f"simulation: {result.status}"
                             + (f"; not written: {', '.join(skipped)}" if skipped else ""))
    return 0
