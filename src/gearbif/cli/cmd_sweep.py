"""``gearbif sweep CASE --from HZ --to HZ --points N``: brute-force frequency sweep.

Every point continues from the final state of the previous one (jumps and
hysteresis show up as differences between ``--direction up`` and ``down``).
Prints a table (or ``--json``), saves (``--out``: ``.json`` summary or NPZ
result file) and plots (``--plot FILE.png``: RMS curve above the bifurcation
diagram). ``--workers N`` (as for ``gearbif map``: processes computing at
once, 1 in this process) runs the up and down branches of ``both`` in
parallel; ``--checkpoint FILE`` makes a long sweep resumable. Failed points
are recorded as failed (status, no numbers) and the sweep goes on; a sweep
with failed points ends with one line ``gearbif: failed: ...`` and exit
status 3 after writing its output.
"""

from __future__ import annotations

import argparse
import sys

from gearbif.cli.condensing import add_condense_option, with_condensation
from gearbif.cli.cmd_simulate import (_CASE_HELP, WORKERS_HELP, add_integration_options,
                                      check_coordinate_option, options_from, positive_frequency,
                                      resolve_transient)
from gearbif.integrate.result import FailedRunError
from gearbif.model.case import CaseError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sweep", help="mesh-frequency sweep up and/or down (amplitude curve, bifurcation diagram)",
        description="Sweep the mesh frequency over linspace(FROM, TO, POINTS); each point "
                    "continues from the final state of the previous one, the first from the "
                    "static equilibrium. Records RMS (mean removed) and peak-to-peak of a "
                    "coordinate (SI), stroboscopic Poincare samples and contact fractions.")
    parser.add_argument("case", metavar="CASE", help=_CASE_HELP)
    add_condense_option(parser)
    parser.add_argument("--from", dest="f_from", type=float, required=True, metavar="HZ",
                        help="lowest mesh frequency [Hz]")
    parser.add_argument("--to", dest="f_to", type=float, required=True, metavar="HZ",
                        help="highest mesh frequency [Hz]")
    parser.add_argument("--points", type=int, required=True, metavar="N",
                        help="grid points (mesh frequencies, FROM and TO included)")
    parser.add_argument("--direction", default="up", choices=("up", "down", "both"),
                        help="sweep direction (default up); both: an up and a down branch")
    from gearbif.analysis.verdict_options import VerdictOptions

    add_integration_options(parser, transient=950, periods=50,
                            verdict_transient=VerdictOptions().transient_periods)
    parser.add_argument("--verdict", action="store_true",
                        help="the regime verdict at every point (chained along the branch): "
                             "--transient periods, then evidence up to --max-periods, then "
                             "--periods recorded")
    parser.add_argument("--max-periods", type=int, default=None, metavar="N",
                        help="evidence budget per point of --verdict in mesh periods (default "
                             "that of gearbif classify)")
    parser.add_argument("--poincare-every", type=int, default=1, metavar="K",
                        help="stroboscopic samples every K mesh periods (default %(default)s)")
    parser.add_argument("--workers", type=int, default=None, metavar="N", help=WORKERS_HELP
                        + "; the branches are the parallel tasks: at most 2, with --direction both")
    parser.add_argument("--checkpoint", metavar="FILE",
                        help="write finished points to FILE; rerunning resumes from it")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--out", metavar="FILE",
                        help="save: FILE.json the summary, any other name the NPZ result file")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="write the RMS curve above the bifurcation diagram")
    parser.set_defaults(handler=run)


def _table(result) -> str:
    from gearbif.sweeps.result import si_scale

    allv = [v for b in result.branches for v in b.rms]
    fac, unit = si_scale(allv, result.unit)
    from gearbif.sweeps.verdicts import attractor_text, verdict_label

    with_verdict = result.has_verdicts
    budget = (f", evidence up to {result.verdict_options.max_periods} periods, regime verdict"
              if with_verdict else "")
    lines = [f"case {result.case_name}: {result.coordinate} RMS (mean removed) [{unit}], "
             f"{result.options.transient_periods} transient + {result.options.periods} recorded "
             f"periods per point{budget}; status {result.status}",
             f"{'direction':>9} {'f_m [Hz]':>12} {'RMS':>10} {'p-p':>10} {'separated':>9}  status"
             + ("  regime" if with_verdict else "")]
    for b in result.branches:
        for i in range(len(b)):
            sep = b.separated_fraction[i].max()
            lines.append(f"{b.direction:>9} {b.mesh_frequency_hz[i]:12.6g} {b.rms[i] * fac:10.4g} "
                         f"{b.peak_to_peak[i] * fac:10.4g} {sep:9.1%}  {b.status[i]}"
                         + (f"  {verdict_label(b.verdicts[i])}" if with_verdict else ""))
            if with_verdict and b.verdicts[i]["regime"] in ("undetermined", "not_settled"):
                lines.append(f"{'':>9} why: {(b.verdicts[i]['reasons'] or ['?'])[-1]}")
    if len(result.branches) == 2:
        diff = result.differing()
        if diff.size:
            lines.append(f"up and down differ (>10 %) at {diff.size} frequencies: "
                         f"{', '.join(f'{v:g}' for v in diff)} Hz")
        else:
            lines.append("up and down agree within 10 % everywhere")
    for c in result.coexisting_attractors():
        kind = "coexisting attractors" if c["coexisting"] else "up and down verdicts disagree"
        lines.append(f"{kind} at {c['mesh_frequency_hz']:g} Hz:")
        lines += [f"  {attractor_text(a, result.unit)}" for a in c["attractors"]]
    c = result.counters
    lines.append(f"cost: {c['points_computed']} points computed, {c['points_resumed']} resumed, "
                 f"{c['steps']} steps, {c['wall_seconds']:.1f} s wall")
    return "\n".join(lines)


