"""``gearbif modes CASE [--json] [--plot FILE.png]``: natural frequencies and mode classes.

The modes are those of the linearised model (mean mesh stiffness, all teeth in
contact) on the free coordinates, from :func:`gearbif.model.modal.modal_analysis`.
Repeated frequencies are grouped and labelled with the classes of Lin & Parker
(rotational, translational, planet; ``rigid`` at 0 Hz; ``mixed`` otherwise).

Text output: one line per distinct frequency (frequency, multiplicity, kind).
``--json``: one JSON object with ``case``, ``gearbif_version``, ``dof_names``
(free coordinates), ``locked``, ``frequencies_hz`` (all, ascending, repeated
ones listed each time), ``modes`` (``frequency_hz``, ``multiplicity``, ``kind``,
``indices`` into ``frequencies_hz``) and ``status``.
"""

from __future__ import annotations

import argparse
import json
import sys

from gearbif.cli.condensing import add_condense_option, with_condensation
from gearbif._version import __version__
from gearbif.cli.outputs import check_output_file
from gearbif.model.case import CaseError
from gearbif.model.casefile import load_case

_CASE_HELP = "a built-in case name (see 'gearbif cases') or a TOML case file"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "modes", help="natural frequencies and mode classes of a case",
        description="Natural frequencies of the linearised model (mean mesh stiffness, all "
                    "teeth in contact), grouped by multiplicity and labelled rotational, "
                    "translational, planet (Lin & Parker), rigid (0 Hz) or mixed.")
    parser.add_argument("case", metavar="CASE", help=_CASE_HELP)
    add_condense_option(parser)
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of the table")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="also write a plot of the lowest mode shapes (paper Fig. 6 style)")
    parser.add_argument("--count", type=int, default=6, metavar="K",
                        help="number of mode shapes in --plot (default %(default)s)")
    parser.set_defaults(handler=run)


def compute_modes(case):
    """ModalResult of a case; a failing or non-finite eigen-solution is a CaseError."""
    import numpy as np

    from gearbif.model.assembly import linear_model
    from gearbif.model.modal import modal_analysis

    lin = linear_model(case)
    try:
        modal = modal_analysis(lin)
    except np.linalg.LinAlgError as exc:
        raise CaseError(f"case '{case.name}': the eigenvalue problem could not be solved "
                        f"({str(exc).strip() or 'singular system'})") from None
    if not np.all(np.isfinite(modal.frequencies_hz)):
        raise CaseError(f"case '{case.name}': non-finite natural frequencies (singular system)")
    return modal


def modes_document(case, modal) -> dict:
    """The JSON object printed by ``gearbif modes --json``."""
    return {
        "case": case.name,
        "gearbif_version": __version__,
        "status": modal.status,
        "dof_names": list(modal.dof_names),
        "locked": list(case.locked),
        "frequencies_hz": [float(f) for f in modal.frequencies_hz],
        "modes": [g.to_dict() for g in modal.groups],
    }


def format_table(case, modal) -> str:
    """Text table: frequency [Hz], multiplicity, kind (one line per distinct frequency)."""
    n_free = len(modal.dof_names)
    lines = [f"case '{case.name}': {case.planets} planets, {3 * case.planets + 9} DOFs, "
             f"{n_free} free",
             f"{'mode':>5}  {'frequency [Hz]':>15}  {'multiplicity':>12}  kind"]
    for g in modal.groups:
        first = g.indices[0] + 1
        label = f"{first}" if g.multiplicity == 1 else f"{first}-{g.indices[-1] + 1}"
        lines.append(f"{label:>5}  {g.frequency_hz:15.2f}  {g.multiplicity:12d}  {g.kind}")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    if args.count < 1:
        raise CaseError(f"--count: must be a positive integer, got {args.count}")
    check_output_file("--plot", args.plot, (".png",))
    case = with_condensation(load_case(args.case), args)
    modal = compute_modes(case)
    if args.plot:
        from gearbif.plotting.modes import plot_mode_shapes

        plot_mode_shapes(modal, case, count=args.count, path=args.plot)
    if args.json:
        sys.stdout.write(json.dumps(modes_document(case, modal), allow_nan=False) + "\n")
    else:
        sys.stdout.write(format_table(case, modal))
        if args.plot:
            print(f"mode shapes written to {args.plot}")
    return 0
