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
matrix-vector product per sub-interval (:func:`gearbif.kernels.transition.walk_grid`).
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
state there.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..kernels import codes as rk
from ..kernels.codes import step_control
from ..kernels.gear_integrate import integrate_gear
from ..kernels.transition import WALK_DIVERGED, WALK_DONE, WALK_NO_TABLE, walk_grid
from .flow import FlowResult, default_atol, divergence_bound, initial_mode

#: default tolerance of the transition tables (DOP853 with the matrix columns controlled)
TABLE_RTOL = 1e-12

#: default longest sub-interval [s]: a few steps of the integrator's own
#: stability limit on the paper's stiffest mode, so that the dip screen over a
#: sub-interval sees what the integrator's screen over its steps would
MAX_SUBINTERVAL_S = 4e-6

#: fewest grid points per mesh period
MIN_GRID = 32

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


class TransitionTable:
    """Transition matrices and rest responses of one contact state over one mesh period.

    Entries are computed when a run first needs them (``built``): a contact
    state the run passes through near its events needs only those phases.
    """

    def __init__(self, mode: tuple, grid: int, n2: int):
        self.mode = mode
        self.Phi = np.empty((grid, n2, n2))
        self.p = np.empty((grid, n2))
        self.built = np.zeros(grid, dtype=np.bool_)


