"""Grazing margins of gear periodic orbits (the continuation's grazing test functions).

Per mesh m, the minima over the orbit of the event functions
:math:`h_{2m} = D_m - b_m` (distance to contact loss) and :math:`h_{2m+1} = D_m + b_m`
(distance to back-side contact), with :math:`D_m = \\Delta_m - e_m(\\tau)`. A sign
change of a minimum along a branch is a grazing bifurcation.

Algorithm
---------
The event functions are sampled ``samples_per_period`` times per mesh period
(spacing :math:`\\delta`) on the integrator's dense output. Around the
``candidates`` lowest local minima of each, at samples :math:`\\tau_i`, the bracket
:math:`[\\tau_i - \\delta, \\tau_i + \\delta]` is resampled with ``refine_points``
intervals, and the minimum is the vertex of the parabola through the three finest
samples around it. D is smooth near a minimum (z is C^1 in time whatever the
contact state, and smooth inside one state), so with fine spacing
:math:`\\delta_f` the vertex value errs by :math:`O(h'''^2 \\delta_f^4 / h'')`: about
1e-12 b for the defaults on the paper cases, below the integration error.

The fine samples come from a second integration of the orbit, unless they are
known in advance: a bracket depends only on the index i of its sample, so the
brackets resampled for a nearby orbit (:attr:`GrazingMargins.refined`, passed
back as ``refine_hint``) are sampled in the first integration, with the coarse
samples, and the second integration covers only the brackets not among them
(none when the minima stay at the same samples, e.g. between the probes that
locate a grazing or between close branch points). The integrator's steps do not
depend on where output is requested, so the margins are the same with or
without the hint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..integrate.partial import stopped_at
from ..integrate.result import RunStatus
from ..integrate.simulate import as_model
from ..kernels import gear as gk
from ..model.case import CaseError
from .gear_orbits import (OrbitSamples, _flow, _grid, _orbit_args, _samples, _step_limit,
                          _tolerances)
from .shooting import PeriodicOrbit

__all__ = ["GrazingMargins", "SampleGrid", "grazing_margins", "orbit_samples_and_margins",
           "sample_grid", "sampled_orbit"]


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
    refined : tuple of int
        Indices of the coarse samples whose brackets were resampled (the
        ``refine_hint`` for a nearby orbit; module docstring).
    second_pass : bool
        Whether a second integration was needed for the brackets.
    Linear meshes (b = 0) have NaN margins.
    """

    mesh_names: tuple
    half_backlash: np.ndarray
    loss: np.ndarray
    back: np.ndarray
    loss_tau: np.ndarray
    back_tau: np.ndarray
    status: str
    refined: tuple = ()
    second_pass: bool = True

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
    gk.kernels_for(args).event_values(np.ascontiguousarray(taus, dtype=float),
                                      np.ascontiguousarray(ys),
                                      np.ascontiguousarray(modes, dtype=np.int64), args, out)
    return out


def _local_minima(H: np.ndarray, count: int) -> list:
    """Per column of H, the indices of its lowest ``count`` local minima (periodic rows)."""
    is_min = (H <= np.roll(H, 1, axis=0)) & (H <= np.roll(H, -1, axis=0))
    out = []
    for j in range(H.shape[1]):
        h = H[:, j]
        idx = np.flatnonzero(is_min[:, j])
        if idx.size == 0:
            idx = np.array([int(np.argmin(h))])
        out.append(idx[np.argsort(h[idx])][:count])
    return out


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


def _bracket(tau_i: float, dt: float, refine_points: int) -> np.ndarray:
    """The fine samples of the bracket around the coarse sample at ``tau_i``."""
    return tau_i - dt + 2 * dt * np.arange(refine_points + 1) / refine_points


@dataclass(frozen=True)
class SampleGrid:
    """Where one integration of a gear orbit is sampled for its samples and margins.

    Attributes
    ----------
    tau : ndarray
        Sorted sample times in [0, k) of the integration (mesh cycles).
    samples : ndarray of int
        Indices into ``tau`` of the orbit samples (``samples_per_period`` per
        period; empty for the margins alone).
    coarse : ndarray of int
        Indices of the margins' coarse samples.
    brackets : dict
        {coarse index i: indices of the samples of its bracket} for the hinted i.
    period_k, samples_per_period, margin_samples_per_period, refine_points : int
    """

    tau: np.ndarray
    samples: np.ndarray
    coarse: np.ndarray
    brackets: dict
    period_k: int
    samples_per_period: int
    margin_samples_per_period: int
    refine_points: int

    def at(self, index: np.ndarray, fr) -> tuple:
        """(tau, y, mode) at ``index`` of a flow ``fr`` sampled on this grid."""
        return self.tau[index], fr.y_out[index], fr.mode_out[index]


