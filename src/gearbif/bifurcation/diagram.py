"""Bifurcation diagrams by recursive branch switching at period doublings.

:func:`bifurcation_diagram` traces the period-k branch of a gear case over a
mesh-frequency range (:func:`~gearbif.bifurcation.orbit_branch.continue_orbits`)
and hands it to :func:`gearbif.continuation.explore` with a spawn rule:

* at a **period doubling** of a period-k branch the period-2k branch is started
  next to it (:func:`~gearbif.bifurcation.switching.period_doubling_start`:
  the real Floquet eigenvector of the multiplier -1 from the monodromy
  recomputed at the located point, a bordered Newton on the 2k shooting
  residual, symmetric directions for a degenerate pair) and continued away
  from the period doubling (the other direction is the same orbits shifted
  by k periods);
* at **folds** nothing is spawned (a fold is a turning point of the same
  branch); Neimark-Sacker, grazing and branch points are recorded only.

A period-2k branch that returns to a period-k branch ends there
(:class:`~gearbif.bifurcation.orbit_problem.OrbitProblem` collapse watch); the
period doubling it returns to is linked to it in the graph (a
``"reconnection"`` edge) and not switched from again.

The result holds the graph (branches as edges, special points as nodes, see
:mod:`gearbif.continuation.switching`, with physical attributes added:
``mesh_frequency_hz``, ``period``, ``label`` and for grazing ``mesh`` / ``side``),
the branches in physical units with their labels, and a flat table of every
special point. :func:`orbit_diagram` is the same driver for any
:class:`~gearbif.bifurcation.orbit_problem.OrbitProblem` (textbook systems).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from .._version import __version__
from ..continuation import (Branch, ContinuationOptions, continuation, diagram_graph, explore,
                            to_graphml, to_json)
from ..integrate.simulate import as_model
from ..model.case import CaseError
from .orbit_branch import (GearBranch, GearOrbitProblem, GearSpecialPoint,
                           OrbitContinuationOptions, _check_range, continue_orbits, gear_branch)
from .orbit_problem import OrbitProblem, with_period
from .switching import SwitchStart, period_doubling_start, planet_transpositions

__all__ = ["DiagramOptions", "OrbitExploration", "BifurcationDiagram", "orbit_diagram",
           "bifurcation_diagram", "period_doubled_branch"]


@dataclass(frozen=True)
class DiagramOptions:
    """Options of :func:`bifurcation_diagram`.

    Parameters
    ----------
    orbit : OrbitContinuationOptions
        Continuation of every branch (``max_steps`` per branch).
    switch_amplitude : float
        epsilon of the period-2k start point, in static deflections.
    child_max_steps : int, optional
        max_steps of switched branches (default: ``orbit.max_steps``).
    use_symmetry : bool
        Use planet exchanges that commute with the monodromy to choose the
        direction at a degenerate period doubling.
    """

    orbit: OrbitContinuationOptions = field(default_factory=OrbitContinuationOptions)
    switch_amplitude: float = 0.05
    child_max_steps: int | None = None
    use_symmetry: bool = True

    def __post_init__(self):
        if not isinstance(self.orbit, OrbitContinuationOptions):
            raise CaseError("options.orbit: must be OrbitContinuationOptions")
        a = self.switch_amplitude
        if isinstance(a, bool) or not isinstance(a, (int, float)) \
                or not (math.isfinite(a) and a > 0):
            raise CaseError(f"options.switch_amplitude: must be a positive number, got {a!r}")
        c = self.child_max_steps
        if c is not None and (isinstance(c, bool) or not isinstance(c, int) or c < 1):
            raise CaseError(f"options.child_max_steps: must be an integer >= 1, got {c!r}")

    def to_dict(self) -> dict:
        return {"orbit": self.orbit.to_dict(), "switch_amplitude": self.switch_amplitude,
                "child_max_steps": self.child_max_steps, "use_symmetry": self.use_symmetry}


# --------------------------------------------------------------------------- generic driver
@dataclass(frozen=True)
class OrbitExploration:
    """Result of :func:`orbit_diagram` (engine units: scaled state and parameter).

    Attributes
    ----------
    graph : networkx.MultiDiGraph (with ``"reconnection"`` edges and ``period`` on nodes).
    branches : dict id -> Branch (finalized: collapse stops are ``"completed"``).
    problems : dict id -> OrbitProblem the branch was computed on.
    labels, depth : dict id -> label ("period-k"), switching depth.
    links : (parent, special index, child) of every switch.
    reconnections : (child, parent, special index): the child ended at that period doubling.
    switches : dict child id -> SwitchStart.
    failures : messages of failed switches / continuations.
    """

    graph: nx.MultiDiGraph
    branches: dict
    problems: dict
    labels: dict
    depth: dict
    links: tuple
    reconnections: tuple
    switches: dict
    failures: tuple


def _near(collapse, sp, n) -> bool:
    du = float(np.linalg.norm(np.asarray(collapse.u) - np.asarray(sp.u)))
    dp = abs(collapse.p - sp.p)
    return du <= 2.0 * collapse.defect + 0.05 * math.sqrt(n) and dp <= 1e-3 * max(abs(sp.p), 1.0)


def newton_steps(options: ContinuationOptions) -> ContinuationOptions:
    """``options`` with Newton correctors (fresh monodromy at every iterate).

    A period doubling of the symmetric gear is often that of a multiplier
    pair (the planets' symmetry): the period-2k orbits near it form a family,
    and a corrector reusing its Jacobian drifts along the family, off the
    symmetric orbits the switching started on; exact Newton steps stay on them.
    Switched branches are short, so their cost hardly matters.
    """
    return dataclasses.replace(options, jacobian_update="newton", target_newton_iterations=4)


def orbit_diagram(root: OrbitProblem, root_branch: Branch, p_from: float, p_to: float,
                  options: ContinuationOptions, *, max_depth: int = 2,
                  amplitude: float = 0.05, symmetries=(),
                  child_options: ContinuationOptions | None = None) -> OrbitExploration:
    """Switch recursively at the period doublings of ``root_branch`` (computed on ``root``).

    Parameters
    ----------
    root : OrbitProblem of the root branch (period k); children come from
        ``root.spawn_problem(2k)``, so they share its scaling.
    root_branch : engine Branch on ``root``.
    p_from, p_to : physical parameter range of every branch.
    options : engine options of the period-2k continuations (and their correctors).
    max_depth : switching depth (1: only period-2k from the root).
    amplitude : epsilon of the start points (scaled state units).
    symmetries : candidate state permutations (see :func:`planet_transpositions`).
    child_options : engine options of switched branches (default ``options``); their
        correctors always take Newton steps (:func:`newton_steps`).
    """
    child_options = newton_steps(options if child_options is None else child_options)
    bounds = (float(p_from), float(p_to))
    n = int(root_branch.u.shape[1]) if root_branch.n_points else 0
    parents: dict[int, OrbitProblem] = {}
    spawned: list[tuple[OrbitProblem, SwitchStart, object]] = []
    skipped: list[tuple[OrbitProblem, object]] = []

    def parent_of(k: int) -> OrbitProblem:
        if k not in parents:
            parents[k] = root if k == root.period_k else root.spawn_problem(k)
        return parents[k]

    def spawn(sp):
        if sp.kind != "period_doubling":
            return []
        mon = sp.data.get("monitor") or {}
        k = int(np.asarray(mon.get("period", root.period_k)))
        for child, _, _ in spawned:
            if child.period_k == 2 * k and child.collapse is not None \
                    and _near(child.collapse, sp, n):
                skipped.append((child, sp))
                return []            # a period-2k branch already ends at this period doubling
        parent = parent_of(k)
        child = root.spawn_problem(2 * k)
        child.residual_with_monodromy = True        # Newton steps: one flow for F and F_u
        start = period_doubling_start(parent, child, sp.u, sp.p, p_bounds=bounds,
                                      symmetries=symmetries, amplitude=amplitude,
                                      theta=options.theta, tol=options.newton_tol,
                                      max_iter=max(options.newton_max_iter, 12))
        if not start.ok:
            raise RuntimeError(start.reason)
        child.watch_collapse(with_period(child.flowmap, k))
        spawned.append((child, start, sp))
        return [(child.problem(*bounds), start.u, start.p, child_options, f"period-{2 * k}",
                 start.tangent)]

    ex = explore(root_branch, spawn, max_depth=max_depth,
                 start_label=f"period-{root.period_k}")
    problems = {"b0": root}
    switches = {}
    branches = {"b0": root.finalize(ex.branches["b0"])}
    for cid, br in ex.branches.items():
        if cid == "b0":
            continue
        best = min(spawned, key=lambda item: abs(br.p[0] - item[1].p) + float(
            np.linalg.norm(br.u[0] - item[1].u)) if br.n_points else math.inf)
        problems[cid] = best[0]
        switches[cid] = best[1]
        branches[cid] = best[0].finalize(br)
    # reconnections: which period doubling each collapsed child ended at
    where = {}
    for bid, br in branches.items():
        for j, sp in enumerate(br.special_points):
            where[id(sp)] = (bid, j)
    reconnections = []
    pid_of = {id(p): cid for cid, p in problems.items()}
    for child, sp in skipped:
        if id(child) in pid_of and id(sp) in where:
            reconnections.append((pid_of[id(child)], *where[id(sp)]))
    found = {r[0] for r in reconnections}
    for cid, prob in problems.items():       # collapses onto points no spawn was asked for
        if cid == "b0" or cid in found or prob.collapse is None:
            continue
        for bid, br in branches.items():
            if problems[bid].period_k * 2 != prob.period_k:
                continue
            hits = [j for j, sp in enumerate(br.special_points)
                    if sp.kind == "period_doubling" and _near(prob.collapse, sp, n)]
            if hits:
                reconnections.append((cid, bid, hits[0]))
                break
    graph = diagram_graph(branches, ex.links, ex.labels)
    for cid, bid, j in reconnections:
        graph.add_edge(f"{cid}:end", f"{bid}:sp{j}", key=f"{cid}/reconnection", branch=cid,
                       label=ex.labels[cid], kind="reconnection", n_points=0,
                       p_min=float(branches[bid].special_points[j].p),
                       p_max=float(branches[bid].special_points[j].p), index_start=-1,
                       index_end=-1, status="completed")
    for node, attrs in graph.nodes(data=True):
        bid = attrs.get("branch")
        if bid in problems:
            attrs["period"] = int(problems[bid].period_k)
            attrs["parameter"] = float(problems[bid].physical(attrs.get("p", math.nan)))
    return OrbitExploration(graph=graph, branches=branches, problems=problems,
                            labels=dict(ex.labels), depth=dict(ex.depth), links=tuple(ex.links),
                            reconnections=tuple(reconnections), switches=switches,
                            failures=tuple(ex.failures))


# --------------------------------------------------------------------------- gear diagram
@dataclass(frozen=True)
class BifurcationDiagram:
    """Branches of a gear case connected at their bifurcations.

    Attributes
    ----------
    case_name : str
    torque : float
        Sun torque [N m] of every branch.
    f_from, f_to : float
        Mesh-frequency range [Hz].
    graph : networkx.MultiDiGraph
        Nodes: start / end of every branch and its special points, with
        ``kind``, ``mesh_frequency_hz``, ``period``, ``label`` (and ``mesh``,
        ``side`` for grazing); edges: branch segments (``branch``, ``label``)
        and ``kind="reconnection"`` edges from the end of a period-2k branch
        to the period doubling it returned to.
    branch_ids : tuple of str ("b0", "b1", ...), the order of ``branches``.
    branches : tuple of GearBranch (physical units)
    labels : tuple of str ("period-1", "period-2", ...)
    parents : tuple of (parent id, node id) per branch (None for the root).
    table : tuple of dict
        Every special point: ``branch``, ``label``, ``period``, ``node``,
        ``kind``, ``mesh_frequency_hz``, ``torque``, ``rms``, (``mesh``, ``side``,
        ``multiplier``), ``spawned`` (ids of branches started there),
        ``reconnected`` (ids of branches that ended there).
    switches : dict id -> SwitchStart (how each switched branch was started).
    failures : tuple of str
    status : ``"ok"`` or a summary of what failed.
    counters : wall time and per-branch cost.
    options : DiagramOptions
    """

    case_name: str
    torque: float
    f_from: float
    f_to: float
    graph: nx.MultiDiGraph
    branch_ids: tuple
    branches: tuple
    labels: tuple
    parents: tuple
    table: tuple
    switches: dict
    failures: tuple
    status: str
    counters: dict
    options: DiagramOptions

    def branch(self, bid: str) -> GearBranch:
        return self.branches[self.branch_ids.index(bid)]

    def special_points(self, kind: str | None = None) -> list[dict]:
        """Rows of the table, optionally of one kind."""
        return [row for row in self.table if kind is None or row["kind"] == kind]

    def to_graphml(self, path) -> None:
        to_graphml(self.graph, str(path))

    def to_json(self) -> str:
        """The graph as JSON (node-link data)."""
        return to_json(self.graph)

    def to_dict(self) -> dict:
        """JSON-able summary: branches (points), special-point table, graph edges."""
        return {
            "case": self.case_name, "torque": self.torque,
            "range_hz": [self.f_from, self.f_to], "gearbif_version": __version__,
            "status": self.status, "failures": list(self.failures),
            "options": self.options.to_dict(),
            "branches": [{"id": bid, "label": lab, "parent": par[0], "parent_node": par[1],
                          **br.to_dict()}
                         for bid, lab, par, br in zip(self.branch_ids, self.labels, self.parents,
                                                      self.branches)],
            "special_points": list(self.table),
            "edges": [{"from": a, "to": b, "key": k, "branch": d.get("branch"),
                       "label": d.get("label"), "kind": d.get("kind", "segment")}
                      for a, b, k, d in self.graph.edges(keys=True, data=True)],
            "counters": self.counters,
        }


def _annotate(graph, gear: dict, problems) -> None:
    for node, attrs in graph.nodes(data=True):
        bid = attrs.get("branch")
        prob = problems.get(bid)
        if prob is None:
            continue
        f, T = prob.frequency_and_torque(attrs.get("p", math.nan))
        attrs["mesh_frequency_hz"] = float(f)
        attrs["torque"] = float(T)
        kind = attrs.get("kind", "")
        if kind.startswith("grazing:"):
            _, side, mesh = kind.split(":", 2)
            attrs.update(kind="grazing", mesh=mesh, side=side)
        j = attrs.get("special_index")
        if j is not None and bid in gear:
            gsp = gear[bid].special_points[j]
            attrs["label"] = gsp.label()
            attrs["rms"] = float(gsp.rms)
            attrs["degenerate"] = bool(gsp.degenerate)
        else:
            attrs["label"] = f"{gear[bid].label} {attrs['kind']} {f:.2f} Hz" if bid in gear \
                else attrs.get("kind", "")


def bifurcation_diagram(case, f_from: float, f_to: float, torque: float | None = None,
                        period: int = 1, max_depth: int = 2,
                        options: DiagramOptions | None = None, progress=None) -> BifurcationDiagram:
    """Trace the period-``period`` branch over [f_from, f_to] Hz and switch at its period doublings.

    Parameters
    ----------
    case : Case, GearModel or str
    f_from, f_to : float
        Mesh-frequency range [Hz]; the root branch starts at ``f_from``.
    torque : float, optional
        Sun torque [N m] (default: the case's).
    period : int
        Period of the root branch [mesh periods].
    max_depth : int
        Switching depth: 0 only the root branch, 1 also its period-2k branches, ...
    options : DiagramOptions
    progress : callable, optional
        Progress callback of the root branch (engine units).

    Returns
    -------
    BifurcationDiagram
    """
    if isinstance(max_depth, bool) or not isinstance(max_depth, int) or max_depth < 0:
        raise CaseError(f"max_depth: must be an integer >= 0, got {max_depth!r}")
    if isinstance(period, bool) or not isinstance(period, (int, np.integer)) or period < 1:
        raise CaseError(f"period: must be an integer >= 1, got {period!r}")
    _check_range("mesh_frequency", f_from, f_to)
    opts = options or DiagramOptions()
    if not isinstance(opts, DiagramOptions):
        raise CaseError(f"options: expected DiagramOptions, got {type(opts).__name__}")
    model = as_model(case)
    T = model.case.sun_torque if torque is None else float(torque)
    model.par(f_from, T)
    wall = time.perf_counter()
    root_gear = continue_orbits(model, f_from, f_to, torque=T, period=int(period),
                                options=opts.orbit, progress=progress)
    root = GearOrbitProblem(model, int(period), "mesh_frequency", T, f_from, opts.orbit)
    if root_gear.status == "start_failed":
        g = nx.MultiDiGraph()
        return BifurcationDiagram(model.case.name, T, float(f_from), float(f_to), g, ("b0",),
                                  (root_gear,), (root_gear.label,), ((None, None),), (), {}, (),
                                  f"start_failed: {root_gear.stop_reason}",
                                  {"seconds": time.perf_counter() - wall}, opts)
    engine_opts = opts.orbit.engine_options(1)
    child_opts = dataclasses.replace(engine_opts, max_steps=opts.child_max_steps or
                                     opts.orbit.max_steps)
    syms = planet_transpositions(model.dof_names) if opts.use_symmetry else ()
    ex = orbit_diagram(root, root_gear.engine_branch, f_from, f_to, engine_opts,
                       max_depth=max_depth, amplitude=opts.switch_amplitude, symmetries=syms,
                       child_options=child_opts)
    ids = tuple(ex.branches)
    gear = {"b0": root_gear}
    for bid in ids[1:]:
        gear[bid] = gear_branch(model, ex.problems[bid], ex.branches[bid])
    _annotate(ex.graph, gear, ex.problems)
    ex.graph.graph.update(case=model.case.name, torque=T, parameter="mesh_frequency_hz",
                          gearbif_version=__version__)
    parent_of = {child: (parent, f"{parent}:sp{j}") for parent, j, child in ex.links}
    spawned_at: dict = {}
    for parent, j, child in ex.links:
        spawned_at.setdefault((parent, j), []).append(child)
    reconnected_at: dict = {}
    for child, parent, j in ex.reconnections:
        reconnected_at.setdefault((parent, j), []).append(child)
    table = []
    for bid in ids:
        for j, sp in enumerate(gear[bid].special_points):
            table.append({"branch": bid, "label": ex.labels[bid], "node": f"{bid}:sp{j}",
                          **sp.to_dict(), "spawned": spawned_at.get((bid, j), []),
                          "reconnected": reconnected_at.get((bid, j), [])})
    bad = [f"{bid} ({gear[bid].label}): {gear[bid].status}" for bid in ids
           if gear[bid].status not in ("completed", "bound", "max_steps")]
    status = "ok" if not bad and not ex.failures else \
        "; ".join(bad + [f"{len(ex.failures)} failed switch(es)"] * bool(ex.failures))
    counters = {"seconds": time.perf_counter() - wall, "branches": len(ids),
                "points": int(sum(len(gear[b]) for b in ids)),
                "per_branch": {b: gear[b].counters for b in ids}}
    return BifurcationDiagram(
        case_name=model.case.name, torque=T, f_from=float(f_from), f_to=float(f_to),
        graph=ex.graph, branch_ids=ids, branches=tuple(gear[b] for b in ids),
        labels=tuple(ex.labels[b] for b in ids),
        parents=tuple(parent_of.get(b, (None, None)) for b in ids), table=tuple(table),
        switches=ex.switches, failures=ex.failures, status=status, counters=counters,
        options=opts)


def period_doubled_branch(case, pd: GearSpecialPoint, f_from: float, f_to: float, *,
                          options: DiagramOptions | None = None
                          ) -> tuple[GearBranch, SwitchStart]:
    """Switch at one located period doubling and continue the period-2k branch.

    Parameters
    ----------
    case : Case, GearModel or str (the case the parent branch was computed on)
    pd : GearSpecialPoint of kind ``"period_doubling"`` (with its state ``x``)
    f_from, f_to : mesh-frequency range of the new branch [Hz]
    options : DiagramOptions (``orbit``, ``switch_amplitude``, ``child_max_steps``,
        ``use_symmetry``)

    Returns
    -------
    (GearBranch, SwitchStart)
        The period-2k branch (``status == "start_failed"`` if no start was
        found, with the reason) and how it was started.
    """
    if not isinstance(pd, GearSpecialPoint) or pd.kind != "period_doubling" or pd.x is None:
        raise CaseError("pd: must be a located period-doubling GearSpecialPoint with a state")
    _check_range("mesh_frequency", f_from, f_to)
    opts = options or DiagramOptions()
    model = as_model(case)
    wall = time.perf_counter()
    parent = GearOrbitProblem(model, pd.period_k, "mesh_frequency", pd.torque,
                              pd.mesh_frequency_hz, opts.orbit)
    child = parent.spawn_problem(2 * pd.period_k)
    child.residual_with_monodromy = True            # Newton steps: one flow for F and F_u
    syms = planet_transpositions(model.dof_names) if opts.use_symmetry else ()
    eng = opts.orbit.engine_options(1)
    start = period_doubling_start(parent, child, np.asarray(pd.x) / parent.scale, 1.0,
                                  p_bounds=(f_from, f_to), symmetries=syms,
                                  amplitude=opts.switch_amplitude, theta=eng.theta,
                                  tol=eng.newton_tol, max_iter=max(eng.newton_max_iter, 12))
    if not start.ok:
        from .orbit_branch import _empty_branch

        return _empty_branch(model, child, f"no period-{child.period_k} start: {start.reason}",
                             wall), start
    child.watch_collapse(with_period(child.flowmap, pd.period_k))
    eng = newton_steps(dataclasses.replace(eng, max_steps=opts.child_max_steps or
                                           opts.orbit.max_steps))
    br = continuation(child.problem(f_from, f_to), start.u, start.p, eng, tangent=start.tangent)
    return gear_branch(model, child, br, wall), start
