"""``gearbif map``: stability map over speed x torque into a resumable store directory."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gearbif.cli.condensing import add_condense_option, with_condensation
from gearbif.cli.cmd_simulate import WORKERS_HELP

_EPILOG = """\
examples:
  gearbif map masoumi2015-rotational --mesh-frequency 1000:4000:61 --torque 500:1500:5 --out m1
  gearbif map masoumi2015-rotational --rpm 500:3000:51 --torque 1130 --out m2 --workers 2
  gearbif map --out m1 --resume              # continue an interrupted map (case, grid from m1)
  gearbif map --out m1 --resume --json       # print a finished map without recomputing
  gearbif map CASE ... --scheduler tcp://host:8786   # run the points on a Dask cluster
Ranges are A:B:N (N values from A to B inclusive) or one number. Torques must be
>= 0: reverse drive (a negative sun torque) is not supported. The defaults of
--transient, --max-periods, --periods, --samples-per-period and --rtol are
those of gearbif classify (gearbif.maps.MapOptions; with --resume: the stored map's)."""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "map", help="stability map over speed x torque (resumable, parallel)",
        description="Compute a map of the steady response over mesh frequency (or sun speed) "
                    "x torque: for each torque an up and a down frequency sweep, each point "
                    "continuing from the previous one. Every finished point is stored in DIR "
                    "at once, so an interrupted map continues with --resume.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("case", metavar="CASE", nargs="?",
                        help="a built-in case name or a TOML case file (optional with --resume)")
    add_condense_option(parser)
    parser.add_argument("--mesh-frequency", metavar="A:B:N",
                        help="mesh frequencies [Hz], A:B:N or one value, each > 0")
    parser.add_argument("--rpm", metavar="A:B:N",
                        help="sun speeds [rpm], A:B:N or one value: f_m = rpm/60 z_s z_r/(z_s+z_r) "
                             "(needs the tooth counts of the case)")
    parser.add_argument("--torque", metavar="A:B:N",
                        help="sun torques [N m], A:B:N or one value, each >= 0 (reverse drive "
                             "is not supported)")
    parser.add_argument("--out", metavar="DIR", help="store directory (required)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the map in DIR (CASE and ranges default to the stored ones)")
    parser.add_argument("--workers", metavar="N", type=int, default=None,
                        help=WORKERS_HELP + "; the parallel tasks are the chains of one torque "
                             "and direction (2 per torque)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="Dask scheduler address, e.g. tcp://host:8786 (needs gearbif[dask])")
    # budgets of every point's verdict; the defaults are those of gearbif classify
    from gearbif.analysis.verdict_options import VerdictOptions

    v = VerdictOptions()
    parser.add_argument("--transient", metavar="N", type=int, default=None,
                        help=f"transient mesh periods per point before the evidence "
                             f"(default {v.transient_periods})")
    parser.add_argument("--early-orbit", metavar="N", type=int, default=None,
                        help=f"transient blocks of N mesh periods, ended by a stable periodic "
                             f"orbit proven once a block repeats (default "
                             f"{v.early_orbit_periods}; 0: always the whole transient)")
    parser.add_argument("--max-periods", metavar="N", type=int, default=None,
                        help=f"evidence budget per point in mesh periods; a point it cannot "
                             f"resolve is undetermined, with the reason (default {v.max_periods})")
    parser.add_argument("--periods", metavar="N", type=int, default=None,
                        help=f"recorded mesh periods per point (default {v.record_periods})")
    parser.add_argument("--samples-per-period", metavar="N", type=int, default=None,
                        help=f"samples per recorded mesh period (default {v.samples_per_period})")
    parser.add_argument("--rtol", metavar="X", type=float, default=None,
                        help=f"relative tolerance of the integrator, dimensionless "
                             f"(default {v.rtol:g})")
    parser.add_argument("--no-torque-scaling", action="store_true",
                        help="compute every torque even where the response is torque-proportional "
                             "(by default such rows are scaled from the largest torque and checked)")
    parser.add_argument("--json", action="store_true", help="print the map as one JSON object")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


_OPTION_FLAGS = {"transient_periods": "transient", "early_orbit_periods": "early_orbit",
                 "max_periods": "max_periods",
                 "record_periods": "periods", "samples_per_period": "samples_per_period",
                 "rtol": "rtol"}
"""Verdict options (``MapOptions.verdict``) set by the command line."""


def _inputs(args):
    """(case, grid, options) from the arguments, defaulting to the store's with --resume."""
    from gearbif.maps.grid import MapGrid
    from gearbif.maps.point import MapOptions
    from gearbif.maps.store import MANIFEST, read_manifest
    from gearbif.model.case import CaseError
    from gearbif.model.casefile import load_case, loads_case

    if not args.out:
        raise CaseError("map: --out DIR is required (the store of the map)")
    if args.mesh_frequency is not None and args.rpm is not None:
        raise CaseError("map: give only one of --mesh-frequency (Hz) and --rpm")
    manifest = None
    if args.resume and (args.case is None or Path(args.out, MANIFEST).exists()):
        manifest = read_manifest(args.out)  # defaults for everything not given
    if args.case is None:
        if manifest is None:
            raise CaseError("map: CASE is required (only --resume reads it from the store)")
        case = loads_case(manifest["case_toml"], f"{args.out}/{MANIFEST}")
    else:
        case = with_condensation(load_case(args.case), args)
    given_speed = args.mesh_frequency is not None or args.rpm is not None
    if manifest is None:
        if not given_speed:
            raise CaseError("map: give --mesh-frequency A:B:N (Hz) or --rpm A:B:N")
        if args.torque is None:
            raise CaseError("map: --torque A:B:N is required")
        grid = MapGrid.from_specs(case, torque=args.torque, mesh_frequency=args.mesh_frequency,
                                  rpm=args.rpm)
    elif given_speed or args.torque is not None:
        old = MapGrid.from_dict(manifest["grid"])
        speed = {"mesh_frequency": args.mesh_frequency, "rpm": args.rpm}
        if not given_speed:
            speed["rpm" if old.frequency_unit == "rpm" else "mesh_frequency"] = old.frequency_spec
        grid = MapGrid.from_specs(case, torque=args.torque or old.torque_spec, **speed)
    else:
        grid = MapGrid.from_dict(manifest["grid"])
    base = MapOptions().to_dict() if manifest is None else dict(manifest["options"])
    if not isinstance(base.get("verdict", {}), dict):
        raise CaseError(f"store '{args.out}': {MANIFEST} is damaged: field 'options.verdict' "
                        "must be an object")
    base["verdict"] = dict(base.get("verdict", {}))
    for key, flag in _OPTION_FLAGS.items():
        value = getattr(args, flag)
        if value is not None:
            base["verdict"][key] = value
    if args.no_torque_scaling:
        base["torque_scaling"] = False
    return case, grid, MapOptions.from_dict(base)


_SYMBOLS = {"quasiperiodic": "Q", "chaotic": "C", "not_settled": "N", "undetermined": "U"}


def _symbol(point: dict) -> str:
    if point.get("status") != "ok":
        return "x"
    regime = point.get("regime")
    if regime == "periodic":
        p = point.get("period")
        return str(p) if isinstance(p, int) and p < 10 else "P"
    return _SYMBOLS.get(regime, "-")


def _summary(result) -> str:
    c = result.counters
    lines = [f"map '{result.case_name}' in {result.out_dir}: {c['points']} of {result.grid.size} "
             f"points ({c['loaded']} loaded, {c['computed']} computed, {c['failed']} failed) "
             f"in {c['seconds']:.1f} s; status: {result.status}",
             "regime along increasing frequency: 1-9 period, P longer period, Q quasiperiodic, "
             "C chaotic, N not settled, U undetermined, x failed, . not computed"]
    f = result.grid.mesh_frequency_hz
    lines.append(f"frequency {f[0]:g} .. {f[-1]:g} Hz in {len(f)} points")
    by_key = {(p["torque_index"], p["direction"], p["frequency_index"]): p for p in result.points}
    for ti, t in enumerate(result.grid.torque):
        for d in ("up", "down"):
            row = "".join(_symbol(by_key[(ti, d, fi)]) if (ti, d, fi) in by_key else "."
                          for fi in range(len(f)))
            lines.append(f"T = {t:<10g} {d:<4} {row}")
    lines += _explained(result)
    return "\n".join(lines)


def _explained(result) -> list[str]:
    """Why each undetermined / not settled point is so; the coexisting attractors."""
    from gearbif.sweeps.verdicts import attractor_text

    lines = []
    for p in result.points:
        if p.get("status") == "ok" and p.get("regime") in ("undetermined", "not_settled"):
            reasons = (p.get("verdict") or {}).get("reasons") or ["(no reason stored)"]
            lines.append(f"{p['regime']} at {p['mesh_frequency_hz']:g} Hz, T = {p['torque']:g} N m "
                         f"({p['direction']}): {reasons[-1]}")
    for c in result.coexisting_attractors():
        kind = "coexisting attractors" if c["coexisting"] else "the sweeps disagree"
        lines.append(f"{kind} at {c['mesh_frequency_hz']:g} Hz, T = {c['torque']:g} N m:")
        lines += [f"  {attractor_text(a)}" for a in c["attractors"]]
    return lines


def run(args: argparse.Namespace) -> int:
    from gearbif.maps.runner import compute_map
    from gearbif.sweeps.workers import check_workers

    check_workers(args.workers, "--workers")
    case, grid, options = _inputs(args)
    result = compute_map(case, grid, options, args.out, resume=args.resume, workers=args.workers,
                         scheduler=args.scheduler, progress=not args.no_progress)
    if args.json:
        sys.stdout.write(json.dumps(result.to_dict(), sort_keys=True, allow_nan=False) + "\n")
    else:
        print(_summary(result))
    return 0  # failed points (e.g. a diverged simulation) are data: see "status"
