"""``simulate``: steady-state response of a gear case at one mesh frequency."""

from __future__ import annotations

import time

import numpy as np

from ..kernels import gear as gk
from ..kernels import rk
from ..model.case import Case, CaseError
from ..model.gear_model import GearModel, build_model
from .flow import KERNEL_METHODS, default_atol, gear_flow
from .partial import RawRun, computed_count, mark_uncomputed, stopped_at
from .result import CONTACT_NAMES, ContactEvent, SimulationOptions, SimulationResult

SCIPY_METHODS = ("Radau", "LSODA", "BDF", "RK45", "DOP853", "RK23")

#: the transition-matrix path (:mod:`gearbif.integrate.transition`)
TRANSITION_METHOD = "transition"


def as_model(case_or_model) -> GearModel:
    """Accept a Case, a built GearModel or a case name/path."""
    if isinstance(case_or_model, GearModel):
        return case_or_model
    if isinstance(case_or_model, Case):
        return build_model(case_or_model)
    if isinstance(case_or_model, str):
        from ..model.casefile import load_case

        return build_model(load_case(case_or_model))
    raise CaseError(f"case: expected a Case, GearModel or case name, got {type(case_or_model).__name__}")


def radii_of(model: GearModel) -> np.ndarray:
    """Radius per free coordinate (1 for translations) to convert u = r theta to theta."""
    out = np.ones(model.n)
    for i, name in enumerate(model.dof_names):
        body, axis = name.split(".")
        if axis == "theta":
            b = model.case.planet if body.startswith("planet") else getattr(model.case, body)
            out[i] = b.radius
    return out


