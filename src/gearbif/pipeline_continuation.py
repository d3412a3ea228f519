"""The main job's continuation of the primary resonance (:mod:`gearbif.pipeline`, step 4).

Its plan (peak, start state, range) is a function of the sweep's branches
(:func:`continuation_plan`), so that :func:`gearbif.pipeline.run_analysis` can
start it when the first branch is done, from the resonance found so far, and
keep it when the finished sweep gives the same plan (:func:`same_plan`).
"""

from __future__ import annotations

from dataclasses import asdict, replace

import numpy as np


def continuation_task(case_toml: str, p_from: float, p_to: float, torque: float, y0, steps: int,
                       rtol: float):
    """Period-1 branch in mesh frequency from the kernel state y0 at p_from."""
    from .bifurcation import OrbitContinuationOptions, continue_orbits
    from .model.casefile import loads_case

    case = loads_case(case_toml, "run case")
    opts = OrbitContinuationOptions(max_steps=steps, rtol=max(min(rtol, 1e-8), 1e-10))
    branch = continue_orbits(case, p_from, p_to, parameter="mesh_frequency", torque=torque,
                             period=1, initial=None if y0 is None else np.asarray(y0, float),
                             options=opts)
    return replace(branch, engine_branch=None), asdict(opts)


def continuation_plan(branches, grid, model, case, case_toml, opts, lo, hi, complete=True):
    """(peak [Hz], the arguments of :func:`continuation_task`) of the primary resonance.

    The largest RMS among the ok points of ``branches``
    (:mod:`gearbif.pipeline`, step 4), the start from the up branch's point at the grid frequency nearest
    1.2 times the peak. None without an ok point; with ``complete=False``
    (branches still being computed) also None while the up branch lacks that point.
    """
    ok = [(b.rms[i], b, i) for b in branches for i in range(len(b))
          if b.status[i] == "ok" and np.isfinite(b.rms[i])]
    if not ok:
        return None
    _, b, i = max(ok, key=lambda t: t[0])
    peak = float(b.mesh_frequency_hz[i])
    grid = np.asarray(grid, dtype=float)
    j = int(np.argmin(np.abs(grid - min(hi, 1.2 * peak))))
    up = next(b for b in branches if b.direction == "up")
    at = np.flatnonzero(up.mesh_frequency_hz == grid[j])
    if at.size == 0 and not complete:
        return None
    k = int(at[0])
    y0 = None
    if up.status[k] == "ok":
        y0 = model.to_kernel_state(up.final_q[k], up.final_v[k], float(grid[j]))
    return peak, (case_toml, float(grid[j]), max(lo, 0.75 * peak), float(case.sun_torque), y0,
                  opts.continuation_steps, opts.rtol)


def same_plan(a, b) -> bool:
    """Whether two continuation plans (:func:`continuation_plan`) are the same computation."""
    (pa, xa), (pb, xb) = a, b
    same_start = (xa[4] is None and xb[4] is None) or (
        xa[4] is not None and xb[4] is not None and np.array_equal(xa[4], xb[4]))
    return pa == pb and xa[:4] == xb[:4] and xa[5:] == xb[5:] and same_start


def continuation_available(opts, notes) -> bool:
    """Whether the run continues a branch; a note in ``notes`` when it cannot."""
    import importlib.util

    if opts.continuation_steps <= 0:
        return False
    if importlib.util.find_spec("gearbif.bifurcation") is None:
        notes.append("continuation: gearbif.bifurcation is not available")
        return False
    return True


def submit_continuation(sweep, model, case, case_toml, opts, lo, hi, notes, say, submit,
                         jobs, early=None):
    """Submit the primary-resonance branch (:mod:`gearbif.pipeline`, step 4); its peak [Hz] or None.

    ``early`` = (plan, future) of a continuation started while the sweep was not
    done (:func:`continuation_plan` of its branches then): taken when its plan
    is this one, else cancelled (if no worker has started it) and replaced.
    """
    plan = continuation_plan(sweep.branches, sweep.values, model, case, case_toml, opts, lo, hi)
    if plan is None or not continuation_available(opts, notes):
        return None
    peak, task_args = plan
    kept = early is not None and same_plan(early[0], plan)
    say(f"continuation: primary resonance near {peak:g} Hz, period-1 orbits "
        f"{task_args[1]:g} -> {task_args[2]:g} Hz, up to {opts.continuation_steps} steps"
        + (" (started when a sweep branch was done)" if kept else ""))
    if kept:
        jobs["continuation"] = early[1]
    else:
        if early is not None:
            early[1].cancel()
        submit("continuation", continuation_task, *task_args)
    return peak
