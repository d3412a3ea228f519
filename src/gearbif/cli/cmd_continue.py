"""``gearbif continue CASE --from HZ --to HZ``: continuation of periodic orbits in mesh frequency.

Traces the branch of period-K orbits (shooting + pseudo-arclength
continuation) from ``--from`` towards ``--to``, through folds and grazings, and
reports where it folds, doubles its period, loses stability to a torus
(Neimark-Sacker) or grazes (contact loss / back contact of a mesh begins or
ends). ``--diagram`` also switches to the period-2K branches at period
doublings (recursively, ``--max-depth``).

JSON output (``--json``, ``--out FILE.json``)
---------------------------------------------
``format`` (``"gearbif.continuation"``), ``case``, ``case_toml`` (the case as
TOML), ``command_line``, ``gearbif_version``, ``options``, ``status`` and
``stop_reason`` (of the branch started at ``--from``), ``branch`` (its
points: ``mesh_frequency_hz``, ``torque``, ``stable``, ``rms`` [m],
``spectral_radius``), ``special_points`` (every special point of kind
``fold``, ``period_doubling``, ``neimark_sacker`` or ``grazing`` -- grazing with
``mesh``, ``side`` and ``entering`` -- each with ``mesh_frequency_hz``,
``torque``, ``rms``, ``period``, ``branch``), ``other_special_points`` (kind
``branch_point``: a real multiplier through +1 away from a fold, e.g. a
symmetry-breaking pitchfork; and folds / branch points with ``"degenerate":
true``, on a part of a branch that is vertical in f_m, see
:class:`~gearbif.bifurcation.GearSpecialPoint`), ``folds_hz`` (the
non-degenerate folds of the first branch), ``counters``; with ``--diagram``
also ``diagram`` (all branches, the graph's edges, its status). ``gearbif
report`` reads this file (:mod:`gearbif.io.branches`).
"""

from __future__ import annotations

import argparse
import math
import sys

from gearbif.cli.condensing import add_condense_option, with_condensation
from gearbif.cli.cmd_simulate import _CASE_HELP, TORQUE_HELP, positive_frequency
from gearbif.integrate.result import FailedRunError
from gearbif.cli.outputs import check_output_file
from gearbif.model.case import CaseError
from gearbif.model.limits import check_torque

