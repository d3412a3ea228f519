"""``gearbif case show|check CASE``, ``gearbif case reference``: print, validate, document cases.

``show`` prints the canonical TOML with each key's unit as a comment (it loads
back to the same case); ``check`` validates a file and the model it assembles;
``reference`` prints the case-file reference (``docs/CASE_FILE.md``) generated
from the schema the reader validates with.
"""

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
        "show", help="print the canonical TOML of a case, with units",
        description="Print the canonical TOML of a case with the unit of every key as a "
                    "comment; it loads back to the same case.")
    show.add_argument("case", metavar="CASE", help=_CASE_HELP)
    show.set_defaults(handler=run_show)

    check = actions.add_parser(
        "check", help="validate a case file",
        description="Validate a case (the file and the assembled model: static equilibrium "
                    "within the small-displacement range); exit status 0 if valid, 2 with a "
                    "one-line error if not.")
    check.add_argument("case", metavar="CASE", help=_CASE_HELP)
    check.set_defaults(handler=run_check)

    reference = actions.add_parser(
        "reference", help="print the case-file reference (every key, unit, default, range)",
        description="Print the case-file reference in Markdown: every table and key with its "
                    "type, unit, default, allowed range and meaning, generated from the schema "
                    "that validates case files (the text of docs/CASE_FILE.md).")
    reference.set_defaults(handler=run_reference)


def run_show(args: argparse.Namespace) -> int:
    sys.stdout.write(dumps_case(load_case(args.case), comments=True))
    return 0


def run_check(args: argparse.Namespace) -> int:
    from gearbif.model.gear_model import build_model

    case = load_case(args.case)
    model = build_model(case)   # the checks of the assembled model too (static state, limits)
    dofs = 3 * case.planets + 9
    print(f"{args.case}: ok (case '{case.name}', {case.planets} planets, {dofs} DOFs, "
          f"{dofs - len(case.locked)} free)")
    if model.condensation is not None:
        print(model.condensation.summary())
    return 0


def run_reference(args: argparse.Namespace) -> int:
    from gearbif.model.casefile_doc import reference_markdown

    sys.stdout.write(reference_markdown())
    return 0
