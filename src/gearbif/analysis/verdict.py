"""One verdict per operating point: simulate, gather evidence until it resolves, decide.

Every entry point that labels a regime (``gearbif classify``, the Python API,
map points, sweep regime strips, ``gearbif run``'s examples, the report) calls
:func:`classify_operating_point` (gear) or :func:`classify_forced_system` (any
jitted forced system), so the same inputs give the same verdict everywhere.

The pipeline (:func:`assess`, on a :class:`~gearbif.analysis.dynamics.ForcedDynamics`)
---------------------------------------------------------------------------------------
1. **Transient** of ``transient_periods`` forcing periods from the start state.
   First an attempt to end it early: flow blocks of ``early_orbit_periods``
   (while a whole block fits before its end); once a block's samples repeat
   with a period k to ``on_orbit`` of the state scale, steps 2 and 3 are tried
   once, for k alone. A stable orbit proven there, with the trajectory within
   ``on_orbit`` of it after the approach, is the verdict, and the rest of the
   transient is not integrated (a chained sweep or map point, which starts
   near its attractor, settles in 50-100 periods). The attempt stops as soon
   as the decay of the samples' return distances says they will not repeat
   within its blocks (at once for chaos or a torus). Anything else (samples that
   do not repeat, an unstable orbit, which is left alone here, a slow
   approach) puts the trajectory back at its start, and the whole transient
   is integrated at once: the verdict is then exactly the one without the
   attempt (chaotic transients, whose outcome hangs on the last bits of the
   trajectory, included); the attempt's integration (one block for samples
   that do not settle, at most ``transient_periods - early_orbit_periods``
   periods and a probe) is lost.
2. **Probe** of ``probe_periods`` periods with one tangent vector: stroboscopic
   samples and the first increments of :math:`\\lambda_1`.
3. **Periodic by proof.** The periods k <= k_max after which (and after every
   multiple of which) the probe's samples return near themselves, the return
   distance :math:`\\mathrm{median}_i\\|x_{i+k} - x_i\\|` below ``candidate_distance``
   of their spread (smallest first, multiples of a candidate skipped), then
   period 1 (always; first when it is such a period) are
   tried by Newton shooting from the current state.
   A converged orbit with
   every Floquet multiplier inside the unit circle is accepted once the
   trajectory is seen to approach it (its distance halves over
   :math:`k\\lceil \\ln 4 / -\\ln\\max|\\mu|\\rceil` periods, at most 50). A
   converged *unstable* orbit near the trajectory (e.g. a symmetric orbit that
   is transversally unstable) is recorded, and the trajectory's own unstable
   component about it (the part along the unstable Floquet vectors, which it
   would grow from round-off anyway) is scaled up to ``push_off`` of the state
   scale: the same departure, hundreds of periods sooner.
4. **Blocks** of ``block_periods`` periods with the tangent vector, until the
   rules of :mod:`gearbif.analysis.verdict_rules` decide and the section
   statistics agree between consecutive blocks, or the budget of
   ``max_periods`` periods after the transient is spent. The exponent is the
   mean of the per-period increments since the last push-off (after
   ``align_periods`` of frame alignment), its error the batch-means standard
   error. A period found in the samples is tried by shooting again, and so,
   once :math:`\\lambda_1` is negative while the samples do not repeat yet (a
   slow approach), are the periods they return after (as in step 3). The 0-1
   test, which qualifies a decision but never makes or delays one, is computed
   once, for the section the decision is made with.
5. **Record** of ``record_periods`` periods (``samples_per_period`` each, on the
   orbit for a periodic verdict) for the spectrum, the bearing imbalance and
   the figures.

The verdict says what it used (periods, shooting flow maps, seconds) and why
it decided; ``undetermined`` comes with the reason, never a guess.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..model.case import CaseError
from .dynamics import ForcedDynamics, ForcedSystemDynamics, GearDynamics
from .lyapunov import batch_error
from .poincare import is_closed_curve, stroboscopic_period, transient_drift
from .verdict_options import VerdictOptions
from .verdict_rules import (Decision, LyapunovEvidence, OrbitEvidence, SectionEvidence,
                            VerdictThresholds, decide, lyapunov_category)
from .zero_one import principal_observables, zero_one_test_multi

__all__ = ["VerdictOptions", "Verdict", "assess", "classify_operating_point",
           "classify_forced_system", "SYMMETRY_SYMMETRIC", "SYMMETRY_BROKEN"]

#: sun bearing force relative to the nominal mesh force below which a response keeps the
#: cyclic symmetry (solver noise measures 1e-14 .. 1e-13 on the paper's cases) and above
#: which the symmetry is broken (the chaotic points with imbalance measure ~1)
SYMMETRY_SYMMETRIC = 1e-6
SYMMETRY_BROKEN = 1e-3


@dataclass(frozen=True)
class Verdict:
    """The regime of one attractor with its evidence, cost and reasons.

    ``regime``: periodic, quasiperiodic, chaotic, not_settled or undetermined
    (``period`` for periodic); ``symmetry``: "symmetric", "symmetry broken",
    "weakly broken" or "not applicable" (gear: from the sun bearing force
    relative to the nominal mesh force); ``rule`` the deciding row of the
    decision table; ``final_state`` the state reached (flow-map units: the
    gear's kernel state), from which a chain continues; ``record`` the recorded
    response (a SimulationResult for the gear, not serialised).
    """

    regime: str
    period: int | None
    confidence: float
    rule: str
    reasons: tuple
    contradictions: tuple
    symmetry: str
    lyapunov: LyapunovEvidence | None
    orbit: OrbitEvidence | None
    unstable_orbits: tuple
    section: SectionEvidence | None
    measures: dict
    budget: dict
    status: str
    final_state: np.ndarray | None = None
    record: object = None
    point: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        """"period 2", "chaotic", "undetermined", ... (with the symmetry for the gear)."""
        base = f"period {self.period}" if self.regime == "periodic" else self.regime.replace("_", " ")
        return base if self.symmetry in ("not applicable", "") else f"{base}, {self.symmetry}"

    def to_dict(self) -> dict:
        """JSON-serialisable record (the ``classify --json`` output, a map point's verdict)."""
        return {**self.point, "status": self.status, "regime": self.regime, "period": self.period,
                "symmetry": self.symmetry, "confidence": self.confidence, "rule": self.rule,
                "reasons": list(self.reasons), "contradictions": list(self.contradictions),
                "lyapunov": None if self.lyapunov is None else self.lyapunov.to_dict(),
                "orbit": None if self.orbit is None else self.orbit.to_dict(),
                "unstable_orbits": [o.to_dict() for o in self.unstable_orbits],
                "section": None if self.section is None else self.section.to_dict(),
                "measures": self.measures, "budget": self.budget}


# --------------------------------------------------------------------------- evidence
def _lyapunov(growth: np.ndarray, T: float, opts: VerdictOptions) -> LyapunovEvidence | None:
    g = growth[opts.align_periods:]
    if g.size < 2 * opts.n_batches:
        return None
    err, _ = batch_error(g[:, None], opts.n_batches)
    return LyapunovEvidence(float(g.mean() / T), float(err[0] / T), int(g.size), float(T))


def _section(x: np.ndarray, previous: SectionEvidence | None,
             th: VerdictThresholds, zero_one: bool = True) -> SectionEvidence:
    """Statistics of the samples ``x``; the 0-1 test only with ``zero_one`` (see _Run.evidence)."""
    n = x.shape[0]
    drift = transient_drift(x) if n >= 4 else 0.0
    per = stroboscopic_period(x, k_max=th.k_max)
    if per.period is not None:
        sec = SectionEvidence(n, "points", per.period, drift=drift)
        stable = previous is not None and previous.geometry == "points" \
            and previous.period == per.period
        return replace(sec, stable=stable)
    dim = dist = k01 = None
    geometry = "cloud"
    if n >= 50:
        curve = is_closed_curve(x)
        dim, dist = float(curve.dimension), float(curve.distinct_fraction)
        geometry = "curve" if curve.is_curve else "cloud"
    if n >= 100 and zero_one:
        k01 = _zero_one_k(x)
    stable = (previous is not None and previous.geometry == geometry and dim is not None
              and previous.dimension is not None and abs(previous.dimension - dim) <= 0.15
              and abs(previous.distinct_fraction - dist) <= 0.1)
    return SectionEvidence(n, geometry, None, dim, dist, drift, k01, None, stable)


def _zero_one_k(x: np.ndarray) -> float:
    return float(zero_one_test_multi(principal_observables(x)).K)


def _candidates(states: np.ndarray, dyn: ForcedDynamics, opts: VerdictOptions) -> list[int]:
    r"""The periods to try by shooting: those the samples return after, then period 1.

    The return distance :math:`d_k = \mathrm{median}_i\|x_{i+k} - x_i\|` of samples
    near a period-k orbit is a small fraction of their spread (a converging or
    departing trajectory) or zero (on the orbit), and so is :math:`d_{mk}` at
    every multiple; for chaotic samples :math:`d_k` is about :math:`\sqrt 2` times
    the spread, and an accidental near-return at one lag is not repeated at its
    multiples. A period k <= ``k_max`` is a candidate when :math:`d_{mk}` is at
    most ``candidate_distance`` times the spread at k and at every multiple up
    to :math:`\min((n - 1)/2, 2 k_{max})`; smallest first, multiples of a
    candidate skipped. Period 1 is always tried (the most common attractor,
    cheap to try): first when it is a candidate itself (then it is the only
    one: every period is its multiple), else after the others, which the
    samples single out (a trajectory alternating between two points is far
    from any period-1 orbit).
    """
    n = states.shape[0]
    spread = float(np.sqrt(np.mean(np.sum((states - states.mean(axis=0)) ** 2, axis=1))))
    limit = opts.candidate_distance * spread + 1e-9 * dyn.scale(states[-1])
    span = min((n - 1) // 2, 2 * opts.thresholds.k_max)

    def returns(k: int) -> bool:
        return float(np.median(np.linalg.norm(states[k:] - states[:-k], axis=1))) <= limit

    found: list[int] = []
    for k in range(1, min(opts.thresholds.k_max, span) + 1):
        if not any(k % c == 0 for c in found) and all(returns(m) for m in range(k, span + 1, k)):
            found.append(k)
    if 1 not in found:
        found = found[:max(opts.max_candidates - 1, 0)] + [1]
    return found[:opts.max_candidates]


def _settled_period(states: np.ndarray, dyn: ForcedDynamics, opts: VerdictOptions) -> list[int]:
    r"""The period the samples already repeat with, to ``on_orbit`` of the state scale: [k] or [].

    The smallest k <= k_max with :math:`\|x_{i+k} - x_i\| \le` ``on_orbit`` times
    the scale for each of the last ten returns (fewer when the samples are
    short). The early attempt of the transient (step 1) shoots only for it: a
    trajectory still on its way (whose samples may seem to return after a
    beat period) is left to the whole transient instead of costing a Newton
    solve for a long period.
    """
    n = states.shape[0]
    tol = opts.on_orbit * dyn.scale(states[-1])
    for k in range(1, min(opts.thresholds.k_max, n - 1) + 1):
        m = min(10, n - k)
        d = np.linalg.norm(states[n - m:] - states[n - m - k:n - k], axis=1)
        if float(np.max(d)) <= tol:
            return [k]
    return []


def _periods_to_settle(states: np.ndarray, dyn: ForcedDynamics, opts: VerdictOptions) -> float:
    r"""Periods until the samples repeat to ``on_orbit``, extrapolated from their decay.

    For each period k <= k_max (at most a quarter of the samples) the return
    distances :math:`d_i = \|x_{i+k} - x_i\|` decay like :math:`\rho^i` while
    the trajectory approaches a period-k orbit; their medians over the first
    and the second half of the samples, m samples apart, give
    :math:`\rho = (D_2 / D_1)^{1/m}`, and the last return distance reaches the
    tolerance after :math:`\ln(\mathrm{tol}/d_{last}) / \ln\rho` periods. The
    smallest over k; infinite when no return distance decays, and hundreds of
    periods or more when one decays by chance (chaos, a torus).
    """
    n = states.shape[0]
    tol = opts.on_orbit * dyn.scale(states[-1])
    best = math.inf
    for k in range(1, min(opts.thresholds.k_max, n // 4) + 1):
        d = np.linalg.norm(states[k:] - states[:-k], axis=1)
        half = d.size // 2
        d1, d2 = float(np.median(d[:half])), float(np.median(d[half:]))
        if not (d2 < d1) or d2 <= 0.0:
            continue
        rho = (d2 / d1) ** (1.0 / max(d.size - half, 1))
        last = float(np.max(d[-min(10, d.size):]))
        if last <= tol:
            return 0.0
        best = min(best, math.log(tol / last) / math.log(rho))
    return best


def _block_candidates(run: "_Run", sec: SectionEvidence) -> list[int]:
    """The periods to shoot for after a block: the section's period, or, once lambda_1 is
    negative (the trajectory converges) while the samples do not repeat yet, the periods
    they return after (:func:`_candidates`); none while lambda_1 is positive or unknown."""
    category = lyapunov_category(run.lyap, run.th)
    if category == "positive":
        return []
    if sec.geometry == "points":
        return [sec.period]
    if category != "negative":
        return []
    latest = np.concatenate(run.states)[-run.opts.section_samples:]
    return _candidates(latest, run.dyn, run.opts)


def _minimal_period(points: np.ndarray, dyn: ForcedDynamics) -> int:
    """The smallest d dividing k with P^d(x0) = x0 (to 1e-6 of the state scale)."""
    k = points.shape[0]
    tol = 1e-6 * dyn.scale(points[0])
    for d in range(1, k):
        if k % d == 0 and np.linalg.norm(points[d] - points[0]) <= tol:
            return d
    return k


def _orbit_evidence(dyn: ForcedDynamics, orbit, d0, d1=None, approach=0,
                    expected=None) -> OrbitEvidence:
    mu = np.asarray(orbit.multipliers)
    top = int(np.argmax(np.abs(mu))) if mu.size else 0
    unstable = not orbit.stable and mu.size
    return OrbitEvidence(
        period=int(orbit.period_k), converged=orbit.converged, stable=bool(orbit.stable),
        max_multiplier=float(np.max(np.abs(mu))) if mu.size else math.nan,
        multipliers=tuple(complex(m) for m in mu[:6]), distance=d0, distance_after=d1,
        approach_periods=int(approach), expected_ratio=expected, symmetric=dyn.symmetric(orbit.x0),
        unstable_breaks_symmetry=(dyn.breaks_symmetry(np.real(orbit.floquet_vectors[:, top]))
                                  if unstable else None),
        residual=float(orbit.residual_norm), iterations=int(orbit.iterations),
        status=orbit.status)


class _Run:
    """The state of one assessment: accumulated evidence since the last push-off."""

    def __init__(self, dyn: ForcedDynamics, opts: VerdictOptions):
        self.dyn, self.opts, self.th = dyn, opts, opts.thresholds
        self.growth: list[np.ndarray] = []
        self.states: list[np.ndarray] = []
        self.unstable: list[OrbitEvidence] = []
        self.orbit: OrbitEvidence | None = None
        self.tried: set = set()
        self.pushes = 0
        self.used = 0
        self.section: SectionEvidence | None = None
        self.lyap: LyapunovEvidence | None = None
        self.failure: str | None = None
        self.orbit_x0: np.ndarray | None = None
        self._section_x: np.ndarray | None = None
        #: an attempt within the transient: only a stable orbit the trajectory is on counts
        self.early = False
        self.transient = 0       # periods integrated before the evidence

    def advance(self, periods: int, tangent: bool) -> bool:
        blk = self.dyn.advance(periods, tangent)
        self.used += blk.states.shape[0]
        if blk.states.shape[0]:
            self.states.append(blk.states)
            if blk.log_growth is not None:
                self.growth.append(blk.log_growth)
        if not blk.ok:
            self.failure = blk.message
        return blk.ok

    def reset(self) -> None:
        self.growth, self.states, self.section, self.lyap = [], [], None, None

    def forget_transient(self) -> None:
        """Keep only the latest block: what came before was still drifting."""
        self.growth, self.states = self.growth[-1:], self.states[-1:]

    def evidence(self) -> None:
        """lambda_1 and the section statistics of the evidence so far, except the 0-1 test.

        The 0-1 test K enters no rule that decides or waits: only the
        contradictions and the confidence of a decision reached
        (``verdict_rules._with_contradictions``). It is the costliest statistic
        of a block, so it is computed once, on the same samples, for the
        section a decision is made with (:meth:`complete_section`).
        """
        g = np.concatenate(self.growth) if self.growth else np.empty(0)
        self.lyap = _lyapunov(g, self.dyn.forcing_period, self.opts)
        s = np.concatenate(self.states)[-self.opts.section_samples:]
        self._section_x = self.dyn.section(s)
        self.section = _section(self._section_x, self.section, self.th, zero_one=False)

    def complete_section(self) -> bool:
        """Add the 0-1 test to the latest section where it applies; True if it was added."""
        sec = self.section
        if sec is None or sec.geometry == "points" or sec.zero_one_k is not None \
                or sec.n_samples < 100:
            return False
        self.section = replace(sec, zero_one_k=_zero_one_k(self._section_x))
        return True

    def decide(self, orbit: OrbitEvidence | None, final: bool) -> Decision:
        """The rules on the evidence so far, the section completed when they decide."""
        args = dict(final=final, unstable_orbits=tuple(self.unstable))
        decision = decide(orbit, self.lyap, self.section, self.th, **args)
        if not decision.pending and self.complete_section():
            decision = decide(orbit, self.lyap, self.section, self.th, **args)
        return decision

    def shoot(self, candidates) -> bool:
        """Try the candidate periods; True when one proves a periodic attractor."""
        dyn = self.dyn
        for k in candidates:
            key = (k, self.pushes, self.used // max(self.opts.block_periods, 1))
            if key in self.tried or self.used >= self.opts.max_periods:
                continue
            self.tried.add(key)
            orbit = dyn.shoot(k)
            if not orbit.converged:
                continue
            points = dyn.orbit_points(orbit)
            d = _minimal_period(points, dyn)
            if d < k:
                # a fixed point of P^d found as one of P^k: its own multipliers are P^d's
                key = (d, self.pushes, self.used // max(self.opts.block_periods, 1))
                self.tried.add(key)
                orbit = dyn.shoot_from(d, points[0])
                if not orbit.converged:
                    continue
                points = dyn.orbit_points(orbit)
                k = d    # the approach is checked over whole periods of this orbit
            d0 = dyn.distance_to(points)
            if orbit.stable:
                mu = float(np.max(np.abs(orbit.multipliers)))
                reps = 1 if mu <= 0.25 else int(math.ceil(math.log(4.0) / -math.log(max(mu, 1e-300))))
                approach = int(min(k * max(reps, 1), 50 * k, max(self.opts.max_periods - self.used, k)))
                approach -= approach % k
                approach = max(approach, k)
                if not self.advance(approach, tangent=True):
                    return False
                d1 = dyn.distance_to(points)
                ev = _orbit_evidence(dyn, orbit, d0, d1, approach,
                                     expected=mu ** (approach // k))
                self.orbit = ev
                if ev.proves_periodic(self.th) and (not self.early or d1 <= self.opts.on_orbit):
                    self.orbit_x0 = np.asarray(orbit.x0, dtype=float)
                    return True
            elif self.early:
                continue    # the whole transient comes first: unstable orbits are left alone
            else:
                ev = _orbit_evidence(dyn, orbit, d0)
                self.unstable.append(ev)
                if d0 <= self.opts.on_orbit and self.pushes < self.opts.max_push_offs:
                    # the trajectory sits on an orbit it is leaving: let it go, along the
                    # most unstable direction, instead of waiting for round-off to grow
                    self.push_off(orbit, points)
                    return False
        return False

    def push_off(self, orbit, points) -> None:
        """Amplify the trajectory's own unstable component about the orbit to ``push_off``.

        The deviation of the state from the orbit point x* is split along the
        Floquet vectors; its component along the unstable ones (|mu| > 1) is what
        the trajectory would grow on its own (from round-off, for a symmetric
        orbit left by a transverse instability). Scaling that component up to
        ``push_off`` of the state scale follows the same departure direction as
        waiting would, hundreds of periods sooner; without an unstable component
        (or for k > 1 away from the orbit's first point) nothing is changed.
        """
        dyn = self.dyn
        j = int(np.argmin(np.linalg.norm(points - dyn.state[None, :], axis=1)))
        mu = np.asarray(orbit.multipliers)
        unstable = np.abs(mu) > 1.0 + 1e-9
        if j != 0 or not unstable.any():
            return
        vec = np.asarray(orbit.floquet_vectors)
        try:
            coef = np.linalg.solve(vec, (dyn.state - points[0]).astype(complex))
        except np.linalg.LinAlgError:
            return
        u = np.real(vec[:, unstable] @ coef[unstable])
        size = float(np.linalg.norm(u))
        target = self.opts.push_off * dyn.scale(points[0])
        if not (size > 1e-300) or size >= target:
            return
        dyn.set_state(dyn.state + u * (target / size - 1.0))
        self.pushes += 1
        self.reset()


def _early_orbit(dyn: ForcedDynamics, opts: VerdictOptions, say):
    """Step 1's attempt: a stable periodic orbit proven within the transient ends it there.

    Flow blocks of ``early_orbit_periods`` while a whole block still fits
    before the end of the transient; after each, when the samples repeat with
    a period to ``on_orbit`` (:func:`_settled_period`), the probe and shooting
    of steps 2-3 are tried once, for that period alone. Returns the decided
    (or failed) run, or None: then the trajectory is back at its start
    (:meth:`ForcedDynamics.restore`), so that the pipeline runs exactly as
    without the attempt, whose integration is lost (its cost stays counted).
    """
    total = opts.transient_periods
    early = opts.early_orbit_periods
    if not (opts.shooting and 0 < early < total):
        return None
    start = dyn.snapshot()
    done = 0
    while total - done > early:
        blk = dyn.advance(early, tangent=False)
        done += blk.states.shape[0]
        if not blk.ok:
            break           # the whole transient, from the start, meets it again and says so
        k = _settled_period(blk.states, dyn, opts)
        if not k:
            if _periods_to_settle(blk.states, dyn, opts) > total - early - done:
                break       # not repeating before the attempt's last block: no use going on
            continue
        say(0, opts.max_periods, "probe")
        run = _Run(dyn, opts)
        run.early, run.transient = True, done
        if run.advance(opts.probe_periods, tangent=True) and run.shoot(k):
            run.evidence()
            return run
        break
    dyn.restore(start)
    return None


def assess(dyn: ForcedDynamics, opts: VerdictOptions | None = None, progress=None):
    """Run the pipeline (module docstring) on a dynamics object: (Decision, _Run).

    ``progress``: optional callable ``progress(periods_used, budget, text)``.
    """
    opts = opts or VerdictOptions()
    th = opts.thresholds
    say = progress or (lambda *a: None)
    run = _early_orbit(dyn, opts, say)
    if run is not None:
        return run.decide(run.orbit, final=True), run
    run = _Run(dyn, opts)
    run.transient = opts.transient_periods
    if opts.transient_periods:
        blk = dyn.advance(opts.transient_periods, tangent=False)
        if not blk.ok:
            run.failure = f"transient: {blk.message}"
            return None, run
    say(0, opts.max_periods, "probe")
    if not run.advance(opts.probe_periods, tangent=True):
        return None, run
    if opts.shooting:
        probe = np.concatenate(run.states)
        if run.shoot(_candidates(probe, dyn, opts)):
            run.evidence()
            return run.decide(run.orbit, final=True), run
    decision = None
    while True:
        final = run.used >= opts.max_periods
        if run.states and sum(s.shape[0] for s in run.states) >= opts.block_periods // 2:
            run.evidence()
            sec = run.section
            if opts.shooting and not final and run.shoot(_block_candidates(run, sec)):
                run.evidence()
                return run.decide(run.orbit, final=True), run
            decision = run.decide(run.orbit if run.orbit and run.orbit.proves_periodic(th)
                                  else None, final=final)
            if not decision.pending:
                return decision, run
            if sec.drift > th.drift_max:
                run.forget_transient()
        if final:
            if decision is None:
                decision = run.decide(None, final=True)
            run.complete_section()   # (a pending decision of an earlier block: K not used)
            return decision, run
        say(run.used, opts.max_periods, "evidence")
        step = min(opts.block_periods, opts.max_periods - run.used)
        if not run.advance(step, tangent=True):
            return None, run


def _budget(dyn: ForcedDynamics, run: _Run, wall: float) -> dict:
    return {**dyn.counters, "transient_periods": int(run.transient),
            "evidence_periods": int(run.used), "push_offs": int(run.pushes),
            "shooting_attempts": len(run.tried), "wall_seconds": time.perf_counter() - wall}


def _failed(point, dyn, run, wall, message) -> Verdict:
    return Verdict("undetermined", None, 0.0, "-", (f"the integration failed: {message}",), (),
                   "not applicable", None, None, tuple(run.unstable), None, {},
                   _budget(dyn, run, wall), f"failed: {message}", None, None, point)


# --------------------------------------------------------------------------- front ends
def classify_forced_system(rhs, jvp, args, forcing_period: float, y0, *,
                           options: VerdictOptions | None = None, state_scale: float = 1.0,
                           rtol: float = 1e-10, atol: float = 1e-12) -> Verdict:
    """The verdict of the attractor reached from y0 by a jitted forced system.

    ``rhs(t, y, mode, args, out)`` and ``jvp(t, y, mode, args, V, out)`` as for
    :func:`gearbif.integrate.generic.ode_flow`; ``forcing_period`` T in the
    system's time unit (exponents are reported per that unit).
    """
    opts = options or VerdictOptions(rtol=rtol)
    wall = time.perf_counter()
    dyn = ForcedSystemDynamics(rhs, jvp, args, forcing_period, y0, rtol=opts.rtol, atol=atol,
                               state_scale=state_scale, method=opts.method,
                               shooting_rtol=opts.shooting_rtol, seed=opts.seed)
    decision, run = assess(dyn, opts)
    point = {"forcing_period": float(forcing_period)}
    if decision is None:
        return _failed(point, dyn, run, wall, run.failure)
    final = run.orbit_x0 if decision.rule == "P" else dyn.state
    return Verdict(decision.regime, decision.period, decision.confidence, decision.rule,
                   decision.reasons, decision.contradictions, "not applicable", run.lyap,
                   run.orbit if decision.rule == "P" else None, tuple(run.unstable), run.section,
                   {}, _budget(dyn, run, wall), "ok", np.array(final, dtype=float), None, point)


def _gear_start(model, f, T, initial_state):
    from ..integrate.result import SimulationResult
    from ..integrate.simulate import initial_kernel_state

    if isinstance(initial_state, Verdict):
        if initial_state.final_state is None:
            return model.equilibrium_state(T)
        return np.asarray(initial_state.final_state, dtype=float).copy()
    if isinstance(initial_state, np.ndarray) and initial_state.shape == (2 * model.n,):
        return np.asarray(initial_state, dtype=float).copy()
    if isinstance(initial_state, SimulationResult) or initial_state is None or \
            isinstance(initial_state, tuple):
        return initial_kernel_state(model, f, T, initial_state)
    raise CaseError("initial_state: expected None, (q, v), a SimulationResult, a Verdict or a "
                    f"kernel state of {2 * model.n} entries, got {type(initial_state).__name__}")


def classify_operating_point(case, mesh_frequency_hz: float, *, torque: float | None = None,
                             options: VerdictOptions | None = None, initial_state=None,
                             progress=None) -> Verdict:
    """The verdict of the gear's attractor at one operating point (module docstring).

    Parameters
    ----------
    case : Case, GearModel or case name
    mesh_frequency_hz : f_m [Hz]
    torque : sun torque [N m] (default: the case's)
    options : VerdictOptions (budgets, tolerances, thresholds)
    initial_state : None (static equilibrium), (q, v) [SI], a SimulationResult
        or a Verdict (its final state: chains of a sweep or map), or a kernel state.
    """
    from ..integrate.simulate import as_model, simulate

    model = as_model(case)
    T = model.case.sun_torque if torque is None else float(torque)
    f = float(mesh_frequency_hz)
    model.par(f, T)
    opts = options or VerdictOptions()
    wall = time.perf_counter()
    y0 = _gear_start(model, f, T, initial_state)
    dyn = GearDynamics(model, f, T, y0, rtol=opts.rtol, method=opts.method,
                       shooting_rtol=opts.shooting_rtol, seed=opts.seed)
    point = {"case": model.case.name, "mesh_frequency_hz": f, "torque": T}
    decision, run = assess(dyn, opts, progress)
    if decision is None:
        return _failed(point, dyn, run, wall, run.failure)
    start = run.orbit_x0 if decision.rule == "P" else dyn.state
    q, v = model.from_kernel_state(start, f)
    rec = simulate(model, f, torque=T, initial_state=(q, v), transient_periods=0,
                   periods=opts.record_periods, samples_per_period=opts.samples_per_period,
                   rtol=opts.rtol, method=opts.method)
    measures, symmetry, section = _gear_measures(model, rec, run.section, opts)
    decision = decide(run.orbit if decision.rule == "P" else None, run.lyap, section,
                      opts.thresholds, final=True, unstable_orbits=tuple(run.unstable)) \
        if section is not None else decision
    final_state = model.to_kernel_state(rec.final_q, rec.final_v, f) if rec.success else dyn.state
    return Verdict(decision.regime, decision.period, decision.confidence, decision.rule,
                   decision.reasons, decision.contradictions, symmetry, run.lyap,
                   run.orbit if decision.rule == "P" else None, tuple(run.unstable), section,
                   measures, _budget(dyn, run, wall), "ok" if rec.success else
                   f"record failed: {rec.status}", np.asarray(final_state, dtype=float), rec,
                   point)


def _gear_measures(model, rec, section, opts):
    """Imbalance, RMS, contact fractions and the spectrum's verdict from the record."""
    from .imbalance import imbalance
    from .spectrum import amplitude_spectrum, peak_ratio_incommensurate, spectral_peaks

    if not rec.success:
        return {}, "not applicable", section
    f = rec.mesh_frequency_hz
    x = rec.coordinate("sun.u")
    spec = amplitude_spectrum(x, f * rec.samples_per_period)
    peaks = spectral_peaks(spec.frequencies, spec.amplitudes, rel_threshold=0.01, max_peaks=12)
    inc = bool(peak_ratio_incommensurate([p.frequency for p in peaks], f,
                                         qmax=opts.thresholds.k_max).any_incommensurate) \
        if peaks else False
    measures = {"rms_sun_u": rec.rms("sun.u"), "contact": rec.contact_fractions(),
                "peaks_hz": [float(p.frequency) for p in peaks],
                "events_per_period": len(rec.events) / max(rec.options.periods, 1)}
    symmetry = "not applicable"
    imb = imbalance(rec, model)
    if imb.status == "ok":
        rel = float(imb.sun_imbalance)
        measures.update({"imbalance_relative": rel, "imbalance_rms": float(imb.bearings["sun"].rms),
                         "nominal_mesh_force": float(imb.nominal_mesh_force),
                         "symmetry_index": float(imb.symmetry_index)})
        if any(nm in model.dof_names for nm in ("sun.x", "sun.y")):
            symmetry = ("symmetric" if rel < SYMMETRY_SYMMETRIC else "symmetry broken"
                        if rel > SYMMETRY_BROKEN else "weakly broken")
    if section is not None:
        section = replace(section, incommensurate=inc)
    return measures, symmetry, section
