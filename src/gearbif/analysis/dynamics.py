"""A periodically forced system at one operating point, advanced in whole forcing periods.

The regime verdict (:mod:`gearbif.analysis.verdict`) needs four things of a
system, whatever it is: advance the trajectory by whole forcing periods,
optionally with one tangent vector (the increments :math:`\\log\\|v\\|` of the
Benettin/QR estimate of :math:`\\lambda_1`, one per period, and the state after
every period: the stroboscopic samples of the same trajectory); shoot for a
period-k orbit from the current state; measure distances in the state's own
scale; and say whether a state keeps the system's symmetry. Two
implementations:

* :class:`GearDynamics` -- the gear model on its cached kernels (kernel state
  ``[z, dz/dtau]``, time in mesh cycles, contact events and saltation);
* :class:`ForcedSystemDynamics` -- any jitted system ``rhs(t, y, mode, args,
  out)`` with ``jvp`` and a forcing period T (textbook checks).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..integrate.flow import (STATUS_TEXT, default_atol, divergence_bound, gear_flow,
                              initial_mode, static_deflection)
from ..integrate.generic import ode_flow
from ..kernels import codes, pairs
from ..kernels.codes import step_control
from ..kernels.gear_integrate import benettin_qr_gear
from ..kernels.lyapunov import benettin_qr
from ..kernels.rk import integrate as rk_integrate
from ..kernels.noop import no_event_grad, no_events, no_on_event
from ..periodic.flowmap import OdeFlowMap
from ..periodic.gear_orbits import gear_periodic_orbit
from ..periodic.shooting import PeriodicOrbit, ShootingOptions, find_periodic_orbit

__all__ = ["Block", "ForcedDynamics", "GearDynamics", "ForcedSystemDynamics"]


@dataclass(frozen=True)
class Block:
    """One advance: ``states`` after every period (periods, n), ``log_growth`` (periods,) or None."""

    states: np.ndarray
    log_growth: np.ndarray | None
    ok: bool
    message: str


class ForcedDynamics(ABC):
    """A forced system at one parameter point (see the module docstring).

    Attributes: ``n`` (state size), ``forcing_period`` [s or the system's time
    unit], ``state`` (current state, at a whole number of periods), ``periods``
    (whole periods integrated so far), ``counters`` (cost), ``seed``.
    """

    n: int
    forcing_period: float
    #: the attributes that make up the trajectory (what :meth:`snapshot` keeps)
    _trajectory = ("state", "tangent", "periods")

    def __init__(self, state: np.ndarray, seed: int = 0):
        self.state = np.ascontiguousarray(state, dtype=float).copy()
        rng = np.random.default_rng(seed)
        q = rng.standard_normal((self.state.size, 1))
        self.tangent = q / np.linalg.norm(q)
        self.periods = 0
        self.counters = {"periods": 0, "tangent_periods": 0, "shooting_flow_maps": 0,
                         "shooting_monodromies": 0, "rhs_evaluations": 0, "seconds": 0.0}

    def snapshot(self) -> dict:
        """The trajectory as it is now (state, tangent vector, time, contact mode), copied."""
        return {name: (getattr(self, name).copy() if isinstance(getattr(self, name), np.ndarray)
                       else getattr(self, name)) for name in self._trajectory}

    def restore(self, snap: dict) -> None:
        """Put the trajectory back where :meth:`snapshot` took it (the costs stay counted)."""
        for name, value in snap.items():
            setattr(self, name, value.copy() if isinstance(value, np.ndarray) else value)

    def _count(self, cnt, periods: int, tangent: bool, seconds: float) -> None:
        self.counters["periods"] += int(periods)
        self.counters["tangent_periods"] += int(periods) if tangent else 0
        self.counters["rhs_evaluations"] += int(cnt[codes.C_NFEV])
        self.counters["seconds"] += float(seconds)

    def _count_shooting(self, c) -> None:
        """Add a shooting's cost (its flow-map counters) to this trajectory's counters."""
        self.counters["shooting_flow_maps"] += int(c.get("flow_evaluations", 0))
        self.counters["shooting_monodromies"] += int(c.get("monodromy_evaluations", 0))
        self.counters["rhs_evaluations"] += int(c.get("rhs_evaluations", 0))
        self.counters["seconds"] += float(c.get("seconds", 0.0))

    def _tangent_buffers(self, periods: int) -> tuple:
        """Outputs of a Benettin kernel over ``periods`` chunks of one tangent vector:
        end state, log growth, history and the state at each chunk's end (NaN if not reached)."""
        return (np.empty(self.n), np.zeros((periods, 1)), np.zeros((periods, 1)),
                np.full((periods, self.n), np.nan))

    @staticmethod
    def _tangent_block(code: int, done: int, log_r: np.ndarray, y_chunks: np.ndarray) -> tuple:
        """(ok, chunks done, states, log growth per chunk, message) of a Benettin kernel run."""
        done = max(int(done), 0)
        message = "ok" if code >= 0 else STATUS_TEXT.get(code, f"status {code}")
        return code >= 0, done, y_chunks[:done], log_r[:done, 0], message

    def _finish_block(self, cnt, done: int, tangent: bool, seconds: float, ok: bool, end,
                      states: np.ndarray, growth, message: str) -> Block:
        """Count the block, move to its end state (the last state reached if it failed)."""
        self._count(cnt, done, tangent, seconds)
        self.periods += done
        if ok:
            self.state = np.ascontiguousarray(end, dtype=float).copy()
        elif done:
            self.state = states[-1].copy()
        return Block(states, growth, ok, message)

    @abstractmethod
    def advance(self, periods: int, tangent: bool) -> Block:
        """Integrate ``periods`` forcing periods from the current state (it moves on)."""

    def shoot(self, k: int) -> PeriodicOrbit:
        """Newton shooting for a period-k orbit from the current state."""
        return self.shoot_from(k, self.state)

    @abstractmethod
    def shoot_from(self, k: int, x0: np.ndarray) -> PeriodicOrbit:
        """Newton shooting for a period-k orbit from x0 (the trajectory does not move)."""

    @abstractmethod
    def orbit_points(self, orbit: PeriodicOrbit) -> np.ndarray:
        """The k stroboscopic points (k, n) of a period-k orbit."""

    @abstractmethod
    def section(self, states: np.ndarray) -> np.ndarray:
        """Stroboscopic samples in comparable units (rows of ``states``)."""

    @abstractmethod
    def scale(self, x: np.ndarray) -> float:
        """Length of reference for a distance near the state x."""

    def symmetric(self, state: np.ndarray) -> bool | None:
        """Whether a state keeps the system's symmetry (None: no symmetry to keep)."""
        return None

    def breaks_symmetry(self, vector: np.ndarray) -> bool | None:
        """Whether a direction (e.g. a Floquet vector) leaves the symmetric subspace."""
        return None

    def set_state(self, x: np.ndarray) -> None:
        """Move the trajectory to x (a push-off, a restart)."""
        self.state = np.ascontiguousarray(x, dtype=float).copy()

    def distance_to(self, points: np.ndarray, x: np.ndarray | None = None) -> float:
        """Distance of x (default: the state) to the nearest of ``points``, relative to scale."""
        x = self.state if x is None else x
        d = float(np.min(np.linalg.norm(points - x[None, :], axis=1)))
        return d / self.scale(points[0])


