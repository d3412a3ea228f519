"""The backlash and impact oscillator examples run as scripts and print consistent JSON."""

import json
import math
import os
import subprocess
import sys

import pytest
from examples_path import EXAMPLES


def run(name):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py")], capture_output=True,
                          text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_backlash_example_obeys_liouville():
    out = run("backlash_oscillator")
    assert out["status"] == "converged"
    assert out["crossings"] == {"upper_contact": {"rising": 1, "falling": 1},
                                "lower_contact": {"rising": 1, "falling": 1}}
    # every saltation matrix has determinant 1 (the field jumps in the velocity equation
    # only), so det M = exp(-c T - c_c t_contact)
    mu = [complex(*m) for m in out["multipliers"]]
    det = abs(mu[0] * mu[1])
    expected = math.exp(-0.02 * out["period"] - 0.05 * out["time_in_contact"])
    assert math.isclose(det, expected, rel_tol=1e-8)
    assert out["branch_status"] == "bound" and out["branch_points"] > 5


def test_impact_example_one_impact_per_period():
    out = run("impact_oscillator")
    assert out["status"] == "converged"
    assert out["impacts_per_period"] == 1 and out["impact_velocity"][0] > 0
    assert max(math.hypot(*m) for m in out["multipliers"]) < 1
