"""A cold start (nothing of the integrator cached for these sources) on the command line:
a one-line notice on a terminal, and the compile helper started for the commands that
compile in their own process (:func:`gearbif.cli.main._warm_up_compiler`)."""

from __future__ import annotations

import io

import pytest

from gearbif.cli import main as cli_main
from gearbif.kernels import caching, compile_ahead


class _Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def started(monkeypatch):
    calls = []
    monkeypatch.setattr(compile_ahead, "shared_helper", lambda: calls.append(1) or None)
    return calls


@pytest.mark.parametrize("command", sorted(cli_main.COMPILING_COMMANDS))
def test_a_cold_start_says_so_on_a_terminal(monkeypatch, started, command):
    monkeypatch.setattr(caching, "has_current_entry", lambda d: False)
    err = _Terminal()
    monkeypatch.setattr("sys.stderr", err)
    cli_main._warm_up_compiler(command)
    assert err.getvalue() == cli_main.COLD_START_NOTICE + "\n"
    assert len(started) == (1 if command in cli_main.WARM_UP_COMMANDS else 0)


def test_no_notice_off_a_terminal_and_none_when_warm(monkeypatch, started):
    monkeypatch.setattr(caching, "has_current_entry", lambda d: False)
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    cli_main._warm_up_compiler("simulate")
    assert err.getvalue() == "" and len(started) == 1       # the helper, silently
    monkeypatch.setattr(caching, "has_current_entry", lambda d: True)
    term = _Terminal()
    monkeypatch.setattr("sys.stderr", term)
    cli_main._warm_up_compiler("simulate")
    assert term.getvalue() == "" and len(started) == 1      # warm: nothing at all


def test_commands_that_compile_nothing_are_not_listed():
    assert {"cases", "case", "modes", "report"}.isdisjoint(cli_main.COMPILING_COMMANDS)
    assert cli_main.WARM_UP_COMMANDS < cli_main.COMPILING_COMMANDS
