"""Periodic orbits of the gear model: shooting from a transient, time histories, grazing.

* :func:`gear_periodic_orbit` -- Newton shooting (:func:`find_periodic_orbit`)
  on :class:`GearFlowMap`, started by default from the end of a short
  transient (200 mesh periods from the static equilibrium).
* :func:`orbit_samples` -- the orbit's time history in SI units (plots, RMS).
* :func:`grazing_margins` -- per mesh, the minima over the period of the event
  functions :math:`h_{2m} = D_m - b_m` (distance to contact loss) and
  :math:`h_{2m+1} = D_m + b_m` (distance to back-side contact), with
  :math:`D_m = \\Delta_m - e_m(\\tau)`. A sign change of a minimum along a
  branch is a grazing bifurcation (the continuation's test functions).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..integrate.flow import gear_flow
from ..integrate.partial import computed_count, mark_uncomputed, stopped_at
from ..integrate.result import (FailedRunError, RunStatus, SampledRun, SimulationResult,
                                rms_about_mean, select_quantity)
from ..integrate.simulate import as_model, mesh_quantities, radii_of
from ..kernels import gear as gk
from ..model.case import CaseError
from ..model.limits import check_rtol
from .flowmap import GearFlowMap
from .shooting import PeriodicOrbit, ShootingOptions, find_periodic_orbit

__all__ = ["gear_periodic_orbit", "orbit_samples", "OrbitSamples", "grazing_margins",
           "GrazingMargins", "orbit_samples_and_margins", "initial_guess"]


def _flow(model, args, y0, tau1, tau_out, rtol, atol, max_steps=100_000_000):
    """Plain gear flow from tau = 0 with the variational specialisation (zero columns)."""
    return gear_flow(model, args, y0, 0.0, float(tau1), rtol=rtol, atol=atol,
                     V0=np.empty((y0.shape[0], 0)), tau_out=tau_out, max_steps=max_steps,
                     max_events=0)


def initial_guess(model, mesh_frequency_hz: float, torque: float, initial, transient_periods: int,
                  rtol: float, atol: float, *, max_steps: int = 100_000_000) -> tuple[np.ndarray, dict]:
    """Kernel state to start Newton from, and the cost of getting it.

    ``initial``: None (static equilibrium), a :class:`SimulationResult` (its
    final state), a :class:`PeriodicOrbit` (its start state, converted to
    this mesh frequency), ``(q, v)`` in SI units, or a kernel state (2n,).
    Then ``transient_periods`` mesh periods are integrated (at most
    ``max_steps`` steps); a transient that fails raises :class:`~gearbif.integrate.result.FailedRunError` saying
    what failed and where.
    """
    n = model.n
    f = mesh_frequency_hz
    if initial is None:
        y = model.equilibrium_state(torque)
    elif isinstance(initial, SimulationResult):
        y = model.to_kernel_state(initial.final_q, initial.final_v, f, name="initial")
    elif isinstance(initial, PeriodicOrbit):
        q, v = initial.to_si(model)
        y = model.to_kernel_state(q, v, f, name="initial")
    elif isinstance(initial, tuple) and len(initial) == 2:
        y = model.to_kernel_state(*initial, f, name="initial")
    else:
        y = np.asarray(initial, dtype=float)
        if y.shape != (2 * n,):
            raise CaseError(f"initial: expected a kernel state of {2 * n} entries, (q, v), a "
                            f"SimulationResult or a PeriodicOrbit, got shape {y.shape}")
        model.check_state(*model.from_kernel_state(y, f), name="initial")
    cost = {"transient_periods": int(transient_periods), "transient_seconds": 0.0,
            "transient_rhs_evaluations": 0}
    if transient_periods > 0:
        wall = time.perf_counter()
        fr = _flow(model, model.args(mesh_frequency_hz, torque), np.ascontiguousarray(y),
                   transient_periods, None, rtol, atol, _step_limit(max_steps))
        cost["transient_seconds"] = time.perf_counter() - wall
        cost["transient_rhs_evaluations"] = int(fr.counters[0])
        if not fr.ok:
            raise FailedRunError("transient before shooting: " + stopped_at(
                fr.message, fr.tau_end, mesh_frequency_hz, transient_periods))
        y = fr.y_end
    return np.ascontiguousarray(y, dtype=float), cost


def gear_periodic_orbit(case_or_model, mesh_frequency_hz: float, torque: float | None = None,
                        period: int = 1, initial=None, *, transient_periods: int | None = None,
                        rtol: float = 1e-10, atol: float | None = None,
                        transient_rtol: float = 1e-8, monodromy_rtol: float | None = None,
                        options: ShootingOptions | None = None) -> PeriodicOrbit:
    """Periodic orbit of the gear model at one mesh frequency by Newton shooting.

    Parameters
    ----------
    case_or_model : Case, GearModel or str
    mesh_frequency_hz : float
        f_m [Hz]; the orbit's period is ``period / f_m`` seconds.
    torque : float, optional
        Sun torque [N m] (default: the case's).
    period : int
        Period in mesh periods (1: period-one orbit, 2: period doubled, ...).
    initial : None, SimulationResult, PeriodicOrbit, (q, v) or kernel state
        Where the transient starts (None: the static equilibrium).
    transient_periods : int, optional
        Mesh periods integrated before Newton; default 200 when ``initial`` is
        None, else 0.
    rtol, atol : float
        Tolerances of the shooting flow map (atol in metres, default from the
        static deflection); ``transient_rtol`` those of the transient;
        ``monodromy_rtol`` that of the monodromy pass (None: with the state at
        ``rtol``; see :class:`~gearbif.periodic.GearFlowMap`).
    options : ShootingOptions
        Default: ``ShootingOptions(relaxation_periods=20)`` (a failed line
        search falls back to 20 periods of plain simulation, then Newton
        resumes).

    Returns
    -------
    PeriodicOrbit
        With ``parameter == "mesh_frequency"``; its counters include the
        transient's cost.
    """
    model = as_model(case_or_model)
    T = model.case.sun_torque if torque is None else float(torque)
    model.par(mesh_frequency_hz, T)        # validates both
    check_rtol(transient_rtol, "transient_rtol")
    if transient_periods is None:
        transient_periods = 200 if initial is None else 0
    if not isinstance(transient_periods, (int, np.integer)) or transient_periods < 0:
        raise CaseError(f"transient_periods: must be a non-negative integer, got {transient_periods!r}")
    fm = GearFlowMap(model, period, "mesh_frequency", {"torque": T}, rtol=rtol, atol=atol,
                     monodromy_rtol=monodromy_rtol)
    y0, cost = initial_guess(model, mesh_frequency_hz, T, initial, int(transient_periods),
                             transient_rtol, fm.atol * transient_rtol / rtol)
    opts = options if options is not None else ShootingOptions(relaxation_periods=20)
    orbit = find_periodic_orbit(fm, y0, float(mesh_frequency_hz), opts)
    return dataclasses.replace(orbit, counters={**orbit.counters, **cost})


@dataclass(frozen=True)
class OrbitSamples(SampledRun):
    """Time history of a gear periodic orbit over one period, SI units.

    ``t`` [s] from the orbit's start (tau = f_m t); ``q``, ``v`` absolute
    displacements [m] and velocities [m/s] (rotations as u = r theta);
    ``mesh_deflection`` Delta [m] and ``mesh_force`` k g [N]; ``contact`` the
    contact state per sample. Samples cover [0, period) (the end point is the
    start point again).

    ``status`` is "ok" or what failed and where; the first
    ``computed_samples`` samples are computed (all when ok), the others NaN
    with contact code 2. :meth:`rms`, :meth:`peak_to_peak` and
    :meth:`max_abs` refuse a failed integration with
    :class:`~gearbif.integrate.result.FailedRunError`, or measure the computed
    part with ``computed_only=True``.
    """

    t: np.ndarray
    tau: np.ndarray
    q: np.ndarray
    v: np.ndarray
    dof_names: tuple
    radii: np.ndarray
    mesh_names: tuple
    mesh_deflection: np.ndarray
    mesh_force: np.ndarray
    contact: np.ndarray
    status: str
    computed_samples: int

    def coordinate(self, name: str) -> np.ndarray:
        """``sun.u``, ``sun.theta``, ``planet1.u_dot``, ``mesh:NAME``, ``force:NAME`` (see SimulationResult)."""
        return select_quantity(name, self.dof_names, self.radii, self.mesh_names, self.q, self.v,
                               self.mesh_deflection, self.mesh_force)

    def _measured(self, what: str, name: str, computed_only: bool) -> np.ndarray:
        return self.coordinate(name)[self.valid_samples(f"{what} of {name}", computed_only)]

    def rms(self, name: str = "sun.u", computed_only: bool = False) -> float:
        """RMS about the mean over the period."""
        return rms_about_mean(self._measured("rms", name, computed_only))

    def peak_to_peak(self, name: str = "sun.u", computed_only: bool = False) -> float:
        x = self._measured("peak-to-peak", name, computed_only)
        return float(x.max() - x.min())

    def max_abs(self, name: str, computed_only: bool = False) -> float:
        return float(np.max(np.abs(self._measured("max |x|", name, computed_only))))


def _orbit_args(model, orbit: PeriodicOrbit):
    par = orbit.parameters
    if "mesh_frequency" not in par:
        raise CaseError("orbit: not a gear orbit (no mesh_frequency parameter)")
    return par["mesh_frequency"], par["torque"], model.args(par["mesh_frequency"], par["torque"])


def _tolerances(model, orbit):
    tol = orbit.tolerances or {}
    rtol = tol.get("rtol", 1e-10)
    atol = tol.get("atol")
    if atol is None:
        from ..integrate.flow import default_atol
        atol = default_atol(model, rtol)
    return rtol, atol


def orbit_samples(model, orbit: PeriodicOrbit, samples_per_period: int = 100, *,
                  max_steps: int = 100_000_000) -> OrbitSamples:
    """Integrate the orbit once from its start state and sample it (SI units).

    ``samples_per_period`` samples per mesh period, over the whole orbit
    (``period_k`` mesh periods), at most ``max_steps`` integration steps. An
    integration that fails keeps the samples computed before it stopped and
    marks the rest (see :class:`OrbitSamples`).
    """
    model = as_model(model)
    if not isinstance(samples_per_period, (int, np.integer)) or samples_per_period < 1:
        raise CaseError(f"samples_per_period: must be a positive integer, got {samples_per_period!r}")
    f, T, args = _orbit_args(model, orbit)
    rtol, atol = _tolerances(model, orbit)
    k = orbit.period_k
    tau = _grid(k, samples_per_period)
    fr = _flow(model, args, np.ascontiguousarray(orbit.x0, dtype=float), k, tau, rtol, atol,
               _step_limit(max_steps))
    return _samples(model, args, f, k, tau, fr.y_out, fr.mode_out, fr)


def _grid(k: int, samples_per_period: int) -> np.ndarray:
    return np.arange(k * samples_per_period) / samples_per_period


def _samples(model, args, f, k, tau, y_out, mode_out, fr) -> OrbitSamples:
    """OrbitSamples of the samples ``y_out`` at ``tau`` of the flow ``fr``."""
    count = computed_count(tau, fr.ok, fr.tau_end)
    y_out, mode_out = mark_uncomputed(y_out, mode_out, count)
    q, v = model.from_kernel_state(y_out, f)
    defl, force = mesh_quantities(args, tau, y_out, mode_out, count)
    return OrbitSamples(t=tau / f, tau=tau, q=q, v=v, dof_names=model.dof_names,
                        radii=radii_of(model), mesh_names=model.mesh_names,
                        mesh_deflection=defl, mesh_force=force, contact=mode_out.astype(np.int8),
                        status="ok" if fr.ok else stopped_at(fr.message, fr.tau_end, f, k),
                        computed_samples=count)


@dataclass(frozen=True)
class GrazingMargins(RunStatus):
    """Per mesh, the minima over the orbit of D - b and of D + b [m].

    Attributes
    ----------
    mesh_names : tuple of str
    half_backlash : (nm,) b [m]
    loss : (nm,) min over the period of D - b: > 0 the teeth never separate on
        the drive side; < 0 they do (its magnitude: how deep into the gap).
    back : (nm,) min over the period of D + b: > 0 no back-side contact.
    loss_tau, back_tau : (nm,) where the minima are [mesh cycles from the start].
    status : "ok" or what failed and where (every margin NaN then).
    Linear meshes (b = 0) have NaN margins.
    """

    mesh_names: tuple
    half_backlash: np.ndarray
    loss: np.ndarray
    back: np.ndarray
    loss_tau: np.ndarray
    back_tau: np.ndarray
    status: str

    def test_functions(self) -> np.ndarray:
        """[loss / b, back / b] over the meshes with backlash (grazing where one changes sign).

        Refuses margins whose integration failed (:class:`FailedRunError`).
        """
        self.require_success("grazing test functions")
        nl = self.half_backlash > 0
        return np.concatenate([self.loss[nl] / self.half_backlash[nl],
                               self.back[nl] / self.half_backlash[nl]])

    def as_dict(self) -> dict:
        return {name: {"loss": float(self.loss[m]), "back": float(self.back[m]),
                       "loss_tau": float(self.loss_tau[m]), "back_tau": float(self.back_tau[m])}
                for m, name in enumerate(self.mesh_names)}


def _event_values(model, args, taus, ys, modes):
    out = np.empty((taus.size, 2 * model.n_mesh))
    gk.gear_event_values(np.ascontiguousarray(taus, dtype=float), np.ascontiguousarray(ys),
                         np.ascontiguousarray(modes, dtype=np.int64), args, out)
    return out


def _local_minima(h: np.ndarray, count: int) -> np.ndarray:
    """Indices of the lowest ``count`` local minima of a periodic sequence."""
    left = np.roll(h, 1)
    right = np.roll(h, -1)
    idx = np.flatnonzero((h <= left) & (h <= right))
    if idx.size == 0:
        idx = np.array([int(np.argmin(h))])
    return idx[np.argsort(h[idx])][:count]


def _parabola_vertex(t: np.ndarray, h: np.ndarray) -> tuple[float, float]:
    """Vertex of the parabola through three points (falls back to the middle point)."""
    t0, t1, t2 = t
    h0, h1, h2 = h
    d = (t0 - t1) * (t0 - t2) * (t1 - t2)
    a = (t2 * (h1 - h0) + t1 * (h0 - h2) + t0 * (h2 - h1)) / d
    b = (t2 * t2 * (h0 - h1) + t1 * t1 * (h2 - h0) + t0 * t0 * (h1 - h2)) / d
    if not a > 0:
        return t1, h1
    tv = -b / (2 * a)
    if not (t0 <= tv <= t2):
        return t1, h1
    c = h1 - a * t1 * t1 - b * t1
    return tv, a * tv * tv + b * tv + c


def _step_limit(max_steps) -> int:
    if not isinstance(max_steps, (int, np.integer)) or isinstance(max_steps, bool) or max_steps < 1:
        raise CaseError(f"max_steps: must be a positive integer, got {max_steps!r}")
    return int(max_steps)


def grazing_margins(model, orbit: PeriodicOrbit, samples_per_period: int = 200,
                    refine_points: int = 48, candidates: int = 3, *,
                    max_steps: int = 100_000_000) -> GrazingMargins:
    """Distance of a gear orbit to contact loss and to back contact, per mesh.

    The event functions :math:`h_{2m} = D_m - b_m` and :math:`h_{2m+1} = D_m +
    b_m` are sampled ``samples_per_period`` times per mesh period on the
    integrator's dense output; around the ``candidates`` lowest local minima
    of each, the bracket of two sample spacings is resampled with
    ``refine_points`` points (one more integration for all brackets), and
    the minimum is the vertex of the parabola through the three finest
    samples around it. D is smooth near a minimum (z is C^1 in time whatever
    the contact state, and smooth inside one state), so with fine spacing
    delta the vertex value errs by O(h'''^2 delta^4 / h''): about 1e-12 b
    for the defaults on the paper cases, below the integration error.
    Each of the two integrations takes at most ``max_steps`` steps.

    Returns
    -------
    GrazingMargins
        With NaN margins and the failure as its ``status`` if an integration
        failed.
    """
    model = as_model(model)
    f, T, args = _orbit_args(model, orbit)
    rtol, atol = _tolerances(model, orbit)
    k = orbit.period_k
    tau = _grid(k, samples_per_period)
    max_steps = _step_limit(max_steps)
    fr = _flow(model, args, np.ascontiguousarray(orbit.x0, dtype=float), k, tau, rtol, atol,
               max_steps)
    return _margins(model, orbit, args, f, tau, fr.y_out, fr.mode_out, fr, samples_per_period,
                    refine_points, candidates, max_steps)


def orbit_samples_and_margins(model, orbit: PeriodicOrbit, samples_per_period: int = 64,
                              margin_samples_per_period: int = 200, *,
                              max_steps: int = 100_000_000) -> tuple[OrbitSamples, GrazingMargins]:
    """:func:`orbit_samples` and :func:`grazing_margins` from one integration of the orbit.

    The samples of both are taken from the dense output of one run at the
    union of their grids (the steps do not depend on where output is
    requested, so every sample equals that of the separate runs); the
    margins' refinement is the second integration, as in :func:`grazing_margins`.
    """
    model = as_model(model)
    for name, v in (("samples_per_period", samples_per_period),
                    ("margin_samples_per_period", margin_samples_per_period)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
            raise CaseError(f"{name}: must be a positive integer, got {v!r}")
    f, T, args = _orbit_args(model, orbit)
    rtol, atol = _tolerances(model, orbit)
    k = orbit.period_k
    max_steps = _step_limit(max_steps)
    tau_s, tau_m = _grid(k, samples_per_period), _grid(k, margin_samples_per_period)
    tau = np.union1d(tau_s, tau_m)
    fr = _flow(model, args, np.ascontiguousarray(orbit.x0, dtype=float), k, tau, rtol, atol,
               max_steps)
    i_s, i_m = np.searchsorted(tau, tau_s), np.searchsorted(tau, tau_m)
    samples = _samples(model, args, f, k, tau_s, fr.y_out[i_s], fr.mode_out[i_s], fr)
    margins = _margins(model, orbit, args, f, tau_m, fr.y_out[i_m], fr.mode_out[i_m], fr,
                       margin_samples_per_period, 48, 3, max_steps)
    return samples, margins


def _margins(model, orbit, args, f, tau, y_out, mode_out, fr, samples_per_period, refine_points,
             candidates, max_steps) -> GrazingMargins:
    """Grazing margins from the first-pass samples ``y_out`` at ``tau`` of the flow ``fr``."""
    rtol, atol = _tolerances(model, orbit)
    k = orbit.period_k
    nm = model.n_mesh
    y0 = np.ascontiguousarray(orbit.x0, dtype=float)
    b = np.asarray(model.arrays.b, dtype=float)
    nan = np.full(nm, np.nan)
    if not fr.ok:
        return GrazingMargins(model.mesh_names, b, nan, nan.copy(), nan.copy(), nan.copy(),
                              stopped_at(fr.message, fr.tau_end, f, k))
    H = _event_values(model, args, tau, y_out, mode_out)
    dt = 1.0 / samples_per_period
    brackets = []          # (event j, fine tau array)
    for j in range(2 * nm):
        if b[j // 2] == 0.0:
            continue
        for i in _local_minima(H[:, j], candidates):
            c = tau[i]
            brackets.append((j, c - dt + 2 * dt * np.arange(refine_points + 1) / refine_points))
    loss, back = nan.copy(), nan.copy()
    loss_tau, back_tau = nan.copy(), nan.copy()
    if brackets:
        fine = np.concatenate([fb for _, fb in brackets])
        wrapped = np.mod(fine, k)
        order = np.argsort(wrapped, kind="stable")
        fr2 = _flow(model, args, y0, k, wrapped[order], rtol, atol, max_steps)
        if not fr2.ok:
            return GrazingMargins(model.mesh_names, b, nan, nan.copy(), nan.copy(), nan.copy(),
                                  "refinement: " + stopped_at(fr2.message, fr2.tau_end, f, k))
        Hs = np.empty((fine.size, 2 * nm))
        Hs[order] = _event_values(model, args, wrapped[order], fr2.y_out, fr2.mode_out)
        pos = 0
        best = {}
        for j, fb in brackets:
            h = Hs[pos:pos + fb.size, j]
            pos += fb.size
            i = int(np.argmin(h))
            if 0 < i < fb.size - 1:
                tv, hv = _parabola_vertex(fb[i - 1:i + 2], h[i - 1:i + 2])
            else:
                tv, hv = fb[i], h[i]
            if j not in best or hv < best[j][1]:
                best[j] = (float(np.mod(tv, k)), float(hv))
        for j, (tv, hv) in best.items():
            m = j // 2
            if j % 2 == 0:
                loss[m], loss_tau[m] = hv, tv
            else:
                back[m], back_tau[m] = hv, tv
    return GrazingMargins(model.mesh_names, b, loss, back, loss_tau, back_tau, "ok")
