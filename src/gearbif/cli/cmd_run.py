"""``gearbif run CASE [--out DIR] [--quick] [--workers N]``: the whole analysis in one command.

Modes, an up/down frequency sweep of the sun rotation over the interesting
band, a small speed x torque map, continuation of the primary resonance and
classification of one point per distinct regime, saved with provenance in DIR
and summarised in DIR/report.html (see :mod:`gearbif.pipeline`). Running again
into the same DIR resumes the sweep and the map.
"""

from __future__ import annotations

import argparse
import sys

from gearbif.cli.condensing import add_condense_option, with_condensation
from gearbif.model.case import CaseError

_CASE_HELP = "a built-in case name (see 'gearbif cases') or a TOML case file"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "run", help="the whole analysis of a case (modes, sweep, map, continuation, report)",
        description="Run the main job on CASE: modes; an up and down mesh-frequency sweep of "
                    "sun.u over the band of the lowest modes; a small speed x torque map; "
                    "continuation of the primary resonance; classification of one point per "
                    "distinct regime; everything saved with provenance and summarised in "
                    "DIR/report.html. Sweep, map, continuation and examples share one pool "
                    "of worker processes. With --quick (the map's chains at the case torque "
                    "are then the sweep's, computed once), once the numba kernels are "
                    "compiled, the run computes about 33-42 CPU seconds: measured 18-27 s of "
                    "wall time on a 2-core machine, longer on a busy one; the first run of a "
                    "fresh install also compiles and caches the kernels (about 12 s more). "
                    "Without --quick the grids are finer: about 105-135 CPU seconds, measured "
                    "55-71 s on a 2-core machine.")
    parser.add_argument("case", metavar="CASE", help=_CASE_HELP)
    add_condense_option(parser)
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default: gearbif-run-<case name>)")
    parser.add_argument("--quick", action="store_true",
                        help="coarser grids and shorter records (a first look: under a "
                             "minute on 2 free cores once the kernels are compiled, longer "
                             "on shared ones)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="processes computing at once (default: the cores available; 1: in "
                             "this process)")
    parser.add_argument("--band", default=None, metavar="FROM:TO",
                        help="sweep and map band [Hz] (default: from the natural frequencies)")
    parser.add_argument("--max-periods", type=int, default=None, metavar="N",
                        help="evidence budget of every sweep and map point's verdict in mesh "
                             "periods (default: RunOptions.max_periods, smaller with --quick)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.set_defaults(handler=run)


def _band(text):
    parts = text.split(":")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise CaseError(f"--band: expected FROM:TO in Hz, got {text!r}") from None
    if not (0 < lo < hi < float("inf")):
        raise CaseError(f"--band: needs 0 < FROM < TO, got {text!r}")
    return lo, hi


def run(args: argparse.Namespace) -> int:
    from gearbif.model.casefile import load_case
    from gearbif.pipeline import RunOptions, format_summary, run_analysis

    if args.workers is not None and args.workers < 1:
        raise CaseError(f"--workers: must be an integer >= 1, got {args.workers}")
    if args.max_periods is not None and args.max_periods < 0:
        raise CaseError(f"--max-periods: must be an integer >= 0, got {args.max_periods}")
    case = with_condensation(load_case(args.case), args)
    options = None
    changes = {}
    if args.band is not None:
        changes["band"] = _band(args.band)
    if args.max_periods is not None:
        changes.update(max_periods=args.max_periods, map_max_periods=args.max_periods)
    if changes:
        options = RunOptions.quick(**changes) if args.quick else RunOptions(**changes)
    out = args.out or f"gearbif-run-{case.name}"

    def log(msg):
        print(f"gearbif run: {msg}", file=sys.stderr, flush=True)

    result = run_analysis(case, out, quick=args.quick, workers=args.workers, options=options,
                          progress=not args.no_progress, log=log, command_line=list(sys.argv))
    print(format_summary(result))
    return 0
