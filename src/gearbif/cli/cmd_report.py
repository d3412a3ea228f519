"""``gearbif report RESULT... --out report.html [--format md] [--title T]``: one analysis report.

RESULT: ``.npz`` result files (``gearbif simulate/sweep --out``), map store
directories (``gearbif map --out``), branch JSON files, a ``gearbif run``
output directory, case TOML files or built-in case names. The HTML report is
one self-contained file (figures embedded); ``--format md`` writes Markdown
with the figures in ``<stem>_files/``. The numbers go to ``<stem>.json``.
"""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "report", help="one HTML (or Markdown) report of results, with figures and JSON",
        description="Build one self-contained report (case, modes, sweeps, map, continuation, "
                    "special points, an example per distinct regime) from result files, map "
                    "directories, branch JSON files, a 'gearbif run' directory or case names.")
    parser.add_argument("results", nargs="+", metavar="RESULT",
                        help="result file (.npz, .json), map or run directory, case file or name")
    parser.add_argument("--out", default="report.html", metavar="FILE",
                        help="report file (default report.html; the JSON goes beside it)")
    parser.add_argument("--format", dest="fmt", choices=("html", "md"), default=None,
                        help="html (default, or from a .md --out) or md")
    parser.add_argument("--title", default=None, help="report title (default: 'gearbif report: CASE')")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from gearbif.cli.outputs import check_output_file
    from gearbif.plotting.report import build_report

    check_output_file("--out", args.out)
    fmt = args.fmt or ("md" if args.out.lower().endswith(".md") else "html")
    result = build_report(args.results, args.out, fmt=fmt, title=args.title)
    print(f"report written to {result.path} ({result.figures} figures; numbers in {result.json_path})")
    return 0