MAIN_KINDS = ("fold", "period_doubling", "neimark_sacker", "grazing")
FLAGS = {"max_steps": "--max-steps"}
"""The options a stop reason may tell the user to change, as this command's flags."""
MAX_PERIOD = 1000
"""Largest --period: every Newton step of the shooting integrates K mesh periods (and the
integrator stops at 100000 contact events), so far longer orbits cannot be computed."""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "continue", help="continuation of periodic orbits in mesh frequency (folds, PD, NS, "
                         "grazing; --diagram: branch switching)",
        description="Trace the branch of period-K orbits by shooting and pseudo-arclength "
                    "continuation from --from to --to [Hz] (it may fold back inside the range), "
                    "with Floquet stability, folds, period doublings, Neimark-Sacker points and "
                    "grazing of the meshes located on it. Exit status 3 if the start orbit was "
                    "not found or the branch ended on a failure.")
    parser.add_argument("case", metavar="CASE", help=_CASE_HELP)
    add_condense_option(parser)
    parser.add_argument("--from", dest="f_from", type=float, required=True, metavar="HZ",
                        help="start mesh frequency [Hz]")
    parser.add_argument("--to", dest="f_to", type=float, required=True, metavar="HZ",
                        help="end of the range [Hz] (may be below --from)")
    parser.add_argument("--torque", type=float, metavar="NM", help=TORQUE_HELP)
    parser.add_argument("--period", type=int, default=1, metavar="K",
                        help="period K of the orbits, in mesh periods (default %(default)s)")
    parser.add_argument("--max-steps", type=int, default=400, metavar="N",
                        help="continuation steps per branch (default %(default)s); a branch "
                             "that reaches it stops with status max_steps")
    parser.add_argument("--ds-max", type=float, default=0.05, metavar="X",
                        help="largest continuation step, dimensionless: scaled arclength with "
                             "the state in static deflections and the frequency relative to "
                             "--from (default %(default)s)")
    parser.add_argument("--rtol", type=float, default=1e-9, metavar="X",
                        help="relative tolerance of the shooting integrations, dimensionless "
                             "(default %(default)g)")
    parser.add_argument("--diagram", action="store_true",
                        help="switch to the period-2K branches at period doublings")
    parser.add_argument("--max-depth", type=int, default=2, metavar="D",
                        help="with --diagram: period doublings switched in succession "
                             "(default %(default)s: up to period 4K)")
    parser.add_argument("--graph", metavar="FILE",
                        help="write the bifurcation graph: FILE.graphml (GraphML) or FILE.json")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--out", metavar="FILE.json", help="save the JSON result")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="RMS of the branches vs mesh frequency "
                             "(with --diagram also the graph)")
    parser.add_argument("--overlay-sweep", action="store_true",
                        help="with --plot: run an up and a down sweep and draw them "
                             "under the branches")
    parser.add_argument("--sweep-points", type=int, default=31, metavar="N",
                        help="grid points (mesh frequencies) of --overlay-sweep "
                             "(default %(default)s)")
    parser.add_argument("--sweep-transient", type=int, default=300, metavar="N",
                        help="transient mesh periods per sweep point (default %(default)s)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def _check(args: argparse.Namespace) -> None:
    positive_frequency("--from", args.f_from)
    positive_frequency("--to", args.f_to)
    if args.f_from == args.f_to:
        raise CaseError(f"--to: must differ from --from, got {args.f_to:g} twice")
    if args.torque is not None:
        check_torque(args.torque, "--torque")
    if args.period > MAX_PERIOD:
        raise CaseError(f"--period: must be at most {MAX_PERIOD} mesh periods (each shooting step "
                        f"integrates K periods), got {args.period}")
    for flag, value, least in (("--period", args.period, 1), ("--max-steps", args.max_steps, 1),
                               ("--max-depth", args.max_depth, 0),
                               ("--sweep-points", args.sweep_points, 2),
                               ("--sweep-transient", args.sweep_transient, 0)):
        if value < least:
            raise CaseError(f"{flag}: must be an integer >= {least}, got {value}")
    if not (math.isfinite(args.ds_max) and 0 < args.ds_max <= 1):
        raise CaseError(f"--ds-max: must be in (0, 1], got {args.ds_max:g}")
    if not (math.isfinite(args.rtol) and 0 < args.rtol < 1e-4):
        raise CaseError(f"--rtol: must be in (0, 1e-4), got {args.rtol:g}")
    check_output_file("--out", args.out, (".json",))
    check_output_file("--plot", args.plot, (".png",))
    check_output_file("--graph", args.graph, (".graphml", ".json"))
    if args.overlay_sweep and not args.plot:
        raise CaseError("--overlay-sweep: needs --plot FILE.png")


def _progress(enabled: bool, total: int, f_ref: float):
    if not (enabled and hasattr(sys.stderr, "isatty") and sys.stderr.isatty()):
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, desc="continuation", unit="pt", dynamic_ncols=True, leave=False)

    def step(k, u, p, ds):
        bar.set_postfix_str(f"{p * f_ref:.2f} Hz", refresh=False)
        bar.update(1)

    return bar, step


def _rows(branch_id, label, points) -> tuple[list, list]:
    main, other = [], []
    for sp in points:
        row = {"branch": branch_id, "label": label, **sp.to_dict()}
        (main if sp.kind in MAIN_KINDS and not sp.degenerate else other).append(row)
    return main, other


