"""``--condense-above HZ``: quasi-static condensation of the stiff support modes from the command line.

The same as ``[constraints] condense_above_hz`` in the case file (which it
overrides); the case saved with every result carries it, so the provenance
says which model was run. Every command that builds a condensed model prints
what was condensed and how far the remaining natural frequencies moved
(:meth:`gearbif.model.condensation.Condensation.summary`) on standard error.
"""

from __future__ import annotations

import argparse
import sys

from gearbif.model.case import CaseError

HELP = ("condense quasi-statically the coordinates carrying the modes above HZ [Hz] (e.g. "
        "1e5: the ring rotation at 183 kHz of the paper case): fewer integration steps, "
        "the remaining natural frequencies shift by the printed amount (default: the case "
        "file's [constraints] condense_above_hz, else nothing condensed)")


def add_condense_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--condense-above", type=float, default=None, metavar="HZ", help=HELP)


def with_condensation(case, args: argparse.Namespace, quiet: bool = False):
    """``case`` with ``--condense-above`` applied (checked); prints the reduction's summary."""
    from gearbif.model.gear_model import build_model
    from gearbif.model.limits import check_range

    hz = getattr(args, "condense_above", None)
    if hz is not None:
        if not (hz == hz and abs(hz) != float("inf") and hz > 0):
            raise CaseError(f"--condense-above: must be a positive finite frequency [Hz], got {hz}")
        case = case.with_(condense_above_hz=check_range(float(hz), "--condense-above",
                                                        "cutoff_frequency"))
    if case.condense_above_hz is None:
        return case
    try:
        model = build_model(case)
    except CaseError as exc:
        if hz is None:
            raise
        raise CaseError(str(exc).replace("constraints.condense_above_hz", "--condense-above")) from None
    if not quiet:
        print(model.condensation.summary(), file=sys.stderr)
    return case