class GearDynamics(ForcedDynamics):
    """The gear model at (f_m, T) on its cached kernels (module docstring).

    The state is the kernel state at tau = integer (the mesh phase of every
    stroboscopic sample is the same); the section coordinates are
    ``[z - z_eq, (dz/dtau) / 2 pi]`` (metres: the velocity divided by the mesh
    angular frequency), relative to the static equilibrium at the torque.
    """

    _trajectory = ForcedDynamics._trajectory + ("tau", "mode")

    def __init__(self, model, mesh_frequency_hz: float, torque: float, state: np.ndarray, *,
                 rtol: float = 1e-8, method: str = "dop853", shooting_rtol: float = 1e-10,
                 seed: int = 0, max_steps: int = 100_000_000):
        super().__init__(state, seed)
        self.model = model
        self.f = float(mesh_frequency_hz)
        self.T = float(torque)
        self.args = model.args(self.f, self.T)
        self.n = 2 * model.n
        self.forcing_period = 1.0 / self.f
        self.rtol = float(rtol)
        self.atol = default_atol(model, self.rtol, factor=1.0)
        self.method = method
        self.shooting_rtol = float(shooting_rtol)
        self.max_steps = int(max_steps)
        self.tau = 0.0
        self.mode = initial_mode(model, self.args, 0.0, self.state)
        self.z_eq = model.equilibrium_state(self.T)
        self.length = static_deflection(model) + (float(np.max(model.arrays.b))
                                                  if model.arrays.b.size else 0.0)
        names = model.dof_names
        self._sun = [i for i, nm in enumerate(names) if nm in ("sun.x", "sun.y")]
        self.ctrl = step_control(method, self.rtol, self.atol, self.n, max_steps=self.max_steps,
                                 y_bound=divergence_bound(model))

    def set_state(self, x: np.ndarray) -> None:
        super().set_state(x)
        self.mode = initial_mode(self.model, self.args, 0.0, self.state)

    def advance(self, periods: int, tangent: bool) -> Block:
        periods = int(periods)
        cnt = np.zeros(codes.N_COUNTERS, dtype=np.int64)
        wall = time.perf_counter()
        if tangent:
            end, log_r, hist, y_chunks = self._tangent_buffers(periods)
            ev_dir = np.zeros(2 * self.model.n_mesh, dtype=np.int64)
            t_end, code, done = benettin_qr_gear(
                self.args, float(self.tau), 0.0, self.state, self.mode, self.tangent, 1.0,
                periods, 0, self.ctrl, ev_dir, end, log_r, hist, y_chunks, cnt)
            ok, done, states, growth, message = self._tangent_block(code, done, log_r, y_chunks)
        else:
            tau_out = self.tau + np.arange(1, periods + 1, dtype=float)
            fr = gear_flow(self.model, self.args, self.state, float(self.tau),
                           float(self.tau + periods), rtol=self.rtol, atol=self.atol,
                           mode0=self.mode, tau_out=tau_out, max_events=0, counters=cnt,
                           max_steps=self.max_steps, method=self.method)
            ok = fr.ok
            done = int(np.searchsorted(tau_out, fr.tau_end + 1e-9, side="right")) if not ok \
                else periods
            states, growth = fr.y_out[:done].copy(), None
            message = fr.message
            end = fr.y_end
            self.mode = fr.mode_end
        self.tau += done
        return self._finish_block(cnt, done, tangent, time.perf_counter() - wall, ok, end,
                                  states, growth, message)

    def shoot_from(self, k: int, x0: np.ndarray) -> PeriodicOrbit:
        orbit = gear_periodic_orbit(self.model, self.f, self.T, period=int(k),
                                    initial=np.asarray(x0, dtype=float), transient_periods=0,
                                    rtol=self.shooting_rtol,
                                    options=ShootingOptions(max_iter=12))
        self._count_shooting(orbit.counters)
        return orbit

    def orbit_points(self, orbit: PeriodicOrbit) -> np.ndarray:
        k = orbit.period_k
        x0 = np.ascontiguousarray(orbit.x0, dtype=float)
        if k == 1:
            return x0[None, :]
        fr = gear_flow(self.model, self.args, x0, 0.0, float(k - 1), rtol=self.shooting_rtol,
                       atol=default_atol(self.model, self.shooting_rtol),
                       tau_out=np.arange(1.0, float(k)), max_events=0)
        return np.vstack([x0[None, :], fr.y_out])

    def section(self, states: np.ndarray) -> np.ndarray:
        n = self.model.n
        s = np.asarray(states, dtype=float)
        return np.concatenate([s[:, :n] - self.z_eq[None, :n], s[:, n:] / (2.0 * np.pi)],
                              axis=1)

    def scale(self, x: np.ndarray) -> float:
        return float(np.linalg.norm(np.asarray(x) - self.z_eq)) + self.length

    def symmetric(self, state: np.ndarray) -> bool | None:
        if not self._sun:
            return None
        n = self.model.n
        idx = self._sun + [n + i for i in self._sun]
        return bool(np.max(np.abs(np.asarray(state)[idx])) <= 1e-6 * self.length)

    def breaks_symmetry(self, vector: np.ndarray) -> bool | None:
        if not self._sun:
            return None
        n = self.model.n
        v = np.abs(np.asarray(vector))
        idx = self._sun + [n + i for i in self._sun]
        return bool(np.max(v[idx]) > 1e-3 * np.max(v))


