"""Shared test fixtures: the rotational paper case and its primary-resonance branch (computed
once per test run), the process tree of a command started by a test (POSIX ``ps``), a CLI runner."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gearbif import build_model, load_case
from gearbif.bifurcation import continue_orbits

# in CI a skip for a missing dependency is a failure (see strict_skips)
from strict_skips import pytest_make_collect_report, pytest_runtest_makereport  # noqa: F401

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture(scope="session")
def rot_model():
    """The rotational paper case (Tables 1-3, Section 5)."""
    return build_model(load_case("masoumi2015-rotational"))


@pytest.fixture(scope="session")
def rot_branch(rot_model):
    """Period-1 branch of the rotational case from 1500 to 1950 Hz (through both folds)."""
    return continue_orbits(rot_model, 1500.0, 1950.0)


@pytest.fixture(scope="session")
def default_verdict():
    """``default_verdict(case_name, f_hz)``: the verdict with default options, computed once per run.

    The chaotic reference points of docs/REGIMES.md cost tens of seconds each; the
    tests that need the same verdict share it.
    """
    from gearbif.analysis.verdict import classify_operating_point

    cache = {}

    def get(case_name: str, f_hz: float):
        key = (case_name, float(f_hz))
        if key not in cache:
            cache[key] = classify_operating_point(case_name, float(f_hz))
        return cache[key]
    return get


def _process_table() -> dict:
    """pid -> (parent pid, state) of every process (``ps -A -o pid=,ppid=,stat=``)."""
    out = subprocess.run(["ps", "-A", "-o", "pid=,ppid=,stat="], capture_output=True, text=True,
                         check=True).stdout
    table = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 3:
            table[int(parts[0])] = (int(parts[1]), parts[2])
    return table


class ProcessTree:
    """Start a ``gearbif`` command, find its descendants, kill it, watch them die."""

    def __init__(self):
        self.started: list[subprocess.Popen] = []
        self.seen: set[int] = set()

    def start(self, *args: str) -> subprocess.Popen:
        env = {**os.environ, "PYTHONPATH": str(SRC)}
        env.pop("GEARBIF_DEBUG", None)
        proc = subprocess.Popen([sys.executable, "-m", "gearbif.cli", *args], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.started.append(proc)
        return proc

    def descendants(self, pid: int) -> set[int]:
        table = _process_table()
        found, frontier = set(), {pid}
        while frontier:
            frontier = {p for p, (ppid, _) in table.items() if ppid in frontier and p not in found}
            found |= frontier
        self.seen |= found
        return found

    @staticmethod
    def living(pids) -> set[int]:
        """The pids that still run (zombies have exited and count as dead)."""
        table = _process_table()
        return {p for p in pids if p in table and not table[p][1].startswith("Z")}

    def wait_for_descendants(self, proc, count: int, timeout: float) -> set[int]:
        """Descendants of ``proc`` once there are ``count`` of them (fails after ``timeout`` s)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            kids = self.descendants(proc.pid)
            if len(kids) >= count:
                return kids
            if proc.poll() is not None:
                pytest.fail(f"the command ended early ({proc.returncode}): "
                            f"{proc.stderr.read().decode(errors='replace')[-500:]}")
            time.sleep(0.2)
        pytest.fail(f"only {len(self.descendants(proc.pid))} of {count} descendants after {timeout} s")

    def wait_gone(self, pids, timeout: float) -> set[int]:
        """The pids still living after waiting up to ``timeout`` s for them to exit."""
        end = time.monotonic() + timeout
        alive = self.living(pids)
        while alive and time.monotonic() < end:
            time.sleep(0.2)
            alive = self.living(alive)
        return alive

    def cleanup(self) -> None:
        for proc in self.started:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            proc.stderr.close()
        for pid in self.living(self.seen):   # only processes this test started
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


@pytest.fixture
def process_tree():
    tree = ProcessTree()
    try:
        yield tree
    finally:
        tree.cleanup()


@pytest.fixture(autouse=True)
def _no_debug_env(monkeypatch):
    """CLI tests check the one-line error policy, which GEARBIF_DEBUG=1 turns off."""
    monkeypatch.delenv("GEARBIF_DEBUG", raising=False)


class CliRunner:
    """``gearbif`` in this process: ``run`` returns (status, stdout, stderr)."""

    def __init__(self, capsys):
        self.capsys = capsys

    def run(self, *args: str) -> tuple[int, str, str]:
        from gearbif.cli import main as cli_main

        status = cli_main.main(list(args))
        out, err = self.capsys.readouterr()
        return status, out, err

    def refused(self, *args: str) -> str:
        """A command that must be refused: status 2, nothing on stdout, one line on stderr."""
        status, out, err = self.run(*args)
        assert status == 2, (status, err)
        assert out == "" and err.count("\n") == 1 and err.endswith("\n"), err
        assert "Traceback" not in err and "internal error" not in err
        return err


@pytest.fixture
def cli(capsys):
    return CliRunner(capsys)
