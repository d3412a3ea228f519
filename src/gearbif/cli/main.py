"""The ``gearbif`` command: argument parsing, subcommand registry, error policy.

Subcommand registry
-------------------
Each subcommand lives in its own module ``gearbif/cli/cmd_<name>.py`` that
defines::

    def register(subparsers) -> None:
        parser = subparsers.add_parser("name", help="one line for 'gearbif -h'",
                                       description="...")
        parser.add_argument(...)
        parser.set_defaults(handler=run)      # every leaf parser sets a handler

    def run(args: argparse.Namespace) -> int:  # exit status, 0 = success
        ...

and is listed in :data:`COMMAND_MODULES` (their order is the order in
``gearbif -h``). To add a command, add its module and one line to that tuple.
A listed module that does not exist is skipped silently (so ``cmd_modes`` may
land later); any other import error inside a command module propagates.

Error policy
------------
Handlers do not catch errors caused by bad input: they raise
:class:`gearbif.model.case.CaseError` / ``ValueError`` / ``OSError`` (including
``FileNotFoundError``) with a one-line message, and :func:`main` prints
``gearbif: error: <message>`` on stderr and returns 2, never a traceback.
Control characters in a message are escaped. Argparse usage errors also return
2, with one line too (``gearbif CMD: error: <message> (see 'gearbif CMD -h')``,
no usage block). Warnings raised while a command runs are collected: after an
error they are dropped (one line only), after a successful run each distinct
one is printed as one line ``gearbif: warning:``.

A computation that ran on valid input but failed numerically (an integration
that reached its step limit, a step that became too small, a diverged or
non-finite state; a sweep with failed points; a continuation that ended in
error) is not bad input: the handler reports what it computed on stdout and
raises :class:`gearbif.integrate.result.FailedRunError`, and :func:`main`
prints ``gearbif: failed: <message>`` (one line naming the failure and where
it happened) on stderr and returns 3.

``KeyboardInterrupt`` returns 130 with one line; any other exception is a
bug: one line ``gearbif: internal error: ...`` and status 1. ``--debug`` (or
the environment variable ``GEARBIF_DEBUG=1``) re-raises every exception with
its traceback, for developers.

Exit statuses: 0 success, 1 internal error (a bug), 2 bad input or usage,
3 a computation failed numerically, 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from typing import Sequence

from gearbif._version import __version__
from gearbif.integrate.result import FailedRunError

COMMAND_MODULES: tuple[str, ...] = (
    "cmd_cases",
    "cmd_case",
    "cmd_modes",
    "cmd_simulate",
    "cmd_sweep",
    "cmd_map",
    "cmd_classify",
    "cmd_continue",
    "cmd_run",
    "cmd_report",
)
"""Subcommand modules in ``gearbif.cli``, each with ``register(subparsers)``."""

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_FAILED, EXIT_INTERRUPT = 0, 1, 2, 3, 130


def load_command_modules(names: Sequence[str] = COMMAND_MODULES) -> list:
    """Import the listed command modules, skipping those that do not exist."""
    modules = []
    for name in names:
        full = f"{__package__ or 'gearbif.cli'}.{name}"
        try:
            modules.append(importlib.import_module(full))
        except ModuleNotFoundError as exc:
            if exc.name != full:  # the module exists but something it imports does not
                raise
    return modules


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (status 2), no usage block."""

    def error(self, message: str):
        text = " ".join(message.split())
        self.exit(EXIT_USAGE, f"{self.prog}: error: {text} (see '{self.prog} -h')\n")


def build_parser(names: Sequence[str] = COMMAND_MODULES) -> argparse.ArgumentParser:
    """The top-level parser with every registered subcommand."""
    parser = OneLineParser(
        prog="gearbif",
        description="Nonlinear dynamics of planetary gears (Masoumi et al. 2015 model).",
    )
    parser.add_argument("--version", action="version", version=f"gearbif {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show tracebacks instead of one-line errors "
                             "(also: environment GEARBIF_DEBUG=1)")
    subparsers = parser.add_subparsers(title="commands", dest="command", metavar="COMMAND")
    subparsers.required = True
    for module in load_command_modules(names):
        module.register(subparsers)
    return parser