def payload(args, model, branch, diagram=None) -> dict:
    """The JSON result (see the module docstring)."""
    from gearbif._version import __version__
    from gearbif.bifurcation.orbit_branch import _num
    from gearbif.io.branches import CONTINUATION_FORMAT
    from gearbif.model.casefile import dumps_case

    main, other = [], []
    if diagram is None:
        main, other = _rows("b0", branch.label, branch.special_points)
    else:
        for bid, lab, br in zip(diagram.branch_ids, diagram.labels, diagram.branches):
            m, o = _rows(bid, lab, br.special_points)
            main += m
            other += o
    torque = model.case.sun_torque if args.torque is None else args.torque
    options = {"from_hz": args.f_from, "to_hz": args.f_to, "torque": float(branch.torque[0])
               if len(branch) else float(torque), "period": args.period,
               "max_steps": args.max_steps, "ds_max": args.ds_max, "rtol": args.rtol,
               "diagram": bool(args.diagram), "max_depth": args.max_depth if args.diagram else 0}
    out = {"format": CONTINUATION_FORMAT, "case": model.case.name,
           "case_toml": dumps_case(model.case), "command_line": list(sys.argv),
           "gearbif_version": __version__, "options": options, "status": branch.status,
           "stop_reason": branch.stop_message(FLAGS), "stop": branch.stop,
           "period": branch.period_k,
           "special_points": main, "other_special_points": other,
           "folds_hz": [sp.mesh_frequency_hz for sp in branch.specials("fold")
                        if not sp.degenerate],
           "branch": [{"mesh_frequency_hz": float(f), "torque": float(t), "stable": bool(s),
                       "rms": _num(r), "spectral_radius": _num(q)}
                      for f, t, s, r, q in zip(branch.mesh_frequency_hz, branch.torque,
                                               branch.stable, branch.rms,
                                               branch.spectral_radius)],
           "counters": branch.counters}
    if diagram is not None:
        d = diagram.to_dict()
        out["diagram"] = {"status": d["status"], "failures": d["failures"],
                          "branches": [{**{k: b[k] for k in ("id", "label", "parent",
                                                             "parent_node", "period", "status",
                                                             "branch")},
                                        "stop_reason": br.stop_message(FLAGS)}
                                       for b, br in zip(d["branches"], diagram.branches)],
                          "edges": d["edges"],
                          "counters": {"seconds": d["counters"].get("seconds", 0.0),
                                       "points": d["counters"].get("points", 0)}}
    return out


