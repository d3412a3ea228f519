"""Compiling the integrator ahead in a second process (:mod:`gearbif.kernels.compile_ahead`).

The second process is useful only if it compiles exactly the specialisation
that this process will ask for: the argument types computed from the
signatures before any pointer exists must be those numba derives from the
actual call. It must write them into the on-disk cache, and it must not be
started when there is nothing to compile.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from numba import typeof

from gearbif import build_model, load_case
from gearbif.integrate.flow import gear_flow
from gearbif.kernels import compile_ahead, rk
from gearbif.kernels import gear as gk
from gearbif.kernels import gear_integrate as gi


@pytest.fixture(scope="module")
def rot_model():
    return build_model(load_case("masoumi2015-rotational"))


def _run_a_flow(model, args):
    """A short flow, so that the gear kernels are compiled (or loaded) in this process."""
    assert gear_flow(model, args, model.equilibrium_state(), 0.0, 0.01, rtol=1e-8, atol=1e-14).ok


@pytest.mark.parametrize("with_v", [False, True])
def test_types_computed_ahead_are_those_of_the_call(rot_model, with_v):
    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    y0 = rot_model.equilibrium_state()
    V0 = np.eye(y0.size) if with_v else None
    assert gear_flow(rot_model, args, y0, 0.0, 0.01, rtol=1e-8, atol=1e-14, V0=V0).ok
    n = y0.size
    mode = np.ones(rot_model.n_mesh, dtype=np.int64)
    ctrl = rk.step_control("dop853", 1e-8, 1e-14, n)
    values = gi._probe_values(y0, mode, ctrl, np.zeros(2 * rot_model.n_mesh, dtype=np.int64),
                              np.zeros(rk.N_COUNTERS, dtype=np.int64))
    ahead = gi._ready_types(args, values)
    # the very specialisation the flow compiled (or loaded), not a near miss
    assert ahead in rk.integrate.overloads
    system = gi.gear_callables(args, y0.size if with_v else 0)
    pair = gi.gear_pair(args, ctrl.method)
    assert ahead == tuple(typeof(x) for x in (*system, args, *values, pair))


@pytest.mark.parametrize("m", [1, 2])
def test_the_lyapunov_kernel_compiled_ahead_is_the_one_called(rot_model, m):
    """The Benettin kernels are compiled from the integrator's declared pointer type while
    the integrator itself is compiled elsewhere: the declared argument types must be those
    of the call (one vector of a full model: the tangent in the state; more: the matrix
    path), or the call would compile the kernel a second time."""
    from gearbif.analysis.lyapunov import gear_lyapunov
    from gearbif.kernels.lyapunov import benettin_qr, benettin_tangent

    res = gear_lyapunov(rot_model, 1800.0, m=m, transient_periods=1, periods=12, align_periods=2)
    assert res.status == "ok"
    y0 = rot_model.equilibrium_state()
    n = y0.size
    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    ctrl = rk.step_control("dop853", 1e-8, 1e-14, n)
    values = gi._probe_values(y0, np.ones(rot_model.n_mesh, dtype=np.int64), ctrl,
                              np.zeros(2 * rot_model.n_mesh, dtype=np.int64),
                              np.zeros(rk.N_COUNTERS, dtype=np.int64))
    ready = gi._ready_types(args, values)
    assert rk.integrate.overloads[ready].signature.return_type == gi.INTEGRATE_RETURN
    kernel, declared = ((benettin_tangent, gi._tangent_kernel_types(ready)) if m == 1
                        else (benettin_qr, gi._benettin_types(ready)))
    assert declared in kernel.overloads
    assert [sig for sig in kernel.overloads if sig[0] == declared[0]] == [declared]


def test_nothing_is_started_for_a_compiled_kernel(rot_model):
    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    _run_a_flow(rot_model, args)
    sig = next(iter(gk.rhs_full.overloads))
    assert compile_ahead.start(gk.rhs_full, sig).process is None
    assert compile_ahead.AheadCompilation(None).finish() is False


def test_switched_off_by_the_environment(monkeypatch, rot_model):
    monkeypatch.setenv(compile_ahead.ENV_SWITCH, "0")
    assert not compile_ahead.enabled()
    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    types_ = (typeof(args),)
    assert compile_ahead.start(gk.mode_from_state_full, types_).process is None


def test_the_second_process_writes_the_cache(tmp_path, rot_model):
    """A kernel handed over by its types is compiled into the cache of the second process.

    The second process uses a fresh ``NUMBA_CACHE_DIR``; a third process with the
    same directory then loads the kernel from it instead of compiling it.
    """
    from numba import types
    sig = (types.int64, types.int64, types.float64, types.float64[::1], types.int64[::1],
           typeof(rot_model.args(1800.0, rot_model.case.sun_torque)))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    handle = compile_ahead.AheadCompilation(compile_ahead.spawn(gk.gear_on_event, sig, env))
    assert handle.process is not None
    assert handle.finish(timeout=300)
    assert list(tmp_path.rglob("gear.gear_on_event-*.nbi")), list(tmp_path.rglob("*"))
    code = ("import json, numpy as np, gearbif\n"
            "from gearbif.kernels import gear\n"
            "m = gearbif.build_model(gearbif.load_case('masoumi2015-rotational'))\n"
            "a = m.args(1800.0, m.case.sun_torque)\n"
            "mode = np.ones(m.n_mesh, dtype=np.int64)\n"
            "gear.gear_on_event(0, 1, 0.0, np.zeros(2 * m.n), mode, a)\n"
            "s = gear.gear_on_event.stats\n"
            "print(json.dumps([sum(s.cache_hits.values()), sum(s.cache_misses.values())]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, env=env, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[1, 0]", out.stderr[-2000:]


def test_a_cancelled_second_process_is_stopped(tmp_path, rot_model):
    """Ctrl-C or an error in this process stops the second one instead of leaving it running."""
    from numba import types
    sig = (types.int64, types.int64, types.float64, types.float64[::1], types.int64[::1],
           typeof(rot_model.args(1800.0, rot_model.case.sun_torque)))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    handle = compile_ahead.AheadCompilation(compile_ahead.spawn(gk.gear_on_event, sig, env))
    process = handle.process
    handle.cancel()
    assert handle.process is None and process.returncode is not None
    assert handle.finish() is False


def test_what_a_cold_start_compiles_while_waiting_is_chosen_by_name():
    # the default is what the verdicts need; a command run in this process (the CLI
    # tests) may have chosen otherwise since
    assert gi.DEFAULT_COLD_EXTRAS == {"jacobian_product", "lyapunov"}
    saved = set(gi._COLD_EXTRAS)
    try:
        gi.compile_while_waiting("jacobian_product")
        assert gi._COLD_EXTRAS == {"jacobian_product"}
        gi.compile_while_waiting("jacobian_product", "lyapunov_spectrum")
        assert gi._COLD_EXTRAS == {"jacobian_product", "lyapunov_spectrum"}
        gi.compile_while_waiting()
        assert not gi._COLD_EXTRAS
        with pytest.raises(ValueError, match="unknown kernels"):
            gi.compile_while_waiting("everything")
    finally:
        gi.compile_while_waiting(*saved)
