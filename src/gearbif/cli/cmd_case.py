"""``gearbif case show|check CASE``: print or validate a case (built-in name or TOML file)."""

from __future__ import annotations

import argparse
import sys

from gearbif.model.casefile import dumps_case, load_case

_CASE_HELP = "a built-in case name (see 'gearbif cases') or a TOML case file"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "case", help="show or check a case",
        description="Show or check a case given by built-in name or TOML file.")
    actions = parser.add_subparsers(title="actions", dest="action", metavar="ACTION")
    actions.required = True

    show = actions.add_parser(
        "show", help="print the canonical TOML of a case",
        description="Print the canonical TOML of a case; it loads back to the same case.")
    show.add_argument("case", metavar="CASE", help=_CASE_HELP)
    show.set_defaults(handler=run_show)

    check = actions.add_parser(
        "check", help="validate a case file",
        description="Validate a case (the file and the assembled model: static equilibrium "
                    "within the small-displacement range); exit status 0 if valid, 2 with a "
                    "one-line error if not.")
    check.add_argument("case", metavar="CASE", help=_CASE_HELP)
    check.set_defaults(handler=run_check)


def run_show(args: argparse.Namespace) -> int:
    sys.stdout.write(dumps_case(load_case(args.case)))
    return 0


def run_check(args: argparse.Namespace) -> int:
    from gearbif.model.gear_model import build_model

    case = load_case(args.case)
    build_model(case)   # the checks of the assembled model too (static state, limits)
    dofs = 3 * case.planets + 9
    print(f"{args.case}: ok (case '{case.name}', {case.planets} planets, {dofs} DOFs, "
          f"{dofs - len(case.locked)} free)")
    return 0