@dataclass
class TransitionStats:
    """Cost counters of a :class:`TransitionFlow` (accumulated over its runs)."""

    tables: int = 0
    table_entries: int = 0
    table_steps: int = 0
    table_seconds: float = 0.0
    grid_steps: int = 0
    fallback_intervals: int = 0
    fallback_steps: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)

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
    _tables: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        if getattr(self.model, "condensation", None) is not None:
            raise ValueError("method: 'transition' needs a model without condensed coordinates "
                             "(condense_above_hz unset)")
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

    # -- tables -------------------------------------------------------------------
    def table(self, mode) -> TransitionTable:
        """The table of contact state ``mode`` (entries built on demand by :meth:`fill`)."""
        key = tuple(int(m) for m in mode)
        tab = self._tables.get(key)
        if tab is None:
            if len(self._tables) >= self.max_tables:
                self._tables.pop(next(iter(self._tables)))
            tab = TransitionTable(key, self.grid, 2 * self.model.n)
            self._tables[key] = tab
            self.stats.tables += 1
        return tab

    def fill(self, tab: TransitionTable, j: int) -> None:
        """Compute entry j of a table: V' = J V, V = I and y' = f(y), y = 0 over sub-interval j."""
        G = self.grid
        n2 = tab.p.shape[1]
        wall = time.perf_counter()
        cnt = self._cnt
        steps0 = int(cnt[rk.C_NSTEP])
        V = np.eye(n2)
        mode = np.array(tab.mode, dtype=np.int64)
        ctrl = self._ctrl
        if self._h_table > 0.0:
            ctrl = ctrl._replace(h0=self._h_table)
        _, y_end, status, _ = integrate_gear(
            self.args, j / G, (j + 1) / G, np.zeros(n2), mode, V, ctrl, _NO_T, self._no_y,
            self._no_mode, _NO_INT, _NO_BOOL, _NO_T, _NO_INT, _NO_INT, cnt)
        if status < 0:
            raise RuntimeError(f"transition table of contact state {tab.mode}: sub-interval {j} "
                               f"failed with kernel status {status}")
        tab.Phi[j] = V
        tab.p[j] = y_end
        tab.built[j] = True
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

        ``rtol, atol`` are the integrator's near contact changes. ``counters``
        accumulates the integrator's counters (its steps, evaluations and events);
        the grid's steps are in :attr:`stats`.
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
        pos = tau_out * G
        y_bound = divergence_bound(model)
        i_out = int(np.searchsorted(tau_out, tau0 - 1e-12, side="left"))   # earlier ones: NaN
        status = rk.STATUS_OK
        tau = float(tau0)
        j = math.ceil(tau0 * G - 1e-9)
        j_end = math.floor(tau1 * G + 1e-9)
        steps0 = int(cnt[rk.C_NSTEP])

        nev = 2 * model.n_mesh
        ev_dir = np.zeros(nev, dtype=np.int64)
        ev_term = np.zeros(nev, dtype=np.bool_)
        every_terminal = np.ones(nev, dtype=np.bool_)
        ev_t = np.empty(max(max_events, 1))
        ev_i = np.empty(max(max_events, 1), dtype=np.int64)
        ev_s = np.empty(max(max_events, 1), dtype=np.int64)
        ctrl = step_control("dop853", rtol, atol, n2, y_bound=y_bound)
        no_v = np.empty((n2, 0))
        n_logged = 0
        h_last = 0.0

        def integrate(t_a, t_b, last=False):
            """DOP853 with located events over [t_a, t_b]: the samples from i_out up to t_b
            (excluded unless it ends the run: the walk takes those on grid points)."""
            nonlocal y, i_out, status, tau, n_logged, ctrl, h_last   # mode: changed in place
            k0 = i_out
            k1 = (np.searchsorted(tau_out, t_b + 1e-12, side="right") if last
                  else np.searchsorted(tau_out, t_b - 1e-9 / G, side="left"))
            k1 = max(k1, k0)
            left = max_steps - (int(cnt[rk.C_NSTEP]) - steps0)
            if left < ctrl.max_steps:
                ctrl = ctrl._replace(max_steps=np.int64(max(left, 0)))
            # start at the last sub-interval's mean step, not from the automatic guess
            # (1 % of the state's time scale, then a factor 6 per step at most)
            run_ctrl = ctrl._replace(h0=h_last) if h_last > 0.0 else ctrl
            steps_before = int(cnt[rk.C_NSTEP])
            t_s = tau_out[k0:k1]
            ys = np.empty((t_s.shape[0], n2))
            ms = np.empty((t_s.shape[0], model.n_mesh), dtype=np.int64)
            # the event log: what is left of max_events (0: nothing logged, no overflow);
            # a full log stops at the next event, as gear_flow's does (every event terminal)
            full = 0 < max_events <= n_logged
            a, b = (0, 1) if full else (n_logged, max_events)
            t_end, y_end, st, n_log = integrate_gear(
                args, float(t_a), float(t_b), y, mode, no_v, run_ctrl, t_s, ys, ms, ev_dir,
                every_terminal if full else ev_term, ev_t[a:b], ev_i[a:b], ev_s[a:b], cnt)
            if full and st == rk.STATUS_TERMINAL_EVENT:
                st, n_log = rk.STATUS_EVENT_OVERFLOW, 0
            self.stats.fallback_intervals += 1
            h_last = (t_end - t_a) / max(int(cnt[rk.C_NSTEP]) - steps_before, 1)
            if k1 > k0:
                y_out[k0:k1] = ys
                mode_out[k0:k1] = ms
                i_out = k1
            n_logged += n_log
            y, status, tau = y_end, st, t_end
            return st >= 0

        if j > j_end:       # the whole span inside one sub-interval
            integrate(tau, float(tau1), last=True)
        else:
            ok = True
            if j / G > tau + 1e-12:
                ok = integrate(tau, j / G)
            while ok and j < j_end:
                tab = self.table(mode)
                j, i_out, reason, steps = walk_grid(tab.Phi, tab.p, tab.built, args, mode, y, j,
                                                    j_end, G, pos, i_out, y_out, mode_out,
                                                    y_bound)
                self.stats.grid_steps += steps
                tau = j / G
                if reason == WALK_DONE:
                    break
                if reason == WALK_NO_TABLE:
                    self.fill(tab, j % G)
                    continue
                if reason == WALK_DIVERGED:
                    status = rk.STATUS_DIVERGED
                    ok = False
                    break
                ok = integrate(j / G, (j + 1) / G)
                j += 1
            if ok and j == j_end:
                # samples at the last grid point
                while i_out < tau_out.shape[0] and pos[i_out] <= j_end + 1e-9:
                    y_out[i_out] = y
                    mode_out[i_out] = mode
                    i_out += 1
                if tau1 > j_end / G + 1e-12:
                    integrate(j_end / G, float(tau1), last=True)
                else:
                    tau = float(tau1)
        self.stats.fallback_steps += int(cnt[rk.C_NSTEP]) - steps0
        return FlowResult(tau, y, mode, None, y_out, mode_out, ev_t[:n_logged].copy(),
                          ev_i[:n_logged].copy(), ev_s[:n_logged].copy(), status, cnt)


def table_rtol_for(rtol: float) -> float:
    """Tolerance of the tables for a run at ``rtol``: a hundredth of it, within [1e-13, 1e-10]."""
    return min(max(1e-2 * float(rtol), 1e-13), 1e-10)


def simulation_flow(model, mesh_frequency_hz: float, args, rtol: float,
                    samples_per_period: int) -> TransitionFlow:
    """The flow of one :func:`gearbif.integrate.simulate.simulate` run: samples on its grid."""
    from ..model.case import CaseError

    if getattr(model, "condensation", None) is not None:
        raise CaseError("options.method: 'transition' needs a model without condensed "
                        "coordinates (leave condense_above_hz unset)")
    return TransitionFlow(model, args, grid_points(mesh_frequency_hz, samples_per_period),
                          table_rtol=table_rtol_for(rtol))
