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


def _helper_env(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    return env


def test_the_second_process_writes_the_cache(tmp_path, rot_model):
    """A kernel handed over by its types is compiled into the cache of the second process.

    The second process uses a fresh ``NUMBA_CACHE_DIR``; a third process with the
    same directory then loads the kernel from it instead of compiling it.
    """
    from numba import types
    sig = (types.int64, types.int64, types.float64, types.float64[::1], types.int64[::1],
           typeof(rot_model.args(1800.0, rot_model.case.sun_torque)))
    env = _helper_env(tmp_path)
    helper = compile_ahead.CompileHelper.start(env)
    try:
        job = helper.submit(gk.gear_on_event, sig)
        assert job == 0
        assert helper.wait(job, timeout=300)
        assert helper.idle()
    finally:
        helper.close()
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


def _copy_types(*dtypes):
    from numba import types
    return [(types.Array(getattr(types, d), 1, "C"),) * 2 for d in dtypes]


def test_the_helper_answers_each_kernel_in_turn_and_survives_a_failed_one(tmp_path):
    """Jobs are numbered in the order handed over; a kernel that does not compile is
    answered False and the next one still compiles."""
    from numba import types
    from gearbif.kernels import stages

    helper = compile_ahead.CompileHelper.start(_helper_env(tmp_path), warm=())
    try:
        good = _copy_types("int16", "uint16")
        jobs = [helper.submit(stages.copy_into, good[0]),
                helper.submit(stages.copy_into, (types.float64, types.unicode_type)),
                helper.submit(stages.copy_into, good[1])]
        assert jobs == [0, 1, 2]
        assert helper.wait(2, timeout=300) is True
        assert helper.wait(1) is False
        assert helper.wait(0) is True
        assert helper.idle() and helper.alive
        assert helper.wait() is False           # all of them: one failed
    finally:
        helper.close()
    helper.process.wait(timeout=60)
    assert not helper.alive                     # ends once its input is closed
    index = list(tmp_path.rglob("stages.copy_into-*.nbi"))
    assert len(index) == 1


def test_a_kernel_a_fresh_interpreter_cannot_find_is_not_handed_over(tmp_path, monkeypatch):
    from numba import njit, types

    @njit
    def local(x):
        return x

    assert compile_ahead.job_payload(local, (types.int64,)) is None
    from numba.core.caching import NullCache

    from gearbif.kernels import stages
    sig = (types.int64[::1],) * 2
    assert compile_ahead.job_payload(stages.copy_into, sig) is not None
    monkeypatch.setattr(stages.copy_into, "_cache", NullCache())   # found, but no disk cache:
    assert compile_ahead.job_payload(stages.copy_into, sig) is None  # its compile would be lost
    helper = compile_ahead.CompileHelper.start(_helper_env(tmp_path), warm=())
    try:
        assert helper.submit(local, (types.int64,)) is None
        assert helper.idle()
    finally:
        helper.cancel()


class _SlowKernel:
    """A job only this process can take (not reachable by name), compiling for 0.5 s."""

    def __init__(self):
        self.overloads, self.compiled = {}, []

    def py_func(self):
        pass

    def compile(self, arg_types):
        import time

        time.sleep(0.5)
        self.compiled.append(arg_types)


def test_compile_shared_divides_the_jobs_and_compiles_each_once(tmp_path):
    """This process takes jobs from the front, the idle helper from the back; together
    they compile every job exactly once."""
    from gearbif.kernels import stages

    sigs = _copy_types("int8", "uint8", "int32", "uint32", "float32")
    fresh = [s for s in sigs if s not in stages.copy_into.overloads]
    slow = _SlowKernel()        # first, and this process's alone: the watcher meanwhile
    helper = compile_ahead.CompileHelper.start(_helper_env(tmp_path), warm=())
    try:
        done = compile_ahead.compile_shared(
            [(slow, ())] + [(stages.copy_into, s) for s in sigs], helper, timeout=300)
    finally:
        helper.close()
    assert slow.compiled == [()]
    assert done.helper_ok
    assert done.here - 1 + done.helper == len(fresh)
    assert done.helper >= 1                     # idle from the start: it takes the last job
    here = [s for s in fresh if s in stages.copy_into.overloads]
    assert len(here) == done.here - 1
    assert sigs[-1] not in here                 # the last job went to the helper
    helper.process.wait(timeout=60)


def test_compile_shared_without_a_helper_compiles_everything_here():
    from gearbif.kernels import stages

    sigs = _copy_types("int64", "float64")
    done = compile_ahead.compile_shared([(stages.copy_into, s) for s in sigs], None)
    assert done.helper == 0 and done.helper_ok
    assert all(s in stages.copy_into.overloads for s in sigs)


def test_a_cancelled_second_process_is_stopped(tmp_path, rot_model):
    """Ctrl-C or an error in this process stops the second one instead of leaving it running."""
    from numba import types
    sig = (types.int64, types.int64, types.float64, types.float64[::1], types.int64[::1],
           typeof(rot_model.args(1800.0, rot_model.case.sun_torque)))
    helper = compile_ahead.CompileHelper.start(_helper_env(tmp_path))
    handle = compile_ahead.AheadCompilation(helper, helper.submit(gk.gear_on_event, sig))
    process = handle.process
    assert process is not None
    handle.cancel()
    assert handle.process is None and process.returncode is not None
    assert not helper.alive
    assert handle.finish() is False


def test_a_cold_start_hands_the_integrator_over_once(monkeypatch, rot_model):
    """The first run of a model kind hands the integrator over (when none is compiled
    here); later runs look no further than a dictionary's length or one set lookup."""
    calls = []
    monkeypatch.setattr(gi, "_AHEAD_TRIED", set())
    monkeypatch.setattr(gi.compile_ahead, "start",
                        lambda d, t, helper=None: calls.append((d, t)) or
                        compile_ahead.AheadCompilation(None))
    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    y0 = rot_model.equilibrium_state()
    _run_a_flow(rot_model, args)
    for _ in range(3):
        assert gi.integrator_ahead(args, y0.size, rot_model.n_mesh) is False
    assert calls == []          # compiled in this process by the flow: nothing to hand over
    monkeypatch.setattr(gi.integrate, "overloads", {})
    for _ in range(3):          # none compiled here: asked once per model kind
        assert gi.integrator_ahead(args, y0.size, rot_model.n_mesh) is False  # start gave None
    assert len(gi._AHEAD_TRIED) == 1
    assert len(calls) == 1 and calls[0][0] is gi.integrate
    n = y0.size
    ctrl = rk.step_control("dop853", 1e-8, 1e-14, n)
    values = gi._probe_values(y0, np.ones(rot_model.n_mesh, dtype=np.int64), ctrl,
                              np.zeros(2 * rot_model.n_mesh, dtype=np.int64),
                              np.zeros(rk.N_COUNTERS, dtype=np.int64))
    assert calls[0][1] == gi._ready_types(args, values)   # the types the call will ask for


def test_what_a_cold_start_compiles_while_waiting_is_chosen_by_name():
    # the default is what the verdicts need; a command run in this process (the CLI
    # tests) may have chosen otherwise since
    assert gi.DEFAULT_COLD_EXTRAS == {"monodromy_product", "lyapunov", "mesh_quantities"}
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


def _integrator_types(model, args):
    """The integrator's argument types for ``args`` as a cold start declares them."""
    n = 2 * model.n
    values = gi._probe_values(np.empty(n), np.ones(model.n_mesh, dtype=np.int64),
                              rk.step_control("dop853", 1e-8, 1e-14, n),
                              np.zeros(2 * model.n_mesh, dtype=np.int64),
                              np.zeros(rk.N_COUNTERS, dtype=np.int64))
    return gi._ready_types(args, values)


@pytest.mark.parametrize("case", ["masoumi2015-rotational", "masoumi2015-translational"])
def test_every_kernel_of_a_cold_start_can_be_handed_over(case):
    """A kernel the helper cannot find would always be compiled here: the list scheduling
    would silently lose its second core."""
    from gearbif.kernels.codes import METHOD_CODES

    model = build_model(load_case(case))
    args = model.args(1800.0, model.case.sun_torque)
    ready = _integrator_types(model, args)
    saved = set(gi._COLD_EXTRAS)
    try:
        gi.compile_while_waiting(*gi.COLD_EXTRAS)
        jobs = gi._cold_kernels(args, typeof(args), ready, 0, METHOD_CODES["dop853"], "tangent")
    finally:
        gi.compile_while_waiting(*saved)
    assert len(jobs) == len({(d, t) for d, t in jobs}) >= 12
    assert all(compile_ahead.job_payload(d, t) is not None for d, t in jobs)
    weights = [gi.COMPILE_SECONDS.get(d.py_func.__name__, 0.5) for d, _ in jobs]
    assert weights == sorted(weights, reverse=True)
    assert all(d.py_func.__name__ in gi.COMPILE_SECONDS for d, _ in jobs)


def test_the_sample_kernels_types_are_those_of_the_calls(rot_model):
    """mesh_quantities and event_values compiled while waiting are the specialisations
    a simulation's samples and the grazing search then call."""
    from gearbif.integrate import simulate
    from gearbif.periodic.grazing import _event_values

    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    res = simulate(rot_model, 1800.0, transient_periods=0, periods=1, samples_per_period=8)
    assert res.status == "ok"
    kind = gk.kernels_for(args)
    samples, events = gi.sample_kernel_types(typeof(args))
    assert samples in kind.mesh_quantities.overloads
    y = np.tile(rot_model.equilibrium_state(), (3, 1))
    _event_values(rot_model, args, np.zeros(3), y, np.ones((3, rot_model.n_mesh), dtype=int))
    assert events in kind.event_values.overloads


def test_a_cold_cache_is_told_before_the_types_are_known(rot_model):
    from numba import njit

    from gearbif.kernels.caching import has_current_entry

    _run_a_flow(rot_model, rot_model.args(1800.0, rot_model.case.sun_torque))
    assert has_current_entry(rk.integrate)          # written by the flow (or earlier)
    assert not has_current_entry(njit(lambda x: x))  # no on-disk cache at all
    assert compile_ahead.warm_up(rk.integrate) is False


def test_at_exit_an_idle_helper_ends_and_an_unused_one_is_left_to_be_stopped(tmp_path):
    from gearbif.kernels import stages

    unused = compile_ahead.CompileHelper.start(_helper_env(tmp_path), warm=())
    used = compile_ahead.CompileHelper.start(_helper_env(tmp_path), warm=())
    try:
        assert unused.end_if_idle() is False and unused.alive     # never handed a kernel
        job = used.submit(stages.copy_into, _copy_types("int16")[0])
        assert used.wait(job, timeout=300)
        process = used.process
        assert used.end_if_idle() is True                          # ended, and waited for
        assert used.process is None and process.returncode == 0
    finally:
        unused.cancel()
        used.cancel()
    assert not unused.alive


def test_the_transition_loop_compiled_ahead_is_the_one_called():
    """``compile_while_waiting("transition")`` compiles the transition path's loop from the
    integrator's declared pointer type; a run must then call that very specialisation."""
    from gearbif.integrate.transition import TransitionFlow
    from gearbif.kernels.transition import transition_run

    model = build_model(load_case("masoumi2015-translational"))
    args = model.args(2100.0, model.case.sun_torque)
    y0 = model.equilibrium_state()
    assert TransitionFlow(model, args, 64).run(y0, 0.0, 2.0, rtol=1e-8, atol=1e-12).ok
    n = y0.size
    values = gi._probe_values(y0, np.ones(model.n_mesh, dtype=np.int64),
                              rk.step_control("dop853", 1e-8, 1e-12, n),
                              np.zeros(2 * model.n_mesh, dtype=np.int64),
                              np.zeros(rk.N_COUNTERS, dtype=np.int64))
    declared = gi._transition_types(gi._ready_types(args, values))
    assert [sig for sig in transition_run.overloads if sig[0] == declared[0]] == [declared]


@pytest.mark.parametrize("condensed", [False, True])
def test_the_monodromy_product_compiled_ahead_is_the_one_monodromies_take(condensed):
    """``"monodromy_product"`` compiles the modal product for a full model with the basis
    (what a monodromy then calls, :func:`gearbif.integrate.flow.gear_flow`) and the
    physical one for a condensed model, with the signature of the integrator's callables."""
    from gearbif.kernels.codes import METHOD_CODES
    from gearbif.kernels.gear_signatures import system_signatures

    case = load_case("masoumi2015-translational")
    model = build_model(case.with_(condense_above_hz=1e5) if condensed else case)
    args = model.args(3000.0, model.case.sun_torque)
    ready = _integrator_types(model, args)
    saved = set(gi._COLD_EXTRAS)
    try:
        gi.compile_while_waiting("monodromy_product")
        jobs = gi._cold_kernels(args, typeof(args), ready, 0, METHOD_CODES["dop853"], None)
    finally:
        gi.compile_while_waiting(*saved)
    products = {d for d, _ in jobs if d.py_func.__name__.startswith("jvp")}
    assert gi.monodromy_in_modal(args) is (not condensed)
    assert products == ({gk.jvp_condensed} if condensed else {gk.jvp_modal_full})
    signature = system_signatures(typeof(args))[1].args
    assert all(t == signature for d, t in jobs if d in products)