def sample_grid(period_k: int, samples_per_period: int = 0, margin_samples_per_period: int = 200,
                refine_hint=(), refine_points: int = 48) -> SampleGrid:
    """The :class:`SampleGrid` of an orbit over ``period_k`` mesh periods: the orbit samples
    (none for ``samples_per_period=0``), the margins' coarse samples and the brackets of
    the coarse indices ``refine_hint`` (module docstring)."""
    for name, v in (("samples_per_period", samples_per_period),
                    ("margin_samples_per_period", margin_samples_per_period),
                    ("refine_points", refine_points)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 0 \
                or (v == 0 and name != "samples_per_period"):
            raise CaseError(f"{name}: must be a positive integer, got {v!r}")
    k = int(period_k)
    coarse = _grid(k, margin_samples_per_period)
    hint = tuple(sorted({int(i) for i in refine_hint}))
    if any(not 0 <= i < coarse.size for i in hint):
        raise CaseError(f"refine_hint: sample indices must be in [0, {coarse.size}), got {hint}")
    dt = 1.0 / margin_samples_per_period
    groups = [_grid(k, samples_per_period) if samples_per_period else np.empty(0), coarse]
    groups += [_bracket(coarse[i], dt, refine_points) for i in hint]
    taus = np.mod(np.concatenate(groups), k)
    order = np.argsort(taus, kind="stable")
    where = np.empty(order.size, dtype=np.int64)
    where[order] = np.arange(order.size)
    cuts = np.cumsum([0] + [g.size for g in groups])
    index = [where[a:b] for a, b in zip(cuts[:-1], cuts[1:])]
    return SampleGrid(taus[order], index[0], index[1], dict(zip(hint, index[2:])), k,
                      int(samples_per_period), int(margin_samples_per_period), int(refine_points))


def sampled_orbit(model, orbit: PeriodicOrbit, grid: SampleGrid, fr, *, candidates: int = 3,
                  max_steps: int = 100_000_000,
                  counters=None) -> tuple[OrbitSamples | None, GrazingMargins]:
    """The orbit samples (None if the grid has none) and the grazing margins of an orbit
    from ``fr``, its integration from ``orbit.x0`` over its period sampled at
    ``grid.tau`` at the orbit's tolerances; the brackets not in the grid are sampled by a
    second integration (``max_steps``, ``counters`` as for :func:`grazing_margins`)."""
    model = as_model(model)
    f, T, args = _orbit_args(model, orbit)
    samples = None
    if grid.samples.size:
        _, y, mode = grid.at(grid.samples, fr)
        samples = _samples(model, args, f, grid.period_k, _grid(grid.period_k,
                                                                grid.samples_per_period),
                           y, mode, fr)
    known = {i: grid.at(idx, fr) for i, idx in grid.brackets.items()}
    _, y, mode = grid.at(grid.coarse, fr)
    margins = _margins(model, orbit, args, f, _grid(grid.period_k, grid.margin_samples_per_period),
                       y, mode, fr, grid.margin_samples_per_period, grid.refine_points,
                       candidates, _step_limit(max_steps), known, counters)
    return samples, margins


def _integrate(model, orbit, grid, max_steps, counters):
    """The orbit's integration sampled on ``grid``."""
    f, T, args = _orbit_args(model, orbit)
    rtol, atol = _tolerances(model, orbit)
    return _flow(model, args, np.ascontiguousarray(orbit.x0, dtype=float), grid.period_k,
                 grid.tau, rtol, atol, _step_limit(max_steps), counters)


def grazing_margins(model, orbit: PeriodicOrbit, samples_per_period: int = 200,
                    refine_points: int = 48, candidates: int = 3, *,
                    max_steps: int = 100_000_000, refine_hint=(),
                    counters=None) -> GrazingMargins:
    """Distance of a gear orbit to contact loss and to back contact, per mesh.

    See the module docstring: ``samples_per_period`` coarse samples per mesh
    period, ``refine_points`` intervals in the bracket around each of the
    ``candidates`` lowest local minima of every event function, a parabola vertex
    through the finest three. ``refine_hint``: coarse sample indices whose
    brackets are sampled in the first integration (those of a nearby orbit,
    :attr:`GrazingMargins.refined`); the others need a second integration. Each
    integration takes at most ``max_steps`` steps; ``counters``: a
    :class:`~gearbif.periodic.FlowCounters` their cost is added to.

    Returns
    -------
    GrazingMargins
        With NaN margins and the failure as its ``status`` if an integration
        failed.
    """
    model = as_model(model)
    grid = sample_grid(orbit.period_k, 0, samples_per_period, refine_hint, refine_points)
    fr = _integrate(model, orbit, grid, max_steps, counters)
    return sampled_orbit(model, orbit, grid, fr, candidates=candidates, max_steps=max_steps,
                         counters=counters)[1]


def orbit_samples_and_margins(model, orbit: PeriodicOrbit, samples_per_period: int = 64,
                              margin_samples_per_period: int = 200, *,
                              max_steps: int = 100_000_000, refine_hint=(),
                              counters=None) -> tuple[OrbitSamples, GrazingMargins]:
    """:func:`~gearbif.periodic.orbit_samples` and :func:`grazing_margins` from one integration.

    The samples of both are taken from the dense output of one run (the steps
    do not depend on where output is requested, so every sample equals that of
    the separate runs), with the brackets of ``refine_hint``
    (:func:`grazing_margins`); the margins' refinement of the other brackets is
    the second integration (``counters`` as for :func:`grazing_margins`).
    """
    model = as_model(model)
    if isinstance(samples_per_period, bool) or not isinstance(samples_per_period,
                                                              (int, np.integer)) \
            or samples_per_period < 1:
        raise CaseError(f"samples_per_period: must be a positive integer, got "
                        f"{samples_per_period!r}")
    grid = sample_grid(orbit.period_k, samples_per_period, margin_samples_per_period,
                       refine_hint)
    fr = _integrate(model, orbit, grid, max_steps, counters)
    return sampled_orbit(model, orbit, grid, fr, max_steps=max_steps, counters=counters)


def _margins(model, orbit, args, f, tau, y_out, mode_out, fr, samples_per_period, refine_points,
             candidates, max_steps, known, counters) -> GrazingMargins:
    """Grazing margins from the coarse samples ``y_out`` at ``tau`` of the flow ``fr``;
    ``known``: {coarse index: (tau, y, mode)} of the brackets already sampled."""
    rtol, atol = _tolerances(model, orbit)
    k = orbit.period_k
    nm = model.n_mesh
    y0 = np.ascontiguousarray(orbit.x0, dtype=float)
    b = np.asarray(model.arrays.b, dtype=float)
    nan = np.full(nm, np.nan)

    def failed(status):
        return GrazingMargins(model.mesh_names, b, nan, nan.copy(), nan.copy(), nan.copy(),
                              status)

    if not fr.ok:
        return failed(stopped_at(fr.message, fr.tau_end, f, k))
    H = _event_values(model, args, tau, y_out, mode_out)
    dt = 1.0 / samples_per_period
    events = [j for j in range(2 * nm) if b[j // 2] != 0.0]
    minima = _local_minima(H[:, events], candidates) if events else []
    brackets = [(j, int(i)) for j, idx in zip(events, minima) for i in idx]   # (event, sample)
    used = sorted({i for _, i in brackets})
    missing = [i for i in used if i not in known]
    second = False
    if missing:
        second = True
        grid = sample_grid(k, 0, samples_per_period, missing, refine_points)
        fr2 = _flow(model, args, y0, k, grid.tau, rtol, atol, max_steps, counters)
        if not fr2.ok:
            return failed("refinement: " + stopped_at(fr2.message, fr2.tau_end, f, k))
        known = {**known, **{i: grid.at(idx, fr2) for i, idx in grid.brackets.items()}}
    loss, back = nan.copy(), nan.copy()
    loss_tau, back_tau = nan.copy(), nan.copy()
    if used:
        Hs = _event_values(model, args, np.concatenate([known[i][0] for i in used]),
                           np.concatenate([known[i][1] for i in used]),
                           np.concatenate([known[i][2] for i in used]))
        row = {i: n * (refine_points + 1) for n, i in enumerate(used)}
        best = {}
        for j, i in brackets:
            fb = _bracket(tau[i], dt, refine_points)
            h = Hs[row[i]:row[i] + fb.size, j]
            m = int(np.argmin(h))
            if 0 < m < fb.size - 1:
                tv, hv = _parabola_vertex(fb[m - 1:m + 2], h[m - 1:m + 2])
            else:
                tv, hv = fb[m], h[m]
            if j not in best or hv < best[j][1]:
                best[j] = (float(np.mod(tv, k)), float(hv))
        for j, (tv, hv) in best.items():
            m = j // 2
            if j % 2 == 0:
                loss[m], loss_tau[m] = hv, tv
            else:
                back[m], back_tau[m] = hv, tv
    return GrazingMargins(model.mesh_names, b, loss, back, loss_tau, back_tau, "ok",
                          refined=tuple(used), second_pass=second)
