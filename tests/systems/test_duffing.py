"""The Duffing example: folds against harmonic balance and a brute-force sweep; the cache.

x'' + 0.1 x' + x + x^3 = 0.2 cos(omega t). First-harmonic balance x = a cos(omega t - phi):
a^2 [(1 - omega^2 + 3 a^2 / 4)^2 + (0.1 omega)^2] = 0.2^2; its turning points in omega
are estimates of the folds (measured: within 0.3 % of the shooting folds). The sweep
simulates up and down in omega in steps of 1e-3 near the folds (each step continues
from the last state, 200 periods) and finds the jumps within a step of the folds.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from examples_path import EXAMPLES, load_example

from gearbif.bifurcation import SystemBranchOptions, continue_system
from gearbif.integrate.system_flow import system_flow
from gearbif.systems import compile_system

ex = load_example("duffing")
C, F = 0.1, 0.2


def harmonic_balance_folds():
    a = np.linspace(0.05, 3.0, 400001)
    K = 1 + 0.75 * a ** 2
    B = 2 * K - C ** 2
    disc = B ** 2 - 4 * (K ** 2 - F ** 2 / a ** 2)
    folds = []
    for sgn in (1, -1):
        with np.errstate(invalid="ignore"):
            w = np.sqrt((B + sgn * np.sqrt(disc)) / 2)
        dw = np.diff(w)
        turn = np.where(np.sign(dw[1:]) * np.sign(dw[:-1]) < 0)[0]
        folds += [w[i + 1] for i in turn if w[i + 1] > 1.0]
    lower = min(folds)
    upper = max(folds)
    return lower, upper


def sweep_amplitudes(csys, omegas, y):
    out = []
    for w in omegas:
        p = csys.params(omega=w)
        T = 2 * np.pi / w
        y = system_flow(csys, p, y, 0.0, 200 * T, rtol=1e-8, atol=1e-10).y_end
        ts = np.linspace(0, T, 65)
        r = system_flow(csys, p, y, 0.0, T, rtol=1e-8, atol=1e-10, t_out=ts)
        out.append(np.abs(r.y_out[:, 0]).max())
        y = r.y_end
    return np.array(out)


def run_example():
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.run([sys.executable, str(EXAMPLES / "duffing.py")], capture_output=True,
                          text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def cache_files(folder):
    """numba's cache files of the generated module (beside it, or under NUMBA_CACHE_DIR)."""
    roots = [folder] + ([Path(os.environ["NUMBA_CACHE_DIR"])]
                        if os.environ.get("NUMBA_CACHE_DIR") else [])
    return {str(p): p.stat().st_mtime_ns for root in roots for p in root.rglob("*")
            if p.suffix in (".nbi", ".nbc") and folder.name in str(p)}


@pytest.mark.slow
def test_duffing_example_folds_and_cache():
    first = run_example()
    folds = first["folds"]
    assert len(folds) == 2 and folds == sorted(folds)
    assert first["status"] == "bound" and first["omega_end"] == 2.0
    lower, upper = harmonic_balance_folds()
    print("folds", folds, "harmonic balance", lower, upper)
    assert abs(folds[0] - lower) < 0.01 * lower
    assert abs(folds[1] - upper) < 0.01 * upper
    assert 1.2 < folds[0] < 1.3 and 1.5 < folds[1] < 1.7
    # the second process compiles nothing: numba's cache files of the generated module stay
    csys = compile_system(ex.DUFFING)
    before = cache_files(csys.module_path)
    assert any(name.endswith(".nbi") for name in before)
    second = run_example()
    assert second["folds"] == folds
    assert cache_files(csys.module_path) == before


@pytest.mark.slow
def test_duffing_folds_bracketed_by_a_sweep():
    csys = compile_system(ex.DUFFING)
    folds = continue_system(csys, "omega", 0.8, 2.0,
                            options=SystemBranchOptions(ds=0.05, ds_max=0.2)).folds
    step = 1e-3
    up = np.r_[np.arange(1.2, 1.50, 0.02), np.arange(1.50, 1.535, step)]
    a = sweep_amplitudes(csys, up, np.zeros(2))
    j = int(np.argmax(a[:-1] / a[1:]))          # the jump down from the upper branch
    assert a[j] / a[j + 1] > 3
    # near a fold the transient is slow (the orbit's ghost): the jump is seen within a step
    assert abs(folds[1] - 0.5 * (up[j] + up[j + 1])) <= 1.5 * step
    down = np.r_[np.arange(1.6, 1.27, -0.02), np.arange(1.27, 1.24, -step)]
    a = sweep_amplitudes(csys, down, np.zeros(2))
    j = int(np.argmax(a[1:] / a[:-1]))          # the jump up from the lower branch
    assert a[j + 1] / a[j] > 1.5
    assert abs(folds[0] - 0.5 * (down[j] + down[j + 1])) <= 1.5 * step


def test_branch_in_user_units_whatever_the_engine_scaling():
    """p_ref only rescales the engine's parameter: the branch and folds stay in user units."""
    csys = compile_system(ex.DUFFING)
    a = continue_system(csys, "omega", 0.8, 2.0, options=SystemBranchOptions(ds=0.05, ds_max=0.2))
    b = continue_system(csys, "omega", 0.8, 2.0,
                        options=SystemBranchOptions(ds=0.05, ds_max=0.2, p_ref=0.5))
    assert a.p[0] == b.p[0] == 0.8 and a.p[-1] == b.p[-1] == 2.0
    np.testing.assert_allclose(b.folds, a.folds, rtol=1e-8)
    np.testing.assert_allclose(b.engine.p * 0.5, b.p)
    assert a.parameter == "omega" and a.unit == "rad/s" and a.parameters["F"] == 0.2
    assert a.to_dict()["source_hash"] == csys.source_hash
