"""Poincaré sections: period detection, point counting, correlation dimension.

All functions take Poincaré points as an ``(n_samples, d)`` array — typically
the stroboscopic samples :math:`x_i = x(t_0 + iT)` of a forced system, one per
forcing period :math:`T`, after the transient — and are gear-agnostic.
Distances are Euclidean in the coordinates given, so the caller should use
comparably scaled coordinates (e.g. displacements and velocities times
:math:`T`, or the kernel's mesh-cycle units).

Attractor size
--------------
Tolerances are relative to the RMS spread of the points about their centroid
:math:`\\bar x`,

.. math:: s = \\Big(\\frac1n\\sum_i \\lVert x_i - \\bar x\\rVert^2\\Big)^{1/2},

with an absolute floor: a period-1 orbit has :math:`s \\approx 0` (only noise
and the decaying transient), so "repeats within a fraction of the spread" is
meaningless there, and the floor decides.

Correlation dimension (Grassberger–Procaccia)
---------------------------------------------
The correlation sum

.. math:: C(r) = \\frac{2}{n(n-1)}\\,\\#\\{i<j : \\lVert x_i-x_j\\rVert < r\\}

scales as :math:`C(r) \\propto r^{D_2}` for radii between the sampling scale
(where too few pairs remain) and the attractor size (where :math:`C`
saturates).  :math:`D_2` is the least-squares slope of
:math:`\\log C` against :math:`\\log r` on logarithmically spaced radii whose
correlation sums span a *mid range* :math:`C \\in [C_{lo}, C_{hi}]`, by default
:math:`C_{hi} = 0.1` and :math:`C_{lo} = \\max(10^{-3}, 20/n)` (at least ~20
neighbours per point, so that the very regular spacing of points on an
invariant circle does not bias the slope).  Periodic points give
:math:`D_2 = 0`, an invariant circle :math:`D_2 \\approx 1`, the Hénon
attractor :math:`D_2 \\approx 1.2`, and a chaotic section of a
higher-dimensional system usually a non-integer value above 1.

Closed-curve heuristic
----------------------
Points of a quasiperiodic orbit on an invariant circle (a 2-torus cut by the
stroboscopic section) (a) do not repeat, (b) have :math:`D_2 \\approx 1`,
(c) are locally one-dimensional: the ``k`` nearest neighbours of each point
lie on a line, so the ratio :math:`\\sigma_2/\\sigma_1` of the first two
singular values of the centred neighbourhood is small, and (d) close up: the
minimum spanning tree of points on a closed curve is the loop cut at one of
its largest gaps, so the two ends of the tree's longest path are about one
tree edge apart, while for an arc they are the arc's far-apart ends.
:func:`is_closed_curve` checks all four; it is geometric only and cannot tell
an invariant circle from a closed one-dimensional chaotic set, which the 0-1
test or the Lyapunov exponent does (see :mod:`gearbif.analysis.classify`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree, shortest_path
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist, squareform

from gearbif.model.case import CaseError

__all__ = [
    "StroboscopicPeriod",
    "CorrelationDimension",
    "ClosedCurveTest",
    "EventSection",
    "attractor_spread",
    "stroboscopic_period",
    "count_distinct_points",
    "correlation_dimension",
    "is_closed_curve",
    "event_section",
]


from .spectrum import _fields_dict  # noqa: E402  (one JSON-safe field copier)


def _as_points(samples, name: str = "samples", min_points: int = 2) -> np.ndarray:
    x = np.asarray(samples, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2:
        raise CaseError(f"{name}: must be an (n_samples, d) array, got shape {x.shape}")
    if x.shape[0] < min_points:
        raise CaseError(f"{name}: needs at least {min_points} points, got {x.shape[0]}")
    if not np.all(np.isfinite(x)):
        raise CaseError(f"{name}: contains non-finite values")
    return x


def attractor_spread(samples) -> float:
    """RMS distance :math:`s` of the points from their centroid."""
    x = _as_points(samples, min_points=1)
    return float(np.sqrt(np.mean(np.sum((x - x.mean(axis=0)) ** 2, axis=1))))



@dataclass(frozen=True, eq=False)
class StroboscopicPeriod:
    """Result of :func:`stroboscopic_period`.

    Attributes
    ----------
    period : int or None
        Smallest :math:`k` with :math:`r_k \\le` ``tolerance``, None if none.
    residual : float
        :math:`r_k` at the detected period, or :math:`\\min_k r_k` if none.
    residuals : ndarray
        :math:`r_k = \\max_i \\lVert x_{i+k}-x_i\\rVert` for ``k = 1..len``.
    tolerance : float
        :math:`\\max(\\mathrm{rtol}\\,s, \\mathrm{atol})`.
    spread : float
        RMS spread :math:`s`.
    """

    period: int | None
    residual: float
    residuals: np.ndarray
    tolerance: float
    spread: float

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        return _fields_dict(self)


def stroboscopic_period(samples, rtol: float = 1e-3, k_max: int = 16, atol: float | None = None) -> StroboscopicPeriod:
    """Smallest k such that the stroboscopic samples repeat every k periods.

    With :math:`r_k = \\max_{0 \\le i < n-k} \\lVert x_{i+k} - x_i\\rVert`
    the period is the smallest :math:`k \\le k_{max}` with

    .. math:: r_k \\le \\tau = \\max(\\mathrm{rtol}\\cdot s,\\ \\mathrm{atol}),

    :math:`s` the RMS spread of the samples (module docstring).  Only
    :math:`k` with at least :math:`k+1` pairs (:math:`n \\ge 2k+1`) are tested.

    Parameters
    ----------
    samples : array_like, shape (n,) or (n, d)
        Stroboscopic samples after the transient.
    rtol : float, optional
        Tolerance relative to the spread; default 1e-3.
    k_max : int, optional
        Largest period tested; default 16.
    atol : float, optional
        Absolute floor of the tolerance; default ``1e-6`` times the RMS norm
        :math:`(\\frac1n\\sum_i\\lVert x_i\\rVert^2)^{1/2}` of the samples (their
        size about the origin, e.g. the vibration amplitude about the static
        equilibrium), which decides period 1 where :math:`s \\approx 0`.

    Returns
    -------
    StroboscopicPeriod
    """
    x = _as_points(samples, min_points=3)
    for name, value in (("rtol", rtol), ("atol", 0.0 if atol is None else atol)):
        if not np.isfinite(value) or value < 0.0:
            raise CaseError(f"{name}: must be a non-negative finite number, got {value}")
    if int(k_max) < 1:
        raise CaseError(f"k_max: must be a positive integer, got {k_max}")
    spread = attractor_spread(x)
    floor = 1e-6 * float(np.sqrt(np.mean(np.sum(x * x, axis=1)))) if atol is None else float(atol)
    tol = max(rtol * spread, floor)
    k_top = min(int(k_max), (x.shape[0] - 1) // 2)
    residuals = np.array([np.max(np.linalg.norm(x[k:] - x[:-k], axis=1)) for k in range(1, k_top + 1)])
    hits = np.nonzero(residuals <= tol)[0]
    k = int(hits[0]) + 1 if hits.size else None
    best = float(residuals[k - 1]) if k else float(residuals.min())
    return StroboscopicPeriod(k, best, residuals, float(tol), spread)


def transient_drift(samples) -> float:
    """Drift between the first and second half of the samples.

    .. math:: \\delta = \\frac{\\max(\\lVert\\bar x^{(1)}-\\bar x^{(2)}\\rVert,
              |s^{(1)} - s^{(2)}|)}{s}

    with :math:`\\bar x^{(h)}, s^{(h)}` the mean and RMS spread of half
    :math:`h` and :math:`s` the spread of all samples (0 if :math:`s = 0`).
    A settled stationary response gives :math:`\\delta \\to 0` as the record
    grows; a decaying transient gives :math:`\\delta` of order 1.
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[0] < 4:
        raise CaseError(f"samples: needs at least 4 samples for the drift, got {x.shape[0]}")
    s = attractor_spread(x)
    if s <= 0.0:
        return 0.0
    h = x.shape[0] // 2
    a, b = x[:h], x[x.shape[0] - h:]
    dmean = float(np.linalg.norm(a.mean(axis=0) - b.mean(axis=0)))
    dspread = abs(attractor_spread(a) - attractor_spread(b))
    return float(max(dmean, dspread) / s)