def initial_kernel_state(model: GearModel, f_hz: float, torque: float, initial) -> np.ndarray:
    """Kernel state from None (static equilibrium), (q, v) in SI, or a previous result."""
    n = model.n
    if initial is None:
        return model.equilibrium_state(torque)
    if isinstance(initial, SimulationResult):
        q, v = initial.final_q, initial.final_v
    else:
        q, v = initial
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    if q.shape != (n,) or v.shape != (n,):
        raise CaseError(f"initial_state: expected (q, v) with {n} free coordinates each, "
                        f"got shapes {q.shape} and {v.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        raise CaseError("initial_state: contains NaN or inf")
    return model.to_kernel_state(q, v, f_hz)


def simulate(case, mesh_frequency_hz: float, *, torque: float | None = None,
             options: SimulationOptions | None = None, initial_state=None,
             **option_overrides) -> SimulationResult:
    """Integrate the gear model and record its steady-state response.

    Parameters
    ----------
    case : Case, GearModel or str
        The gear set (a built-in name or case-file path is loaded).
    mesh_frequency_hz : float
        Mesh frequency f_m [Hz]; the mesh period is 1/f_m.
    torque : float, optional
        Sun torque [N m] (default: the case's).
    options : SimulationOptions, optional
        Periods, sampling, tolerances, method; keyword overrides such as
        ``periods=20`` are applied on top.
    initial_state : None, (q, v) or SimulationResult
        Start state in SI units (default: the static equilibrium); a previous
        result continues from its final state (sweeps).

    Returns
    -------
    SimulationResult
        The recorded periods (after ``transient_periods``), with mesh
        quantities, contact states, located contact events and counters.
        A run that fails (maximum number of steps, step too small, a
        non-finite or diverged state, event log overflow) returns its status
        with what failed and where, keeps the samples computed before the
        failure and marks the others NaN (contact code 2); its measures
        refuse it unless asked for the computed part (see
        :class:`SimulationResult`).
    """
    model = as_model(case)
    opts = options or SimulationOptions()
    if option_overrides:
        opts = SimulationOptions(**{**opts.to_dict(), **option_overrides})
    T = model.case.sun_torque if torque is None else float(torque)
    args = model.args(mesh_frequency_hz, T)
    y0 = initial_kernel_state(model, mesh_frequency_hz, T, initial_state)
    atol = opts.atol if opts.atol is not None else default_atol(model, opts.rtol, factor=1.0)
    P0 = opts.transient_periods
    P1 = P0 + opts.periods
    spp = opts.samples_per_period
    tau_out = P0 + np.arange(opts.periods * spp) / spp
    wall = time.perf_counter()
    if opts.method in KERNEL_METHODS:
        run = _run_kernel(model, args, y0, P0, P1, tau_out, opts.rtol, atol, opts)
    elif opts.method == TRANSITION_METHOD:
        from .transition import simulation_flow

        flow = simulation_flow(model, mesh_frequency_hz, args, opts.rtol, spp)
        run = _run_kernel(model, args, y0, P0, P1, tau_out, opts.rtol, atol, opts,
                          segment=flow.run)
        run.counters.update(flow.stats.counters(flow.grid))
    elif opts.method in SCIPY_METHODS:
        from .scipy_path import run_scipy

        run = run_scipy(model, args, y0, P0, P1, tau_out, opts.rtol, atol, opts.method)
    else:
        raise CaseError(f"options.method: unknown method '{opts.method}' "
                        f"(one of {', '.join(KERNEL_METHODS + (TRANSITION_METHOD,) + SCIPY_METHODS)})")
    run.counters["seconds"] = time.perf_counter() - wall
    return _make_result(model, mesh_frequency_hz, T, opts, tau_out, run, args)


def _run_kernel(model, args, y0, P0, P1, tau_out, rtol, atol, opts, segment=None) -> RawRun:
    """Transient then recorded part on the numba kernel ``opts.method`` (dp5 or dop853).

    ``segment(y0, tau0, tau1, **options)`` integrates one part (default: :func:`gear_flow`
    with ``opts.method``; the transition path passes its flow's ``run``).
    """
    if segment is None:
        def segment(y, tau0, tau1, **kw):
            return gear_flow(model, args, y, tau0, tau1, method=opts.method, **kw)
    cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
    mode = None
    y = y0
    if P0 > 0:
        tr = segment(y, 0.0, float(P0), rtol=rtol, atol=atol, max_steps=opts.max_steps,
                     max_events=0, counters=cnt)
        if not tr.ok:
            return RawRun(np.empty((tau_out.size, 2 * model.n)),
                          np.empty((tau_out.size, model.n_mesh), dtype=np.int64),
                          (np.empty(0), np.empty(0, np.int64), np.empty(0, np.int64)),
                          tr.y_end, tr.mode_end, False, tr.message, float(tr.tau_end), _counters(cnt))
        y, mode = tr.y_end, tr.mode_end
    steps_left = opts.max_steps - int(cnt[rk.C_NSTEP])   # max_steps bounds the whole run
    rec = segment(y, float(P0), float(P1), rtol=rtol, atol=atol, mode0=mode, tau_out=tau_out,
                  max_steps=steps_left, max_events=opts.max_events, counters=cnt)
    return RawRun(rec.y_out, rec.mode_out, (rec.event_tau, rec.event_index, rec.event_sign),
                  rec.y_end, rec.mode_end, bool(rec.ok), rec.message, float(rec.tau_end),
                  _counters(cnt))


def _counters(cnt) -> dict:
    return {"rhs_evaluations": int(cnt[rk.C_NFEV]), "jacobian_products": int(cnt[rk.C_NJVP]),
            "steps": int(cnt[rk.C_NSTEP]), "rejected_steps": int(cnt[rk.C_NREJECT]),
            "events": int(cnt[rk.C_NEVENT]), "event_function_evaluations": int(cnt[rk.C_NEVAL_EVENTS])}


def event_transition(index: int, sign: int) -> tuple[int, str, str]:
    """(mesh, before, after) of a contact event from its index and direction."""
    mesh = index // 2
    if index % 2 == 0:
        before, after = (0, 1) if sign > 0 else (1, 0)
    else:
        before, after = (-1, 0) if sign > 0 else (0, -1)
    return mesh, CONTACT_NAMES[before], CONTACT_NAMES[after]


def mesh_quantities(args, tau, y, mode, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Mesh deflections and forces (k, nm) of the samples; NaN from row ``count`` on.

    Rows before ``count`` with a non-finite state are NaN as well. The kernel
    writes straight into the result arrays (no copies of the samples).
    """
    k, nm = y.shape[0], mode.shape[1]
    defl = np.full((k, nm), np.nan)
    force = np.full((k, nm), np.nan)
    finite = np.all(np.isfinite(y[:count]), axis=1)
    if finite.all():
        stiff = np.empty((count, nm))
        gk.kernels_for(args).mesh_quantities(tau[:count], y[:count], mode[:count], args,
                                             defl[:count], force[:count], stiff)
        return defl, force
    rows = np.flatnonzero(finite)
    if rows.size:
        d, f, stiff = (np.empty((rows.size, nm)) for _ in range(3))
        gk.kernels_for(args).mesh_quantities(np.ascontiguousarray(tau[rows]),
                                             np.ascontiguousarray(y[rows]),
                                             np.ascontiguousarray(mode[rows]), args, d, f, stiff)
        defl[rows], force[rows] = d, f
    return defl, force


def _make_result(model, f, T, opts, tau_out, run: RawRun, args) -> SimulationResult:
    count = computed_count(tau_out, run.ok, run.tau_reached)
    y_out, mode_out = mark_uncomputed(run.y_out, run.mode_out, count)
    status = "ok" if run.ok else stopped_at(run.message, run.tau_reached, f,
                                            opts.transient_periods + opts.periods,
                                            opts.transient_periods)
    q, v = model.from_kernel_state(y_out, f)
    defl, force = mesh_quantities(args, tau_out, y_out, mode_out, count)
    names = model.mesh_names
    events = []
    for tau, idx, sign in zip(*run.events):
        mesh, before, after = event_transition(int(idx), int(sign))
        events.append(ContactEvent(float(tau) / f, mesh, names[mesh], before, after))
    qe, ve = model.from_kernel_state(run.y_end, f)
    return SimulationResult(
        case_name=model.case.name, mesh_frequency_hz=float(f), torque=float(T), options=opts,
        t=tau_out / f, q=q, v=v, dof_names=model.dof_names, radii=radii_of(model),
        mesh_names=names, mesh_deflection=defl, mesh_force=force,
        contact=mode_out.astype(np.int8), events=tuple(events), final_q=qe, final_v=ve,
        final_mode=np.asarray(run.mode_end).copy(), status=status, computed_samples=count,
        counters=run.counters)
