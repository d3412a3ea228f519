"""Periodic orbits of the gear model: shooting from a transient, time histories, grazing.

* :func:`gear_periodic_orbit` -- Newton shooting (:func:`find_periodic_orbit`)
  on :class:`GearFlowMap`, started by default from the end of a short
  transient (200 mesh periods from the static equilibrium).
* :func:`orbit_samples` -- the orbit's time history in SI units (plots, RMS).

The grazing margins of an orbit are in :mod:`gearbif.periodic.grazing`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..integrate.flow import gear_flow
from ..integrate.partial import computed_count, mark_uncomputed, stopped_at
from ..integrate.result import (FailedRunError, SampledRun, SimulationResult, rms_about_mean,
                                select_quantity)
from ..integrate.simulate import as_model, mesh_quantities, radii_of
from ..kernels import rk
from ..model.case import CaseError
from ..model.limits import check_rtol
from .flowmap import GearFlowMap
from .shooting import PeriodicOrbit, ShootingOptions, find_periodic_orbit

__all__ = ["gear_periodic_orbit", "orbit_samples", "OrbitSamples", "initial_guess"]


def _flow(model, args, y0, tau1, tau_out, rtol, atol, max_steps=100_000_000, counters=None):
    """Plain gear flow from tau = 0 with the variational specialisation (zero columns);
    its cost is added to ``counters`` (a :class:`~gearbif.periodic.FlowCounters`) if given."""
    cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
    wall = time.perf_counter()
    fr = gear_flow(model, args, y0, 0.0, float(tau1), rtol=rtol, atol=atol,
                   V0=np.empty((y0.shape[0], 0)), tau_out=tau_out, max_steps=max_steps,
                   max_events=0, counters=cnt)
    if counters is not None:
        counters.add(cnt, False, time.perf_counter() - wall)
    return fr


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
                        options: ShootingOptions | None = None,
                        var_basis: str = "auto") -> PeriodicOrbit:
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
        ``rtol``; see :class:`~gearbif.periodic.GearFlowMap`), ``var_basis``
        the coordinates of its columns (the flow map's).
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
                     monodromy_rtol=monodromy_rtol, var_basis=var_basis)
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
                  max_steps: int = 100_000_000, counters=None) -> OrbitSamples:
    """Integrate the orbit once from its start state and sample it (SI units).

    ``samples_per_period`` samples per mesh period, over the whole orbit
    (``period_k`` mesh periods), at most ``max_steps`` integration steps. An
    integration that fails keeps the samples computed before it stopped and
    marks the rest (see :class:`OrbitSamples`). ``counters``: a
    :class:`~gearbif.periodic.FlowCounters` the integration's cost is added to.
    """
    model = as_model(model)
    if not isinstance(samples_per_period, (int, np.integer)) or samples_per_period < 1:
        raise CaseError(f"samples_per_period: must be a positive integer, got {samples_per_period!r}")
    f, T, args = _orbit_args(model, orbit)
    rtol, atol = _tolerances(model, orbit)
    k = orbit.period_k
    tau = _grid(k, samples_per_period)
    fr = _flow(model, args, np.ascontiguousarray(orbit.x0, dtype=float), k, tau, rtol, atol,
               _step_limit(max_steps), counters)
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


def _step_limit(max_steps) -> int:
    if not isinstance(max_steps, (int, np.integer)) or isinstance(max_steps, bool) or max_steps < 1:
        raise CaseError(f"max_steps: must be a positive integer, got {max_steps!r}")
    return int(max_steps)