def _cluster_labels(x: np.ndarray, tol: float) -> tuple[int, np.ndarray]:
    n = x.shape[0]
    pairs = cKDTree(x).query_pairs(r=tol, output_type="ndarray")
    if pairs.size == 0:
        return n, np.arange(n)
    graph = coo_matrix((np.ones(pairs.shape[0]), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    return int(count), labels


def count_distinct_points(samples, tol: float) -> int:
    """Number of clusters of points linked by distances :math:`\\le` ``tol``.

    Single linkage: the connected components of the graph with an edge for
    every pair within the absolute distance ``tol`` > 0 (pairs from a k-d
    tree).  A converged period-k orbit gives k; quasiperiodic or chaotic
    points give a number that grows with the sample size.
    """
    x = _as_points(samples, min_points=1)
    if not np.isfinite(tol) or tol <= 0.0:
        raise CaseError(f"tol: must be a positive finite number, got {tol}")
    return _cluster_labels(x, float(tol))[0]



@dataclass(frozen=True, eq=False)
class CorrelationDimension:
    """Grassberger–Procaccia correlation dimension estimate.

    Attributes
    ----------
    dimension : float
        Fitted slope :math:`D_2` (0 for repeating points).
    stderr : float
        Standard error of the slope from the least-squares fit.
    radii : ndarray
        Radii of the fit.
    correlation_sums : ndarray
        :math:`C(r)` at ``radii``.
    c_range : tuple of float
        :math:`(C_{lo}, C_{hi})` used.
    n_points : int
        Number of points used (after evenly spaced subsampling to ``max_points``).
    status : str
        ``"ok"``, ``"repeating_points"`` (the mid range of C collapses to
        zero distance) or ``"few_points"`` (fit range narrowed, n < 200).
    """

    dimension: float
    stderr: float
    radii: np.ndarray
    correlation_sums: np.ndarray
    c_range: tuple
    n_points: int
    status: str = "ok"

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        return _fields_dict(self)


def correlation_dimension(points, c_range=None, n_radii: int = 16, max_points: int = 2500) -> CorrelationDimension:
    """Correlation dimension :math:`D_2` by a Grassberger–Procaccia fit.

    The radii are :math:`n_r` log-spaced values between the distances at
    which the empirical pair-distance distribution reaches :math:`C_{lo}` and
    :math:`C_{hi}`; :math:`C(r)` is read off the sorted pair distances and
    :math:`D_2` is the least-squares slope of :math:`\\log C(r)` vs
    :math:`\\log r` (module docstring for the default range).

    Parameters
    ----------
    points : array_like, shape (n,) or (n, d)
        Poincaré points (n >= 20).
    c_range : (float, float), optional
        :math:`(C_{lo}, C_{hi})`, 0 < low < high <= 1.
    n_radii : int, optional
        Number of radii in the fit; default 16.
    max_points : int, optional
        If n is larger, ``max_points`` evenly spaced points of the sequence are
        used (the cost is :math:`O(n^2)` in time and memory); default 2500.

    Returns
    -------
    CorrelationDimension
    """
    x = _as_points(points, name="points", min_points=20)
    if int(n_radii) < 3:
        raise CaseError(f"n_radii: must be an integer >= 3, got {n_radii}")
    if int(max_points) < 20:
        raise CaseError(f"max_points: must be an integer >= 20, got {max_points}")
    if x.shape[0] > int(max_points):
        x = x[np.linspace(0, x.shape[0] - 1, int(max_points)).round().astype(int)]
    n = x.shape[0]
    status = "ok"
    if c_range is None:
        c_lo, c_hi = max(1e-3, 20.0 / n), 0.1
        if c_lo > c_hi / 3.0:
            c_lo, status = c_hi / 3.0, "few_points"
    else:
        c_lo, c_hi = float(c_range[0]), float(c_range[1])
        if not 0.0 < c_lo < c_hi <= 1.0:
            raise CaseError(f"c_range: must satisfy 0 < low < high <= 1, got {c_range}")
    d = np.sort(pdist(x))
    n_pairs = d.size
    r_lo = d[min(n_pairs - 1, int(np.ceil(c_lo * n_pairs)))]
    r_hi = d[min(n_pairs - 1, int(np.ceil(c_hi * n_pairs)))]
    scale = d[-1] if d[-1] > 0 else 1.0
    if r_lo <= 1e-12 * scale or r_hi <= r_lo * (1.0 + 1e-9):
        return CorrelationDimension(0.0, 0.0, np.array([]), np.array([]), (c_lo, c_hi), n, "repeating_points")
    radii = np.geomspace(r_lo, r_hi, int(n_radii))
    sums = np.searchsorted(d, radii, side="left") / n_pairs
    keep = sums > 0
    lr, lc = np.log(radii[keep]), np.log(sums[keep])
    coef, cov = np.polyfit(lr, lc, 1, cov=True) if lr.size > 3 else (np.polyfit(lr, lc, 1), np.zeros((2, 2)))
    return CorrelationDimension(float(coef[0]), float(np.sqrt(max(cov[0, 0], 0.0))), radii, sums,
                                (float(c_lo), float(c_hi)), n, status)



@dataclass(frozen=True)
class ClosedCurveTest:
    """Result of :func:`is_closed_curve`.

    Attributes
    ----------
    is_curve : bool
        All criteria met.
    dimension : float
        Correlation dimension :math:`D_2`.
    distinct_fraction : float
        ``count_distinct_points(tol = distinct_rtol * s) / n``.
    local_linearity : float
        Median over points of :math:`\\sigma_2/\\sigma_1` of the centred
        ``k``-neighbourhood (0 for points on a line).
    end_gap_ratio : float
        Distance between the ends of the longest path of the minimum spanning
        tree divided by the longest tree edge (~1 closed curve, >> 1 arc;
        ``inf`` if the neighbour graph is disconnected).
    reasons : tuple of str
        The criteria that failed (empty if ``is_curve``).
    """

    is_curve: bool
    dimension: float
    distinct_fraction: float
    local_linearity: float
    end_gap_ratio: float
    reasons: tuple

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        return _fields_dict(self)


def _local_linearity(x: np.ndarray, k: int) -> float:
    """Median over points of :math:`\\sigma_2/\\sigma_1` of the centred k-neighbourhoods."""
    n, dim = x.shape
    if dim == 1:
        return 0.0
    _, idx = cKDTree(x).query(x, min(k, n - 1) + 1)
    nb = x[idx]
    centred = nb - nb.mean(axis=1, keepdims=True)
    sv = np.linalg.svd(centred, compute_uv=False)
    return float(np.median(sv[:, 1] / np.maximum(sv[:, 0], 1e-300)))


def _spanning_tree_end_gap(x: np.ndarray, k: int) -> float:
    """Gap between the ends of the longest path of the minimum spanning tree.

    Returned relative to the longest tree edge.  For points on a closed curve
    the tree is the loop minus one of its largest gaps, so its longest path
    runs round the loop and its ends are about one gap apart (ratio ~1); for
    an arc the ends are the arc's ends, far apart (ratio >> 1).
    """
    n = x.shape[0]
    graph, kk = None, max(k, 2)
    while graph is None and kk < n:
        # Symmetrised k-nearest-neighbour graph, widened until it is connected.
        dist, idx = cKDTree(x).query(x, kk + 1)
        rows = np.repeat(np.arange(n), kk)
        g = coo_matrix((dist[:, 1:].ravel() + 1e-300, (rows, idx[:, 1:].ravel())), shape=(n, n)).tocsr()
        g = g.maximum(g.T)
        graph = g if connected_components(g, directed=False)[0] == 1 else None
        kk *= 4
    tree = minimum_spanning_tree(squareform(pdist(x)) if graph is None else graph)
    tree = tree.maximum(tree.T)
    a = int(np.argmax(shortest_path(tree, directed=False, indices=0)))  # double sweep: tree diameter
    b = int(np.argmax(shortest_path(tree, directed=False, indices=a)))
    longest_edge = float(tree.data.max()) if tree.nnz else 0.0
    return float(np.linalg.norm(x[a] - x[b]) / longest_edge) if longest_edge > 0.0 else float("inf")


def is_closed_curve(samples, dim_tol: float = 0.15, linearity_max: float = 0.1,
                    distinct_rtol: float = 1e-3, min_distinct_fraction: float = 0.5,
                    neighbours: int = 8, end_gap_max: float = 3.0) -> ClosedCurveTest:
    """Heuristic test that Poincaré points fill a closed invariant curve.

    Criteria (module docstring) on ``samples`` (n >= 50 points, a few hundred
    or more recommended): (a) at least ``min_distinct_fraction`` of the points
    are distinct at linking distance ``distinct_rtol * s``; (b)
    :math:`|D_2 - 1| \\le` ``dim_tol``; (c) the median local
    :math:`\\sigma_2/\\sigma_1` over ``neighbours``-point neighbourhoods is
    at most ``linearity_max``; (d) the spanning-tree end gap is at most
    ``end_gap_max`` longest tree edges (the curve closes).  Returns a
    :class:`ClosedCurveTest`.
    """
    x = _as_points(samples, min_points=50)
    n = x.shape[0]
    spread = attractor_spread(x)
    reasons = []
    if spread <= 0.0:
        return ClosedCurveTest(False, 0.0, 1.0 / n, 0.0, float("inf"), ("all points identical",))
    n_distinct = count_distinct_points(x, distinct_rtol * spread)
    frac = n_distinct / n
    if frac < min_distinct_fraction:
        reasons.append(f"points repeat: {n_distinct} distinct of {n}")
    dim = correlation_dimension(x).dimension
    if abs(dim - 1.0) > dim_tol:
        reasons.append(f"correlation dimension {dim:.3f} not within {dim_tol} of 1")
    # Local geometry on the distinct points only (duplicates would fake lines).
    _, first = np.unique(_cluster_labels(x, distinct_rtol * spread)[1], return_index=True)
    xd = x[np.sort(first)]
    if xd.shape[0] > neighbours + 1:
        lin = _local_linearity(xd, int(neighbours))
        gap = _spanning_tree_end_gap(xd, int(neighbours))
    else:
        lin, gap = 0.0, float("inf")
    if lin > linearity_max:
        reasons.append(f"not locally one-dimensional: median sigma2/sigma1 {lin:.3f} > {linearity_max}")
    if not gap <= end_gap_max:
        reasons.append(f"does not close: spanning-tree end gap {gap:.3g} longest edges > {end_gap_max}")
    return ClosedCurveTest(not reasons, float(dim), float(frac), float(lin), float(gap), tuple(reasons))



@dataclass(frozen=True, eq=False)
class EventSection:
    """Event-based Poincaré section extracted from a sampled trajectory.

    Attributes
    ----------
    times : ndarray, shape (m,)
        Crossing times :math:`t^*` with :math:`y_{index}(t^*) = ` level.
    states : ndarray, shape (m, d)
        Interpolated states at the crossings.
    intervals : ndarray of int, shape (m,)
        Sample interval ``i`` (``t[i] <= t* <= t[i+1]``) of each crossing.
    index, level, direction, method
        The section definition (``method`` as used: ``"linear"`` for < 4 samples).
    """

    times: np.ndarray
    states: np.ndarray
    intervals: np.ndarray
    index: int
    level: float
    direction: int
    method: str

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        return _fields_dict(self)


def event_section(t, y, index: int, level: float = 0.0, direction: int = 1, method: str = "cubic") -> EventSection:
    """Crossings of :math:`y_{index}(t)` through ``level`` from a sampled path.

    With :math:`g_i = y_{i,\\,index} - \\text{level}`, an upward crossing lies in
    :math:`[t_i, t_{i+1}]` if :math:`g_i < 0 \\le g_{i+1}`, a downward one if
    :math:`g_i > 0 \\ge g_{i+1}`.  ``method="linear"`` takes

    .. math:: t^* = t_i + \\frac{-g_i}{g_{i+1}-g_i}(t_{i+1}-t_i)

    and interpolates the state linearly (error :math:`O(h^2)`);
    ``method="cubic"`` interpolates every component with a not-a-knot cubic
    spline through all samples and solves :math:`g(t^*) = 0` on the bracket
    with Brent's method (error :math:`O(h^4)` for smooth trajectories).

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing times.
    y : array_like, shape (N, d)
        States at ``t`` (one row per time).
    index : int
        Component defining the section.
    level : float, optional
        Section level; default 0.
    direction : {1, -1, 0}, optional
        1: upward crossings, -1: downward, 0: both; default 1.
    method : {"cubic", "linear"}, optional

    Returns
    -------
    EventSection
    """
    tt = np.asarray(t, dtype=float)
    yy = np.asarray(y, dtype=float)
    yy = yy[:, None] if yy.ndim == 1 else yy
    if tt.ndim != 1 or tt.size < 2 or yy.shape[0] != tt.size:
        raise CaseError(f"y: must have one row per time ({tt.size}), got shape {yy.shape}")
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(yy))):
        raise CaseError("y: t and y must be finite")
    if np.any(np.diff(tt) <= 0.0):
        raise CaseError("t: must be strictly increasing")
    if not -yy.shape[1] <= int(index) < yy.shape[1]:
        raise CaseError(f"index: must be in [0, {yy.shape[1] - 1}], got {index}")
    if direction not in (1, -1, 0):
        raise CaseError(f"direction: must be 1, -1 or 0, got {direction}")
    if method not in ("cubic", "linear"):
        raise CaseError(f"method: must be 'cubic' or 'linear', got {method!r}")
    idx = int(index) % yy.shape[1]
    g = yy[:, idx] - float(level)
    up = (g[:-1] < 0.0) & (g[1:] >= 0.0)
    down = (g[:-1] > 0.0) & (g[1:] <= 0.0)
    mask = up if direction == 1 else down if direction == -1 else (up | down)
    intervals = np.nonzero(mask)[0]
    if method == "linear" or tt.size < 4:
        frac = -g[intervals] / (g[intervals + 1] - g[intervals])
        times = tt[intervals] + frac * (tt[intervals + 1] - tt[intervals])
        states = yy[intervals] + frac[:, None] * (yy[intervals + 1] - yy[intervals])
        used = "linear"
    else:  # cubic
        spline = CubicSpline(tt, yy, axis=0)
        g_spline = CubicSpline(tt, g)  # the same not-a-knot spline as column idx, minus level
        times = np.empty(intervals.size)
        for m, i in enumerate(intervals):
            if g[i + 1] == 0.0:
                times[m] = tt[i + 1]
                continue
            times[m] = brentq(lambda s: float(g_spline(s)), tt[i], tt[i + 1],
                              xtol=1e-14 * max(1.0, abs(tt[i + 1])), rtol=4 * np.finfo(float).eps)
        states = np.asarray(spline(times)).reshape(times.size, yy.shape[1])
        used = "cubic"
    states[:, idx] = float(level)
    return EventSection(times, states, intervals, idx, float(level), int(direction), used)