def _env_debug() -> bool:
    return os.environ.get("GEARBIF_DEBUG", "").strip().lower() not in ("", "0", "false", "no")


def printable(text: str) -> str:
    """``text`` with control characters escaped (``\\x1b``, ``\\t``): nothing raw reaches the
    terminal from a name or a file's contents."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror and exc.filename is not None:
        text = f"{exc.filename}: {exc.strerror}"
    else:
        text = str(exc).strip() or type(exc).__name__
    return printable(" | ".join(line.strip() for line in text.splitlines() if line.strip()))


_FIRST_CLASS_NOTICE = ".*First-class function type feature is experimental"


def _report_warnings(caught) -> None:
    """Warnings of a successful run, one line each (the same message once)."""
    seen = set()
    for w in caught:
        line = printable(" ".join(f"{w.category.__name__}: {w.message}".split()))
        if line not in seen:
            seen.add(line)
            print(f"gearbif: warning: {line}", file=sys.stderr)


def _exit_status(code: object) -> int:
    """The status of a SystemExit code, printing a string code as sys.exit does."""
    if code is None:
        return EXIT_OK
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return EXIT_INTERNAL


#: Commands that integrate in this process: with an empty kernel cache they start the
#: compile helper before reading their case (:func:`gearbif.kernels.compile_ahead.warm_up`).
#: ``sweep``, ``map`` and ``run`` compile in their worker pool's server instead.
WARM_UP_COMMANDS = frozenset({"simulate", "continue", "classify", "lyapunov"})
#: Commands that compile the integrator on first use (in this process or their workers).
COMPILING_COMMANDS = WARM_UP_COMMANDS | {"sweep", "map", "run"}

COLD_START_NOTICE = ("gearbif: first use of the numba kernels of this install: compiling "
                     "them (10-20 s, once; cached for later runs)")


def _warm_up_compiler(command: str) -> None:
    """On a cold start (nothing of the integrator cached for these sources): say so on a
    terminal, and start the compile helper for a single-process command. An optimisation
    and a notice only: any failure here leaves the command to compile by itself."""
    try:
        from gearbif.kernels import compile_ahead, rk
        from gearbif.kernels.caching import has_current_entry

        if has_current_entry(rk.integrate):
            return
        if hasattr(sys.stderr, "isatty") and sys.stderr.isatty():
            print(COLD_START_NOTICE, file=sys.stderr, flush=True)
        if command in WARM_UP_COMMANDS:
            compile_ahead.shared_helper()      # (cold: known already, the index read once)
    except Exception:  # pragma: no cover - the command compiles by itself
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``gearbif`` with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = _env_debug() or "--debug" in argv
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, usage errors (2)
            return _exit_status(exc.code)
        debug = debug or args.debug
        if args.command in COMPILING_COMMANDS:
            _warm_up_compiler(args.command)
        if debug:
            return int(args.handler(args) or 0)
        # warnings (numpy RuntimeWarnings, ...) become one line each after a successful run;
        # after an error only the error's one line is printed
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            # numba's notice on the first-class functions the integrator is built on
            # (kernels.gear_integrate): a design choice, not the user's concern
            warnings.filterwarnings("ignore", message=_FIRST_CLASS_NOTICE)
            status = int(args.handler(args) or 0)
        _report_warnings(caught)
        return status
    except SystemExit as exc:
        return _exit_status(exc.code)
    except KeyboardInterrupt:
        if debug:
            raise
        print("gearbif: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT
    except BrokenPipeError:
        # stdout closed early (e.g. `gearbif case show x | head`): stop quietly
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return EXIT_OK
    except FailedRunError as exc:  # a numerical failure, not bad input
        if debug:
            raise
        print(f"gearbif: failed: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILED
    except (ValueError, OSError) as exc:  # CaseError is a ValueError
        if debug:
            raise
        print(f"gearbif: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # a bug: one line, the traceback with --debug
        if debug:
            raise
        print(f"gearbif: internal error: {type(exc).__name__}: {_one_line(exc)} "
              f"(rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    raise SystemExit(main())
