"""examples/van_der_pol.py runs standalone and reproduces the known van der Pol values."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_van_der_pol_example():
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "van_der_pol.py")],
                         capture_output=True, text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    (hopf,) = out["hopf"]
    assert abs(hopf["mu"]) < 1e-9 and abs(hopf["omega"] - 1) < 1e-9
    assert abs(out["period_at_1_error"]) < 1e-9
    assert out["stable"] and out["status"] == ["bound", "bound"]
    for row in out["small_mu"]:
        assert abs(row["difference"]) <= 5e-3 * row["mu"] ** 6 + 1e-9
    big = [row for row in out["large_mu"] if row["mu"] >= 5]
    assert big and all(abs(row["difference"]) * row["mu"] < 2.0 for row in big)
    assert math.isfinite(out["seconds"]) and out["gearbif_version"]
