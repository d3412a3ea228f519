"""The cached gear entry points: loaded from disk by a new process, keyed on every kernel source.

numba keys a cached function on its own bytecode and file; the gear entry points
inline the integrator and the vector field from other files, so their key must
also carry the hash of every kernel source (:mod:`gearbif.kernels.caching`), or
an edit of ``gear_rhs`` would leave the cached flow running the old field.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from gearbif.integrate.flow import default_atol, gear_flow, static_deflection
from gearbif.kernels import caching
from gearbif.kernels import gear as gk
from gearbif.kernels.gear_integrate import benettin_qr_gear, integrate_gear


def test_entry_points_are_keyed_on_the_kernel_sources():
    assert caching.cache_key_is_extended(integrate_gear)
    assert caching.cache_key_is_extended(benettin_qr_gear)
    assert len(caching.KERNEL_SOURCE_HASH) == 64


def test_the_cache_key_changes_with_the_kernel_sources(rot_model, monkeypatch):
    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    gear_flow(rot_model, args, rot_model.equilibrium_state(), 0.0, 0.01, rtol=1e-8, atol=1e-14)
    sig = integrate_gear.signatures[0]
    codegen = integrate_gear.targetctx.codegen()
    key = integrate_gear._cache._index_key(sig, codegen)
    assert key[-1] == caching.KERNEL_SOURCE_HASH
    monkeypatch.setattr(caching, "KERNEL_SOURCE_HASH", "0" * 64)
    assert integrate_gear._cache._index_key(sig, codegen) != key


def test_a_new_process_loads_the_gear_flow_from_the_cache(rot_model):
    args = rot_model.args(1800.0, rot_model.case.sun_torque)
    gear_flow(rot_model, args, rot_model.equilibrium_state(), 0.0, 0.01, rtol=1e-8, atol=1e-14)
    code = (
        "import json, gearbif\n"
        "from gearbif.integrate.flow import gear_flow\n"
        "from gearbif.kernels.gear_integrate import integrate_gear\n"
        "m = gearbif.build_model(gearbif.load_case('masoumi2015-rotational'))\n"
        "a = m.args(1800.0, m.case.sun_torque)\n"
        "r = gear_flow(m, a, m.equilibrium_state(), 0.0, 0.01, rtol=1e-8, atol=1e-14)\n"
        "s = integrate_gear.stats\n"
        "print(json.dumps({'ok': bool(r.ok), 'hits': sum(s.cache_hits.values()),"
        " 'misses': sum(s.cache_misses.values())}))\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, env=env, check=True)
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    assert rec == {"ok": True, "hits": 1, "misses": 0}, out.stderr[-2000:]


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
