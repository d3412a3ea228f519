"""Long gear runs on transition matrices over a grid of the mesh period.

Inside one contact state the gear's vector field is affine in the state and
periodic in the mesh phase, so its flow over the sub-interval
:math:`[\\tau_j, \\tau_{j+1}]` of a grid of G points per mesh period is

.. math:: y(\\tau_{j+1}) = \\Phi_j\\, y(\\tau_j) + p_j ,
   \\qquad \\dot\\Phi = J(\\tau)\\,\\Phi,\\ \\Phi(\\tau_j) = I,
   \\qquad \\dot p = f(\\tau, p),\\ p(\\tau_j) = 0,

with :math:`\\Phi_j, p_j` the same in every period. :class:`TransitionFlow`
computes them once per contact state the run visits (DOP853 at
``table_rtol`` with the monodromy columns under step-size control: exact to
that accuracy, far tighter than the run's) and then advances the state by one
matrix-vector product per sub-interval (:func:`gearbif.kernels.transition.transition_run`,
one compiled loop that also calls the integrator where it must; it comes back
here only to have a table entry computed).
The stiff bearing and ring modes (183 kHz in the paper's full model) cost
nothing there: the products are exact for them.

Where the contact state may change, the run is the kernel integrator's: every
sub-interval in which an event function changes sign, or where the cubic
Hermite screen of its values and rates at the ends allows a dip through zero
(:func:`gearbif.kernels.events.dip_suspected`, the screen the integrator
applies to its own steps), and every sub-interval with a sample strictly
inside, is integrated by DOP853 at the run's tolerances with located events,
and the walk goes on from its end in the contact state found there. So the
events, their times and the contact states are the integrator's; the
accuracy of the run is the integrator's at its tolerance near the events and
the tables' elsewhere.

Samples on grid points (``samples_per_period`` dividing the grid) are the
state there. Each integrated sub-interval starts at the previous one's mean
step instead of the integrator's automatic first step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..kernels import codes as rk
from ..kernels.codes import step_control
from ..kernels.gear_integrate import integrate_gear, transition_pointers, transition_run_gear
from ..kernels.transition import RUN_NEW_STATE, RUN_NO_TABLE
from ..model.case import CaseError
from .flow import FlowResult, default_atol, divergence_bound, initial_mode

#: default tolerance of the transition tables (DOP853 with the matrix columns controlled)
TABLE_RTOL = 1e-12

#: default longest sub-interval [s]: a few steps of the integrator's own
#: stability limit on the paper's stiffest mode, so that the dip screen over a
#: sub-interval sees what the integrator's screen over its steps would
MAX_SUBINTERVAL_S = 4e-6

#: fewest grid points per mesh period
MIN_GRID = 32

#: table entries built at once when a run needs one (that one and the next phases)
FILL_AHEAD = 8

#: memory for the tables of one flow [bytes] (2 MB per contact state for the
#: paper's full model at 2100 Hz with 200 grid points)
MAX_TABLE_BYTES = 256 * 2**20


def grid_points(mesh_frequency_hz: float, samples_per_period: int = 1,
                max_subinterval_s: float = MAX_SUBINTERVAL_S) -> int:
    """Grid points per mesh period: a multiple of ``samples_per_period``, sub-intervals <= the bound."""
    if not (mesh_frequency_hz > 0.0 and math.isfinite(mesh_frequency_hz)):
        raise ValueError(f"mesh_frequency_hz: must be positive and finite, got {mesh_frequency_hz}")
    if not (max_subinterval_s > 0.0):
        raise ValueError(f"max_subinterval_s: must be positive, got {max_subinterval_s}")
    spp = max(int(samples_per_period), 1)
    need = max(MIN_GRID, math.ceil(1.0 / (mesh_frequency_hz * max_subinterval_s)))
    return spp * math.ceil(need / spp)


@dataclass
class TransitionStats:
    """Cost counters of a :class:`TransitionFlow` (accumulated over its runs)."""

    tables: int = 0
    table_entries: int = 0
    table_steps: int = 0
    table_seconds: float = 0.0
    grid_steps: int = 0
    fallback_intervals: int = 0

    def counters(self, grid: int) -> dict:
        """The run counters a simulation result records (beside the integrator's)."""
        return {"grid_points_per_period": grid, "grid_steps": self.grid_steps,
                "fallback_intervals": self.fallback_intervals,
                "table_entries": self.table_entries, "table_steps": self.table_steps,
                "table_seconds": self.table_seconds}


_NO_INT = np.empty(0, dtype=np.int64)
_NO_BOOL = np.empty(0, dtype=np.bool_)
_NO_T = np.empty(0)


@dataclass
class TransitionFlow:
    """Runs of one gear model at one operating point on transition matrices.

    The tables of the contact states met so far are rows of ``Phi`` (S, G, n2,
    n2), ``p`` (S, G, n2) and ``built`` (S, G), state s being ``keys[s]``;
    entries are computed when a run first needs them, so a contact state the
    run passes through near its events costs only those phases.

    Parameters
    ----------
    model : GearModel
        A model without condensed coordinates.
    args : tuple
        ``model.args(f, T)``; the tables hold for these arguments only.
    grid : int
        Grid points per mesh period (:func:`grid_points`).
    table_rtol : float
        Relative tolerance of the tables' integration.
    max_table_bytes : int
        Memory for tables; beyond it the oldest contact state's table is
        dropped (and rebuilt if the run comes back to it).
    """

    model: object
    args: tuple
    grid: int
    table_rtol: float = TABLE_RTOL
    max_table_bytes: int = MAX_TABLE_BYTES
    stats: TransitionStats = field(default_factory=TransitionStats)

    def __post_init__(self):
        if getattr(self.model, "condensation", None) is not None:
            raise CaseError("options.method: 'transition' needs a model without condensed "
                            "coordinates (leave condense_above_hz unset)")
        if int(self.grid) < 1:
            raise ValueError(f"grid: must be a positive number of points, got {self.grid}")
        self.grid = int(self.grid)
        n2 = 2 * self.model.n
        #: contact states whose tables are kept at once (at least two: both sides of an event)
        self.max_tables = max(2, int(self.max_table_bytes) // (8 * self.grid * n2 * (n2 + 1)))
        self._ctrl = step_control("dop853", self.table_rtol,
                                  default_atol(self.model, self.table_rtol), n2,
                                  y_bound=divergence_bound(self.model), var_error=True)
        self._no_y = np.empty((0, n2))
        self._no_mode = np.empty((0, self.model.n_mesh), dtype=np.int64)
        self._cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64)
        self._h_table = 0.0
        self.n_keys = 0
        self._next_evicted = 0
        self._allocate(min(2, self.max_tables))

    def _allocate(self, capacity: int) -> None:
        G, n2, nm = self.grid, 2 * self.model.n, self.model.n_mesh
        old = None if self.n_keys == 0 else (self.Phi, self.p, self.built, self.keys)
        self.Phi = np.empty((capacity, G, n2, n2))
        self.p = np.empty((capacity, G, n2))
        self.built = np.zeros((capacity, G), dtype=np.bool_)
        self.keys = np.zeros((capacity, nm), dtype=np.int64)
        if old is not None:
            k = self.n_keys
            self.Phi[:k], self.p[:k], self.built[:k], self.keys[:k] = (a[:k] for a in old)

    # -- tables -------------------------------------------------------------------
    def state_index(self, mode) -> int:
        """Row of contact state ``mode`` in the tables (a new, empty row on first use)."""
        mode = np.asarray(mode, dtype=np.int64)
        hit = np.flatnonzero((self.keys[:self.n_keys] == mode).all(axis=1))
        if hit.size:
            return int(hit[0])
        if self.n_keys < self.keys.shape[0]:
            s = self.n_keys
            self.n_keys += 1
        elif self.keys.shape[0] < self.max_tables:
            self._allocate(min(2 * self.keys.shape[0], self.max_tables))
            s = self.n_keys
            self.n_keys += 1
        else:                        # memory full: the oldest state's row is reused
            s = self._next_evicted
            self._next_evicted = (s + 1) % self.keys.shape[0]
        self.keys[s] = mode
        self.built[s] = False
        self.stats.tables += 1
        return s

    def fill(self, s: int, j: int) -> None:
        """Entry (s, j): V' = J V, V = I and y' = f(y), y = 0 over sub-interval j in state s."""
        G = self.grid
        n2 = self.p.shape[2]
        wall = time.perf_counter()
        cnt = self._cnt
        steps0 = int(cnt[rk.C_NSTEP])
        V = np.eye(n2)
        mode = self.keys[s].copy()
        ctrl = self._ctrl
        if self._h_table > 0.0:
            ctrl = ctrl._replace(h0=self._h_table)
        _, y_end, status, _ = integrate_gear(
            self.args, j / G, (j + 1) / G, np.zeros(n2), mode, V, ctrl, _NO_T, self._no_y,
            self._no_mode, _NO_INT, _NO_BOOL, _NO_T, _NO_INT, _NO_INT, cnt)
        if status < 0:
            raise RuntimeError(f"transition table of contact state {tuple(self.keys[s])}: "
                               f"sub-interval {j} failed with kernel status {status}")
        self.Phi[s, j] = V
        self.p[s, j] = y_end
        self.built[s, j] = True
        steps = int(cnt[rk.C_NSTEP]) - steps0
        # the next entry starts at this one's mean step: no step-size search from scratch
        self._h_table = 1.0 / (G * max(steps, 1))
        self.stats.table_entries += 1
        self.stats.table_steps += steps
        self.stats.table_seconds += time.perf_counter() - wall

    # -- runs ---------------------------------------------------------------------
    def run(self, y0, tau0: float, tau1: float, *, rtol: float, atol, mode0=None,
            tau_out=None, max_events: int = 100_000, max_steps: int = 100_000_000,
            counters=None) -> FlowResult:
        """Integrate from tau0 to tau1 (mesh cycles): :func:`gear_flow`'s result, same meaning.

        ``rtol, atol`` are the integrator's where the contact state may change;
        ``max_steps`` bounds its steps. ``counters`` accumulates the
        integrator's counters (its steps, evaluations and events); the grid's
        steps and the tables' cost are in :attr:`stats`.
        """
        model, args, G = self.model, self.args, self.grid
        if not (math.isfinite(tau0) and math.isfinite(tau1) and tau1 >= tau0):
            raise ValueError(f"tau1: must be finite and not before tau0 = {tau0}, got {tau1}")
        y = np.ascontiguousarray(y0, dtype=float).copy()
        n2 = y.shape[0]
        mode = (initial_mode(model, args, tau0, y) if mode0 is None
                else np.array(mode0, dtype=np.int64))
        tau_out = np.ascontiguousarray(np.empty(0) if tau_out is None else tau_out, dtype=float)
        y_out = np.full((tau_out.shape[0], n2), np.nan)
        mode_out = np.full((tau_out.shape[0], model.n_mesh), 2, dtype=np.int64)
        cnt = np.zeros(rk.N_COUNTERS, dtype=np.int64) if counters is None else counters
        i_out = int(np.searchsorted(tau_out, tau0 - 1e-12, side="left"))   # earlier ones: NaN
        nev = 2 * model.n_mesh
        every_terminal = np.ones(nev, dtype=np.bool_)
        ev_log = (np.empty(max(max_events, 1)), np.empty(max(max_events, 1), dtype=np.int64),
                  np.empty(max(max_events, 1), dtype=np.int64))
        ctrl = step_control("dop853", rtol, atol, n2, y_bound=divergence_bound(model),
                            max_steps=max_steps)
        steps0 = int(cnt[rk.C_NSTEP])
        stats = np.zeros(2, dtype=np.int64)
        ev_dir = np.zeros(nev, dtype=np.int64)
        pointers = transition_pointers(args, y, mode, ctrl, ev_dir, cnt)
        tau, n_logged, status = float(tau0), 0, rk.STATUS_OK
        while True:
            tau, i_out, n_logged, reason, status, h_last = transition_run_gear(
                pointers, args, (self.Phi, self.p, self.built, self.keys, self.n_keys), y, mode,
                tau, float(tau1), G, tau_out, i_out, y_out, mode_out, ctrl.y_bound, ctrl,
                ev_dir, every_terminal, ev_log, n_logged, max_events, cnt, steps0, stats)
            if h_last > 0.0:
                ctrl = ctrl._replace(h0=float(h_last))
            if reason == RUN_NEW_STATE:
                self.state_index(mode)
            elif reason == RUN_NO_TABLE:
                # this entry and the next few of the state: a run that is in a contact
                # state at one phase goes on to the next, and each return here types the
                # loop's arguments again
                s = self.state_index(mode)
                j = int(round(tau * G))
                for k in range(j, j + FILL_AHEAD):
                    if not self.built[s, k % G]:
                        self.fill(s, k % G)
            else:
                break
        self.stats.grid_steps += int(stats[0])
        self.stats.fallback_intervals += int(stats[1])
        return FlowResult(tau, y, mode, None, y_out, mode_out, ev_log[0][:n_logged].copy(),
                          ev_log[1][:n_logged].copy(), ev_log[2][:n_logged].copy(), status, cnt)


def table_rtol_for(rtol: float) -> float:
    """Tolerance of the tables for a run at ``rtol``: a hundredth of it, within [1e-13, 1e-10]."""
    return min(max(1e-2 * float(rtol), 1e-13), 1e-10)


def simulation_flow(model, mesh_frequency_hz: float, args, rtol: float,
                    samples_per_period: int) -> TransitionFlow:
    """The flow of one :func:`gearbif.integrate.simulate.simulate` run: samples on its grid."""
    return TransitionFlow(model, args, grid_points(mesh_frequency_hz, samples_per_period),
                          table_rtol=table_rtol_for(rtol))