class ForcedSystemDynamics(ForcedDynamics):
    """A jitted system ``rhs(t, y, mode, args, out)``, ``jvp``, forced with period T.

    The section coordinates are the state itself; distances are relative to
    ``state_scale`` plus the state's size. The Benettin kernel is compiled per
    system and process (it takes the system's callables).
    """

    _trajectory = ForcedDynamics._trajectory + ("t", "mode")

    def __init__(self, rhs, jvp, args, forcing_period: float, state, *, rtol: float = 1e-10,
                 atol: float = 1e-12, state_scale: float = 1.0, method: str = "dop853",
                 shooting_rtol: float = 1e-11, seed: int = 0, max_steps: int = 10_000_000):
        super().__init__(state, seed)
        self.rhs, self.jvp, self.args = rhs, jvp, args
        self.n = self.state.size
        self.forcing_period = float(forcing_period)
        self.rtol, self.atol = float(rtol), float(atol)
        self.state_scale = float(state_scale)
        self.method = method
        self.shooting_rtol = float(shooting_rtol)
        self.max_steps = int(max_steps)
        self.t = 0.0
        self.mode = np.zeros(1, dtype=np.int64)
        self.ctrl = step_control(method, self.rtol, self.atol, self.n, max_steps=self.max_steps)

    def advance(self, periods: int, tangent: bool) -> Block:
        periods = int(periods)
        T = self.forcing_period
        cnt = np.zeros(codes.N_COUNTERS, dtype=np.int64)
        wall = time.perf_counter()
        if tangent:
            end, log_r, hist, y_chunks = self._tangent_buffers(periods)
            t_end, code, done = benettin_qr(
                rk_integrate, self.rhs, self.jvp, no_events, no_event_grad, no_on_event, self.args,
                float(self.t), 0.0, self.state, self.mode, self.tangent, T, periods, 0,
                self.ctrl, np.zeros(0, dtype=np.int64), end, log_r, hist, y_chunks, cnt,
                pairs.BOTH)
            ok, done, states, growth, message = self._tangent_block(code, done, log_r, y_chunks)
        else:
            t_out = self.t + T * np.arange(1, periods + 1, dtype=float)
            fr = ode_flow(self.rhs, self.args, self.state, self.t, self.t + periods * T,
                          rtol=self.rtol, atol=self.atol, t_out=t_out, counters=cnt,
                          max_steps=self.max_steps, method=self.method)
            ok = fr.ok
            done = periods if ok else int(np.searchsorted(t_out, fr.t_end, side="right"))
            states, growth, message, end = fr.y_out[:done].copy(), None, fr.message, fr.y_end
        self.t += done * T
        return self._finish_block(cnt, done, tangent, time.perf_counter() - wall, ok, end,
                                  states, growth, message)

    def _flowmap(self, k: int) -> OdeFlowMap:
        args = self.args
        # the phase of the section is the current time modulo T (the same for every sample)
        t0 = float(np.fmod(self.t, self.forcing_period))
        return OdeFlowMap(self.rhs, self.jvp, lambda p: args, self.forcing_period, self.n,
                          period_k=int(k), t0=t0, rtol=self.shooting_rtol,
                          atol=self.atol * self.shooting_rtol / self.rtol,
                          state_scale=self.state_scale)

    def shoot_from(self, k: int, x0: np.ndarray) -> PeriodicOrbit:
        fm = self._flowmap(k)
        orbit = find_periodic_orbit(fm, x0, 0.0, ShootingOptions(max_iter=15))
        self._count_shooting(fm.counters.snapshot())
        return orbit

    def orbit_points(self, orbit: PeriodicOrbit) -> np.ndarray:
        k = orbit.period_k
        x0 = np.ascontiguousarray(orbit.x0, dtype=float)
        if k == 1:
            return x0[None, :]
        T = self.forcing_period
        t0 = float(np.fmod(self.t, T))
        fr = ode_flow(self.rhs, self.args, x0, t0, t0 + (k - 1) * T, rtol=self.shooting_rtol,
                      atol=self.atol, t_out=t0 + T * np.arange(1, k), method=self.method)
        return np.vstack([x0[None, :], fr.y_out])

    def section(self, states: np.ndarray) -> np.ndarray:
        return np.asarray(states, dtype=float)

    def scale(self, x: np.ndarray) -> float:
        return float(np.linalg.norm(x)) + self.state_scale