def _verdict_options(args, opts):
    """VerdictOptions of --verdict from the shared options (None without --verdict)."""
    from gearbif.analysis.verdict import VerdictOptions

    if not args.verdict:
        if args.max_periods is not None:
            raise CaseError("--max-periods: is the evidence budget of --verdict; add --verdict")
        return None
    if args.method not in ("dop853", "dp5"):
        raise CaseError(f"--method: --verdict integrates with dop853 or dp5, got {args.method}")
    if args.max_periods is not None and args.max_periods < 0:
        raise CaseError(f"--max-periods: must be an integer >= 0, got {args.max_periods}")
    budget = {} if args.max_periods is None else {"max_periods": args.max_periods}
    return VerdictOptions(transient_periods=opts.transient_periods, record_periods=opts.periods,
                          samples_per_period=opts.samples_per_period, rtol=opts.rtol,
                          method=opts.method, **budget)


def run(args: argparse.Namespace) -> int:
    from gearbif.cli.outputs import check_output_file
    from gearbif.io.results import dumps_json, save_json, save_result
    from gearbif.model.casefile import load_case
    from gearbif.model.gear_model import build_model
    from gearbif.sweeps.server import start_early
    from gearbif.sweeps.workers import check_workers, process_count

    positive_frequency("--from", args.f_from)
    positive_frequency("--to", args.f_to)
    if not (args.f_from < args.f_to or (args.points == 1 and args.f_from == args.f_to)):
        raise CaseError(f"--from: must be smaller than --to (or equal to it with --points 1), "
                        f"got {args.f_from:g} >= {args.f_to:g}")
    if args.points < 1:
        raise CaseError(f"--points: must be an integer >= 1, got {args.points}")
    if args.poincare_every < 1 or args.poincare_every > args.periods:
        raise CaseError(f"--poincare-every: must be between 1 and --periods = {args.periods}, "
                        f"got {args.poincare_every}")
    check_workers(args.workers, "--workers")
    # the branches' fork server imports while this process does (up and down: two branches)
    start_early(process_count(args.workers, 2 if args.direction == "both" else 1))
    from gearbif.sweeps.sweep import check_sweep_size, frequency_sweep

    resolve_transient(args, args.verdict)
    opts = options_from(args)
    verdict = _verdict_options(args, opts)
    check_output_file("--out", args.out)
    check_output_file("--plot", args.plot, (".png",))
    check_output_file("--checkpoint", args.checkpoint, need_folder=False)
    case = with_condensation(load_case(args.case), args)
    model = build_model(case)
    check_coordinate_option(model, args.coordinate)
    check_sweep_size(args.points, 2 if args.direction == "both" else 1, model, opts,
                     args.poincare_every, "--points", verdict=verdict is not None)
    result = frequency_sweep(case, args.f_from, args.f_to, args.points, args.direction,
                             torque=args.torque, options=None if verdict else opts,
                             coordinate=args.coordinate, poincare_every=args.poincare_every,
                             progress=not args.no_progress, checkpoint=args.checkpoint,
                             workers=args.workers, verdict=verdict)
    written = []
    if args.out:
        if args.out.lower().endswith(".json"):
            save_json(result, args.out)
        else:
            save_result(result, args.out, command_line=list(sys.argv))
        written.append(args.out)
    any_ok = any(b.ok().any() for b in result.branches)
    if args.plot and any_ok:
        from gearbif.plotting.sweep import plot_sweep_overview

        plot_sweep_overview(result, args.plot,
                            natural_frequencies_hz=list(build_model(case).modal.frequencies_hz))
        written.append(args.plot)
    if args.json:
        sys.stdout.write(dumps_json({**result.to_dict(), "written": written}))
    else:
        sys.stdout.write(_table(result) + "\n" + (f"written: {', '.join(written)}\n"
                                                   if written else ""))
    if not result.success:
        raise FailedRunError(f"sweep: {result.status}" + (
            "" if any_ok or not args.plot else f"; not written: {args.plot}"))
    return 0
