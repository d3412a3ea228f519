"""Lyapunov exponents by the Benettin / QR method, for any jitted system and for the gear.

For a flow ``y' = f(t, y)`` the Lyapunov exponents are the growth rates of
volumes spanned by tangent vectors, ``V' = J V`` with ``J = df/dy``:

.. math::
    \\lambda_1 + \\dots + \\lambda_k = \\lim_{T\\to\\infty} \\frac{1}{T}
        \\log \\operatorname{vol}_k\\big(\\Phi(T) v_1, \\dots, \\Phi(T) v_k\\big).

Benettin's method integrates ``m`` tangent vectors with the state, re-orthonormalises
them every ``chunk`` time units by a QR factorisation ``V = Q R`` (diag R > 0) and
averages ``log R_jj`` (Benettin, Galgani, Giorgilli & Strelcyn, Meccanica 15, 1980;
Parker & Chua, *Practical Numerical Algorithms for Chaotic Systems*, 1989). The
integration is :func:`gearbif.kernels.rk.integrate`, so discontinuous systems are
handled exactly as in simulation: located events, discrete modes held fixed
within steps, saltation matrices at every switch (Müller, Chaos Sol. Fract. 5,
1995). The kernel is :func:`gearbif.kernels.lyapunov.benettin_qr`.

Error estimate
--------------
The per-chunk increments ``r_c = log R_jj^{(c)} / chunk`` are correlated in time,
so the naive standard error is too small. The chunks are split into ``B``
consecutive batches (default 20) and ``error = std(batch means) / sqrt(B)``
(batch means; Flyvbjerg & Petersen, J. Chem. Phys. 91, 1989). The half-difference
``|mean(first half) - mean(second half)| / 2`` is reported as a second, cruder
convergence measure. For exponents that converge like 1/T (zero exponents, the
split of a complex-conjugate pair) neither is a rigorous bound.

Accuracy notes
--------------
By default the tangent vectors ride on the steps chosen for the state (they are
not in the error norm), so directions that the state does not excite but that are
stiff (the gear's very stiff, strongly damped torsional bearing modes) are
integrated less accurately: on the paper case the trace identity then holds to
about 3e-5 (relative) at rtol = 1e-9 and 2e-6 at 1e-10. ``var_error=True`` puts
them in the error control: 7e-8 at rtol = 1e-9, for no extra cost with m = 1 and
1.3-2.5 times the steps for the full spectrum (the leading exponents agree to
many digits either way). The chunk must keep
``exp((lambda_1 - lambda_m) chunk)`` far above machine precision, else the QR of
the most contracted directions is lost in round-off (one mesh period is fine for
the gear). A periodic orbit's exponents converge like 1/T from the start frame;
``discard_chunks`` (``align_periods``) removes most of that bias.

Compilation: :func:`lyapunov_spectrum` compiles the generic kernel for every
system once per process (numba cannot cache functions of callables);
:func:`gear_lyapunov` uses the cached gear specialisation.

Units: the generic driver reports exponents per time unit of the system times
``time_scale``; the gear (kernel time in mesh cycles tau = f_m t) reports them in
1/s, lambda_phys = f_m lambda_tau, and ``per_period`` = lambda T_m = lambda_tau.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np

from ..integrate.flow import (STATUS_TEXT, check_method, default_atol, divergence_bound,
                              initial_mode)
from ..integrate.simulate import as_model, initial_kernel_state
from ..kernels import codes as rk
from ..kernels import gear as gk
from ..kernels import pairs
from ..kernels.codes import step_control
from ..kernels.gear_integrate import benettin_qr_gear
from ..kernels.lyapunov import benettin_qr
from ..kernels.rk import integrate as rk_integrate
from ..kernels.noop import no_event_grad, no_events, no_on_event
from ..model.case import CaseError
from ..model.limits import check_rtol


@dataclass(frozen=True)
class JitSystem:
    """A dynamical system as numba dispatchers (signatures of :mod:`gearbif.kernels.rk`).

    Parameters
    ----------
    rhs : ``rhs(t, y, mode, args, out)``, the vector field.
    jvp : ``jvp(t, y, mode, args, V, out)``, out = J V.
    events, event_grad, on_event : optional event machinery (None: no events).
    n_events : number of event functions.
    event_direction : (n_events,) 0 any, +1 rising, -1 falling (None: all 0).
    """

    rhs: object
    jvp: object
    events: object = None
    event_grad: object = None
    on_event: object = None
    n_events: int = 0
    event_direction: tuple[int, ...] | None = None


def gear_system(model) -> JitSystem:
    """The gear vector field of ``model`` as a :class:`JitSystem` (args: ``model.args(f, T)``).

    :func:`gear_lyapunov` uses the cached gear kernel instead; this is for the
    generic path (e.g. cross-checks).
    """
    return JitSystem(gk.gear_rhs, gk.gear_jvp, gk.gear_events, gk.gear_event_grad,
                     gk.gear_on_event, n_events=2 * model.n_mesh)


@dataclass(frozen=True)
class LyapunovResult:
    """Lyapunov exponents with their convergence history.

    Attributes
    ----------
    exponents : (m,) descending [1/time_unit].
    error : (m,) batch-means standard error [1/time_unit].
    half_difference : (m,) |mean over the first half - mean over the second half| / 2.
    history : (n_chunks, m) running estimates after every chunk (columns ordered as
        ``exponents``) [1/time_unit].
    history_time : (n_chunks,) averaging time of each history row [time_unit].
    chunk : re-orthonormalisation interval [time_unit].
    transient : time discarded before averaging (state transient plus frame
        alignment chunks) [time_unit].
    n_chunks : number of completed chunks.
    time_unit : "s" for the gear, the system's own unit otherwise.
    forcing_period : forcing period [time_unit] or None; ``per_period`` = exponents * it.
    final_state, final_time, final_mode : end of the run (kernel units).
    status : "ok" or a failure description.
    counters : cost counters (rhs evaluations, Jacobian products, steps, events, seconds).
    """

    exponents: np.ndarray
    error: np.ndarray
    half_difference: np.ndarray
    history: np.ndarray
    history_time: np.ndarray
    chunk: float
    transient: float
    n_chunks: int
    time_unit: str
    forcing_period: float | None
    final_state: np.ndarray
    final_time: float
    final_mode: np.ndarray
    status: str
    counters: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == "ok"

    @property
    def m(self) -> int:
        return int(self.exponents.shape[0])

    @property
    def largest(self) -> float:
        return float(self.exponents[0])

    @property
    def sum(self) -> float:
        """Sum of the computed exponents (all n of them: the mean of tr J)."""
        return float(np.sum(self.exponents))

    @property
    def per_period(self) -> np.ndarray | None:
        """Exponents times the forcing period (log growth per period), or None."""
        if self.forcing_period is None:
            return None
        return self.exponents * self.forcing_period

    @property
    def kaplan_yorke_dimension(self) -> float:
        """D_KY = k + (lambda_1 + ... + lambda_k) / |lambda_{k+1}|, k the largest with a non-negative sum."""
        lam = self.exponents
        c = np.cumsum(lam)
        if lam.size == 0 or c[0] < 0:
            return 0.0
        k = int(np.max(np.flatnonzero(c >= 0))) + 1
        if k >= lam.size:
            return float(lam.size)
        return float(k + c[k - 1] / abs(lam[k]))

    def to_dict(self) -> dict:
        return {
            "exponents": self.exponents.tolist(), "error": self.error.tolist(),
            "half_difference": self.half_difference.tolist(),
            "per_period": None if self.per_period is None else self.per_period.tolist(),
            "chunk": self.chunk, "transient": self.transient, "n_chunks": self.n_chunks,
            "time_unit": self.time_unit, "forcing_period": self.forcing_period,
            "status": self.status, "counters": dict(self.counters),
        }


def _counters(cnt, seconds) -> dict:
    return {"rhs_evaluations": int(cnt[rk.C_NFEV]), "jacobian_products": int(cnt[rk.C_NJVP]),
            "steps": int(cnt[rk.C_NSTEP]), "rejected_steps": int(cnt[rk.C_NREJECT]),
            "events": int(cnt[rk.C_NEVENT]), "seconds": float(seconds)}


def batch_error(rates: np.ndarray, n_batches: int) -> tuple[np.ndarray, np.ndarray]:
    """(batch-means standard error, half-difference) of per-chunk rates (n_chunks, m)."""
    k, m = rates.shape
    if k < 2:
        return np.full(m, np.nan), np.full(m, np.nan)
    B = int(min(max(n_batches, 2), k))
    means = np.array([b.mean(axis=0) for b in np.array_split(rates, B, axis=0)])
    stderr = means.std(axis=0, ddof=1) / np.sqrt(B)
    h = k // 2
    half = 0.5 * np.abs(rates[:h].mean(axis=0) - rates[h:].mean(axis=0))
    return stderr, half


def _orthonormal_start(n: int, m: int, seed) -> np.ndarray:
    """Random orthonormal (n, m) frame: a generic start avoids invariant tangent subspaces."""
    rng = np.random.default_rng(seed)
    Q, R = np.linalg.qr(rng.standard_normal((n, m)))
    return np.ascontiguousarray(Q * np.sign(np.diag(R)))


def _check_common(n, m, n_chunks, chunk, discard, transient):
    if not 1 <= m <= n:
        raise CaseError(f"lyapunov.m: must be between 1 and the state dimension {n}, got {m}")
    if not (np.isfinite(chunk) and chunk > 0):
        raise CaseError(f"lyapunov.chunk: must be a positive number, got {chunk}")
    for name, v, lo in (("n_chunks", n_chunks, 1), ("discard_chunks", discard, 0)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < lo:
            raise CaseError(f"lyapunov.{name}: must be an integer >= {lo}, got {v!r}")
    if not (np.isfinite(transient) and transient >= 0):
        raise CaseError(f"lyapunov.transient: must be a non-negative number, got {transient}")


def _benettin_both_pairs(*arguments):
    """:func:`benettin_qr` for dispatcher callables (the pair chosen at run time)."""
    return benettin_qr(rk_integrate, *arguments, pairs.BOTH)


def _run(kernel, head, y0, t0, transient, mode, Q, chunk, n_chunks, discard, ctrl, ev_dir,
         time_scale, time_unit, forcing_period, n_batches, cnt, wall):
    """Call a Benettin kernel (``kernel(*head, t0, transient, ...)``) and wrap the result."""
    n, m = Q.shape
    total = discard + n_chunks
    y_end = np.empty(n)
    log_r = np.zeros((total, m))
    hist = np.zeros((total, m))
    t_end, code, done = kernel(*head, float(t0), float(transient), y0, mode, Q, float(chunk),
                               total, discard, ctrl, ev_dir, y_end, log_r, hist,
                               np.empty((0, n)), cnt)
    if code < 0:
        text = STATUS_TEXT.get(code, f"status {code}")
        status = f"transient: {text}" if done < 0 else text
    else:
        status = "ok"
    kept = slice(discard, max(done, discard))
    return _make_result(log_r[kept], hist[kept], float(chunk), float(transient + discard * chunk),
                        time_scale, time_unit, forcing_period, y_end, t_end, mode, status,
                        n_batches, _counters(cnt, _time.perf_counter() - wall), m)


def lyapunov_spectrum(system: JitSystem, y0, args, *, m: int | None = None, t0: float = 0.0,
                      transient: float = 0.0, n_chunks: int = 1000, chunk: float = 1.0,
                      discard_chunks: int = 0, rtol: float = 1e-9, atol=1e-12, mode0=None,
                      Q0=None, seed=0, time_scale: float = 1.0, time_unit: str = "1",
                      forcing_period: float | None = None, n_batches: int = 20,
                      max_steps: int = 10_000_000, var_error: bool = False,
                      method: str = "dop853") -> LyapunovResult:
    """The m largest Lyapunov exponents of a jitted system (Benettin / QR).

    Parameters
    ----------
    system : JitSystem
        rhs, jvp and optional events of the system (numba dispatchers; the kernel
        is compiled once per system and process, it cannot be cached on disk).
    y0 : (n,) start state; args : numba-typable parameters for the dispatchers.
    m : number of exponents (default n, the whole spectrum).
    t0 : start time (matters for non-autonomous systems).
    transient : time integrated without tangent vectors before anything else.
    n_chunks, chunk : averaging over n_chunks * chunk time units, re-orthonormalising
        every chunk (a forcing period is a natural choice).
    discard_chunks : chunks integrated with the tangent vectors (and QR) before the
        averaging starts, so that the frame first aligns with the Oseledets
        directions; removes most of the O(1/T) bias of the start frame.
    rtol, atol : tolerances of the state (the tangent vectors ride on the same steps).
    mode0 : initial discrete state (default: zeros(1)).
    Q0 : (n, m) start tangent frame (default: random orthonormal from ``seed``; a
        generic frame avoids invariant tangent subspaces, e.g. of symmetric orbits).
    time_scale, time_unit : exponents are reported as lambda * time_scale per
        time_unit (times are divided by time_scale).
    forcing_period : forcing period in system time (for ``per_period``), optional.
    n_batches : batches of the error estimate.
    var_error : include the tangent vectors in the step-size control (slower; more
        accurate strongly contracting directions and trace identity).
    method : ``"dop853"`` or ``"dp5"``, the integrator of :func:`gearbif.kernels.rk.integrate`.

    Returns
    -------
    LyapunovResult
    """
    check_method(method)
    y0 = np.ascontiguousarray(y0, dtype=float)
    n = y0.shape[0]
    m = n if m is None else int(m)
    _check_common(n, m, n_chunks, chunk, discard_chunks, transient)
    if not np.all(np.isfinite(y0)):
        raise CaseError("lyapunov.y0: contains NaN or inf")
    wall = _time.perf_counter()
    cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
    mode = np.zeros(1, dtype=np.int64) if mode0 is None else np.array(mode0, dtype=np.int64)
    nev = int(system.n_events) if system.events is not None else 0
    events = system.events if nev else no_events
    event_grad = system.event_grad if (nev and system.event_grad is not None) else no_event_grad
    on_event = system.on_event if (nev and system.on_event is not None) else no_on_event
    Q = _orthonormal_start(n, m, seed) if Q0 is None else np.array(Q0, dtype=float, order="C")
    if Q.shape != (n, m):
        raise CaseError(f"lyapunov.Q0: expected shape ({n}, {m}), got {Q.shape}")
    ev_dir = (np.zeros(nev, dtype=np.int64) if system.event_direction is None
              else np.array(system.event_direction, dtype=np.int64))
    if ev_dir.shape != (nev,):
        raise CaseError(f"lyapunov.event_direction: expected {nev} values, got {ev_dir.shape}")
    head = (system.rhs, system.jvp, events, event_grad, on_event, args)
    ctrl = step_control(method, rtol, atol, n, max_steps=max_steps, var_error=var_error)
    return _run(_benettin_both_pairs, head, y0, t0, transient, mode, Q, chunk, int(n_chunks),
                int(discard_chunks), ctrl, ev_dir, time_scale, time_unit, forcing_period,
                n_batches, cnt, wall)


def _make_result(log_r, hist, chunk, transient, scale, unit, forcing_period, y_end, t_end,
                 mode, status, n_batches, counters, m) -> LyapunovResult:
    done = log_r.shape[0]
    if done:
        lam = log_r.sum(axis=0) / (done * chunk)
    else:
        lam = np.full(m, np.nan)
    order = np.argsort(-lam, kind="stable")
    err, half = batch_error(log_r / chunk, n_batches)
    return LyapunovResult(
        exponents=lam[order] * scale, error=err[order] * scale, half_difference=half[order] * scale,
        history=hist[:, order] * scale, history_time=chunk * np.arange(1, done + 1) / scale,
        chunk=chunk / scale, transient=transient / scale, n_chunks=done, time_unit=unit,
        forcing_period=None if forcing_period is None else forcing_period / scale,
        final_state=y_end, final_time=t_end, final_mode=np.asarray(mode).copy(), status=status,
        counters=counters)


def largest_lyapunov(system: JitSystem, y0, args, **kwargs) -> LyapunovResult:
    """The largest Lyapunov exponent only (m = 1; cheaper). Keywords as :func:`lyapunov_spectrum`."""
    kwargs["m"] = 1
    return lyapunov_spectrum(system, y0, args, **kwargs)


def gear_lyapunov(case_or_model, mesh_frequency_hz: float, *, torque: float | None = None,
                  m: int | None = None, transient_periods: int = 500, periods: int = 200,
                  align_periods: int = 10, rtol: float = 1e-8, atol: float | None = None,
                  initial_state=None, seed=0, n_batches: int = 20,
                  max_steps: int = 100_000_000, var_error: bool = False,
                  method: str = "dop853") -> LyapunovResult:
    """Lyapunov exponents [1/s] of the gear model at one mesh frequency.

    The kernel state starts at ``initial_state`` (default: the static equilibrium,
    as :func:`gearbif.simulate`; a SimulationResult continues from its end, then
    ``transient_periods=0`` is natural), is integrated for ``transient_periods``
    mesh periods without tangent vectors (to the simulated steady state), then
    state and ``m`` tangent vectors (default: all 2n) for ``align_periods``
    periods (frame alignment, not averaged) plus ``periods`` averaged periods,
    re-orthonormalised once per mesh period. Contact events and saltation are
    handled as in simulation (:func:`gearbif.kernels.gear_integrate.benettin_qr_gear`),
    with the same integrator (``method``, as :class:`gearbif.SimulationOptions`).
    Exponents are lambda_phys = f_m lambda_tau [1/s]; ``per_period`` gives
    lambda T_m. With m = 2n the sum equals the time average of tr J, see
    :func:`gear_damping_trace`.

    Parameters
    ----------
    case_or_model : Case, GearModel or case name.
    mesh_frequency_hz : f_m [Hz].
    torque : sun torque [N m] (default: the case's).
    rtol, atol : tolerances (atol default as :func:`gearbif.simulate`).
    seed : seed of the random start frame.
    var_error : include the tangent vectors in the step-size control (see
        :func:`lyapunov_spectrum`).
    method : ``"dop853"`` (default, as a simulation) or ``"dp5"``.
    """
    check_method(method)
    model = as_model(case_or_model)
    f = float(mesh_frequency_hz)
    T = model.case.sun_torque if torque is None else float(torque)
    args = model.args(f, T)
    n2 = 2 * model.n
    m = n2 if m is None else int(m)
    for name, v, lo in (("transient_periods", transient_periods, 0), ("periods", periods, 1),
                        ("align_periods", align_periods, 0)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < lo:
            raise CaseError(f"lyapunov.{name}: must be an integer >= {lo}, got {v!r}")
    _check_common(n2, m, int(periods), 1.0, int(align_periods), float(transient_periods))
    check_rtol(rtol, "lyapunov.rtol")
    y0 = np.ascontiguousarray(initial_kernel_state(model, f, T, initial_state), dtype=float)
    atol = default_atol(model, rtol) if atol is None else float(atol)
    wall = _time.perf_counter()
    cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
    mode = initial_mode(model, args, 0.0, y0)
    Q = _orthonormal_start(n2, m, seed)
    ev_dir = np.zeros(2 * model.n_mesh, dtype=np.int64)
    ctrl = step_control(method, rtol, atol, n2, max_steps=max_steps,
                        y_bound=divergence_bound(model), var_error=var_error)
    return _run(benettin_qr_gear, (args,), y0, 0.0, float(transient_periods), mode, Q, 1.0,
                int(periods), int(align_periods), ctrl, ev_dir, f, "s", 1.0, n_batches, cnt, wall)


def gear_damping_trace(model, torque: float | None = None, contact_fraction=None) -> float:
    """Time average of tr J of the gear model [1/s] (the sum of all 2n Lyapunov exponents).

    In physical time the Jacobian of ``[q, v]' = [v, M^{-1}(F - C_eff(t) v - ...)]`` has
    the trace ``-tr(M^{-1} C_eff)``: stiffness terms sit in the off-diagonal block, so
    only damping enters. With ``C`` the always-acting damping matrix and ``c_m`` the
    switched mesh dampers (acting while mesh m is in contact, a fraction phi_m of the
    time; b = 0 meshes are always in contact)

    .. math:: \\overline{\\operatorname{tr} J} = -\\sum_i C_{ii}/M_i
              - \\sum_m \\varphi_m c_m \\sum_i w_{mi}^2 / M_i.

    The saltation matrices at contact events have unit determinant (the jump of f
    is in the acceleration block, the event gradient in the displacement block),
    so they add nothing. The kernel trace per mesh cycle is this divided by f_m.

    Parameters
    ----------
    model : GearModel
    torque : sun torque [N m] (matters only with a load-dependent stiffness, whose
        modal damping depends on the torque; default: the case's).
    contact_fraction : (nm,) fraction of time each mesh is in contact (needed only
        when the model has switched mesh dampers; default 1).
    """
    parts = model.at_torque(torque) if hasattr(model, "at_torque") else model
    # the state's coordinates: condensed ones carry no velocity (their damping drops out)
    keep = np.asarray(parts.arrays.slow)
    minv = 1.0 / parts.lin.mass[keep]
    tr = -float(np.sum(np.diag(parts.damping)[keep] * minv))
    cs = np.asarray(parts.damping_switch, dtype=float)
    if np.any(cs != 0.0):
        phi = np.ones(model.n_mesh) if contact_fraction is None else np.asarray(contact_fraction, float)
        if phi.shape != (model.n_mesh,):
            raise CaseError(f"contact_fraction: expected {model.n_mesh} values, got shape {phi.shape}")
        tr -= float(np.sum(phi * cs * ((parts.lin.w[:, keep] ** 2) @ minv)))
    return tr
