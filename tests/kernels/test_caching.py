"""The cached gear kernels: loaded from disk by a new process, keyed on every kernel source.

numba keys a cached function on its own bytecode and file; the integrator calls
helpers and the vector field from other files, so the key must also carry the
hash of every kernel source (:mod:`gearbif.kernels.caching`), or an edit of
``gear_rhs`` would leave the cached flow running the old field. The integrator
is cached for the gear's callables passed as function pointers; specialisations
for callables passed as dispatchers (inlined) are compiled but never cached.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
from numba import njit

from gearbif.integrate.flow import default_atol, gear_flow, static_deflection
from gearbif.integrate.generic import ode_flow
from gearbif.kernels import caching, rk
from gearbif.kernels import gear as gk
from gearbif.kernels.lyapunov import benettin_qr


def _pointer_signature():
    """The signature of the integrator compiled for the gear (function-pointer callables)."""
    sigs = [s for s in rk.integrate.signatures if not caching.takes_dispatchers(s)]
    assert sigs, "the gear flow did not compile the function-pointer integrator"
    return sigs[0]


def test_entry_points_are_keyed_on_the_kernel_sources():
    assert caching.cache_key_is_extended(rk.integrate)
    assert caching.cache_key_is_extended(benettin_qr)
    assert len(caching.KERNEL_SOURCE_HASH) == 64


def test_the_cache_key_changes_with_the_kernel_sources(rot_model, monkeypatch):
    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    gear_flow(rot_model, args, rot_model.equilibrium_state(), 0.0, 0.01, rtol=1e-8, atol=1e-14)
    sig = _pointer_signature()
    codegen = rk.integrate.targetctx.codegen()
    key = rk.integrate._cache._index_key(sig, codegen)
    assert key[-1] == caching.KERNEL_SOURCE_HASH
    monkeypatch.setattr(caching, "KERNEL_SOURCE_HASH", "0" * 64)
    assert rk.integrate._cache._index_key(sig, codegen) != key


@njit
def _decay(t, y, mode, args, out):
    out[0] = -args[0] * y[0]


def test_dispatcher_specialisations_are_compiled_but_not_cached():
    """A system passed as dispatchers runs (inlined) and leaves the cache as it was."""
    r = ode_flow(_decay, np.array([2.0]), np.array([1.0]), 0.0, 1.0, rtol=1e-10, atol=1e-12)
    assert r.ok and abs(r.y_end[0] - np.exp(-2.0)) < 1e-8
    sigs = [s for s in rk.integrate.signatures if caching.takes_dispatchers(s)]
    assert sigs
    for sig in sigs:
        assert rk.integrate._cache.load_overload(sig, rk.integrate.targetctx) is None
    assert not any(caching.takes_dispatchers(k[0]) for k in rk.integrate._cache._cache_file
                   ._load_index())


def test_a_new_process_loads_the_gear_flow_from_the_cache(rot_model):
    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    gear_flow(rot_model, args, rot_model.equilibrium_state(), 0.0, 0.01, rtol=1e-8, atol=1e-14)
    code = (
        "import json, gearbif\n"
        "from gearbif.integrate.flow import gear_flow\n"
        "from gearbif.kernels import gear, rk\n"
        "m = gearbif.build_model(gearbif.load_case('masoumi2015-rotational'))\n"
        "a = m.args(1800.0, m.case.sun_torque)\n"
        "r = gear_flow(m, a, m.equilibrium_state(), 0.0, 0.01, rtol=1e-8, atol=1e-14)\n"
        "s = [rk.integrate.stats, gear.rhs_full.stats, gear.events_full.stats]\n"
        "print(json.dumps({'ok': bool(r.ok), 'hits': [sum(x.cache_hits.values()) for x in s],"
        " 'misses': [sum(x.cache_misses.values()) for x in s],"
        " 'jvp': len(gear.jvp_full.signatures) + len(gear.jvp_one_full.signatures)"
        " + len(gear.gear_jvp.signatures),"
        " 'condensed': len(gear.rhs_condensed.signatures) + len(gear.gear_rhs.signatures)}))\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, env=env, check=True)
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    # a flow without variational equations never needs the Jacobian product, and a model
    # without condensed coordinates never compiles the condensed kernels
    assert rec == {"ok": True, "hits": [1, 1, 1], "misses": [0, 0, 0], "jvp": 0,
                   "condensed": 0}, \
        out.stderr[-2000:]


def test_a_lyapunov_run_with_one_vector_compiles_no_jacobian_product(rot_model):
    """One tangent vector of a full model rides in the state (kernels.gear_tangent), whose
    field computes J v itself: a process that only computes lambda_1 never compiles (nor
    loads) a Jacobian product kernel, neither the one-column nor the many-column one."""
    from gearbif.analysis.lyapunov import gear_lyapunov

    assert gear_lyapunov(rot_model, 1800.0, m=1, transient_periods=1, periods=12,
                         align_periods=2).status == "ok"
    code = (
        "import json, gearbif\n"
        "from gearbif.analysis.lyapunov import gear_lyapunov\n"
        "from gearbif.kernels import gear, gear_tangent\n"
        "m = gearbif.build_model(gearbif.load_case('masoumi2015-rotational'))\n"
        "r = gear_lyapunov(m, 1800.0, m=1, transient_periods=1, periods=12, align_periods=2)\n"
        "print(json.dumps([r.status, len(gear_tangent.rhs_tangent_full.signatures),"
        " len(gear.jvp_one_full.signatures) + len(gear.jvp_full.signatures)"
        " + len(gear.gear_jvp.signatures)]))\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env["GEARBIF_COMPILE_AHEAD"] = "0"      # nothing compiled ahead "while waiting"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, env=env, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == ["ok", 1, 0], out.stderr[-2000:]


def test_one_cached_flow_step_follows_the_current_vector_field(rot_model):
    """(y(d) - y(0)) / d of the cached flow against the field's Python source, O(d) apart."""
    model = rot_model
    args = model.args(1800.0, model.case.sun_torque)
    rng = np.random.default_rng(7)
    n = model.n
    scale = static_deflection(model)
    y0 = np.concatenate([0.3 * scale * rng.standard_normal(n),      # off equilibrium and
                         10.0 * scale * rng.standard_normal(n)])    # moving: no zero slope
    mode = np.ones(model.n_mesh, dtype=np.int64)
    gk.gear_mode_from_state(0.0, y0, args, mode)
    f_direct = np.empty_like(y0)
    gk.gear_rhs.py_func(0.0, y0, mode, args, f_direct)      # the source as it is now
    d = 1e-7
    fr = gear_flow(model, args, y0, 0.0, d, rtol=1e-6, atol=default_atol(model, 1e-6),
                   h0=d, mode0=mode)
    assert fr.ok and fr.counters[2] == 1
    slope = (fr.y_end - y0) / d
    # the step's difference quotient differs from f by O(d |f'|) ~ 1e-6 relative here
    assert np.max(np.abs(slope - f_direct) / np.abs(f_direct)) < 1e-4