def _report(data: dict) -> str:
    lines = [f"case {data['case']}: period-{data['period']} orbits from "
             f"{data['options']['from_hz']:g} to {data['options']['to_hz']:g} Hz, "
             f"T = {data['options']['torque']:g} N m",
             f"status: {data['status']} ({data['stop_reason']})"
             + ("; no branch: try another --from, --period or --torque"
                if data["status"] == "start_failed" else ""),
             f"{len(data['branch'])} points, "
             f"{sum(p['stable'] for p in data['branch'])} stable"]
    rows = sorted(data["special_points"] + data["other_special_points"],
                  key=lambda r: (r["branch"], r["index"]))
    if rows:
        lines.append(f"{'branch':>6} {'period':>6} {'kind':<16} {'f_m [Hz]':>12} "
                     f"{'RMS [µm]':>9}  mesh")
    for r in rows:
        rms = f"{r['rms'] * 1e6:9.3f}" if r["rms"] is not None else f"{'n/a':>9}"
        mesh = ""
        if r.get("mesh"):
            when = {True: " starts", False: " ends"}.get(r.get("entering"), "")
            mesh = f"{r['mesh']} ({r['side'].replace('_', ' ')}{when})"
        elif r.get("degenerate"):
            mesh = "(degenerate: vertical branch)"
        lines.append(f"{r['branch']:>6} {r['period']:>6} {r['kind']:<16} "
                     f"{r['mesh_frequency_hz']:12.4f} {rms}  {mesh}")
    if data["folds_hz"]:
        lines.append("folds: " + ", ".join(f"{f:.3f} Hz" for f in data["folds_hz"]))
    if "diagram" in data:
        dg = data["diagram"]
        lines.append(f"diagram: {len(dg['branches'])} branches, status {dg['status']}")
        for b in dg["branches"]:
            lines.append(f"  {b['id']} {b['label']}: {len(b['branch'])} points, {b['status']}")
        for msg in dg["failures"]:
            lines.append(f"  failed: {msg}")
    if data.get("not_written"):
        lines.append(f"not written (no branch to draw): {', '.join(data['not_written'])}")
    c = data["counters"]
    lines.append(f"cost: {c.get('points', 0)} points, {c.get('flow_evaluations', 0)} flows, "
                 f"{c.get('monodromy_evaluations', 0)} monodromies, {c.get('seconds', 0.0):.1f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from gearbif.bifurcation.diagram import DiagramOptions, bifurcation_diagram
    from gearbif.bifurcation.orbit_branch import OrbitContinuationOptions, continue_orbits
    from gearbif.continuation import diagram_graph, to_graphml, to_json
    from gearbif.io.results import atomic_write, dumps_json, save_json
    from gearbif.model.casefile import load_case
    from gearbif.kernels.gear_integrate import compile_while_waiting
    from gearbif.model.gear_model import build_model

    # shooting's monodromies, the orbits' samples and the grazing search; no Lyapunov kernel
    compile_while_waiting("monodromy_product", "mesh_quantities", "event_values")

    _check(args)
    case = with_condensation(load_case(args.case), args)
    model = build_model(case)
    model.par(args.f_from, args.torque)
    if args.overlay_sweep:   # refused now, not after the continuation
        from gearbif.sweeps.sweep import check_sweep_size

        check_sweep_size(args.sweep_points, 2, model, _overlay_options(args), 1, "--sweep-points")
    opts = OrbitContinuationOptions(max_steps=args.max_steps, ds_max=args.ds_max,
                                    ds=min(0.01, args.ds_max), rtol=args.rtol)
    bar, step = _progress(not args.no_progress, args.max_steps, args.f_from)
    diagram = None
    try:
        if args.diagram:
            diagram = bifurcation_diagram(model, args.f_from, args.f_to, torque=args.torque,
                                          period=args.period, max_depth=args.max_depth,
                                          options=DiagramOptions(orbit=opts), progress=step)
            branch = diagram.branches[0]
        else:
            branch = continue_orbits(model, args.f_from, args.f_to, torque=args.torque,
                                     period=args.period, options=opts, progress=step)
    finally:
        if bar is not None:
            bar.close()
    data = payload(args, model, branch, diagram)
    if args.out:
        save_json(data, args.out)
    if len(branch) == 0 and (args.graph or args.plot):   # nothing to draw: say so, write nothing
        data["not_written"] = [f for f in (args.graph, args.plot) if f]
    elif args.graph:
        graph = diagram.graph if diagram is not None else \
            diagram_graph({"b0": branch.engine_branch}, (), {"b0": branch.label})
        if args.graph.lower().endswith(".graphml"):
            to_graphml(graph, args.graph)
        else:
            atomic_write(args.graph, to_json(graph).encode("utf-8"))
    if args.plot and len(branch):
        _plot(args, model, branch, diagram)
    sys.stdout.write(dumps_json(data) if args.json else _report(data) + "\n")
    if branch.status not in ("completed", "bound", "max_steps"):
        raise FailedRunError(f"continue: the branch ended with status {branch.status}: "
                             f"{branch.stop_message(FLAGS)}")
    return 0


def _overlay_options(args):
    from gearbif.integrate.result import SimulationOptions

    return SimulationOptions(transient_periods=args.sweep_transient, periods=20,
                             samples_per_period=50)


def _plot(args, model, branch, diagram) -> None:
    from gearbif.plotting.branch import plot_branches, plot_diagram

    sweep = None
    if args.overlay_sweep:
        from gearbif.sweeps import frequency_sweep

        lo, hi = sorted((args.f_from, args.f_to))
        sweep = frequency_sweep(model, lo, hi, args.sweep_points, "both", torque=args.torque,
                                options=_overlay_options(args), progress=not args.no_progress,
                                workers=None)
    if diagram is not None:
        plot_diagram(diagram, sweep=sweep, path=args.plot)
    else:
        plot_branches(branch, sweep=sweep, path=args.plot)
