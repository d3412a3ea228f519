"""Commands that need no kernels start without numba, scipy or matplotlib (no timing here:
the start-up times are measured by benchmarks/bench_startup.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
HEAVY = ("numba", "llvmlite", "scipy", "matplotlib")

PROBE = """
import contextlib, io, json, sys
from gearbif.cli.main import main
with contextlib.redirect_stdout(io.StringIO()):
    status = main(sys.argv[1:])
print(json.dumps({"status": status, "loaded": [m for m in %r if m in sys.modules]}))
""" % (HEAVY,)


def loaded_by(*args: str) -> dict:
    """Exit status of ``gearbif ARGS`` in a fresh interpreter and the heavy modules it loaded."""
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    env.pop("GEARBIF_DEBUG", None)
    out = subprocess.run([sys.executable, "-c", PROBE, *args], capture_output=True, text=True,
                         env=env, timeout=120, check=True).stdout
    return json.loads(out.splitlines()[-1])


@pytest.mark.parametrize("args", [("cases",), ("--help",), ("--version",),
                                  ("case", "show", "masoumi2015-rotational"),
                                  ("case", "reference"), ("simulate", "--help")])
def test_commands_without_kernels_do_not_import_numba_scipy_or_matplotlib(args):
    result = loaded_by(*args)
    assert result["status"] == 0
    assert result["loaded"] == [], f"gearbif {' '.join(args)} imported {result['loaded']}"


def test_case_check_assembles_the_model_without_numba():
    result = loaded_by("case", "check", "masoumi2015-rotational")
    assert result["status"] == 0
    assert "numba" not in result["loaded"] and "matplotlib" not in result["loaded"]


def test_the_probe_sees_what_a_simulation_loads():
    """The check can fail: a command that integrates does load numba."""
    result = loaded_by("simulate", "masoumi2015-rotational", "--mesh-frequency", "1800",
                       "--transient", "1", "--periods", "1")
    assert result["status"] == 0 and "numba" in result["loaded"]
