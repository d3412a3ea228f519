"""Regime verdicts in sweep and map records: the stored form, its checks, coexisting attractors.

Every sweep point (with ``SweepSpec.verdict``) and every map point is
:func:`gearbif.analysis.verdict.classify_operating_point` from the previous
point's final state of its chain. Its record keeps the verdict as
:meth:`Verdict.to_dict` in plain JSON (:func:`verdict_record`) without the
wall-clock times, which go to the record's cost: everything stored under
``"verdict"`` is a deterministic function of the inputs.

Coexisting attractors
---------------------
Chains that sweep in opposite directions reach the same operating point from
different states, so they may land on different attractors (hysteresis). At
a point visited by several chains, two verdicts describe *the same attractor*
when their regime, period and symmetry agree and, for periodic orbits, the RMS
of the swept coordinate differs by at most ``RMS_TOLERANCE`` = 5 % of the
larger one (:func:`same_attractor`). A periodic orbit's RMS is a deterministic
number, so 5 % apart is two orbits. The RMS of a finite record of a chaotic or
quasiperiodic response is not: on the paper's translational case the RMS of
sun.u over 50-period windows of one chaotic trajectory varied by 8.5 % (one
standard deviation) at 8200 Hz, and half of the pairs of windows differed by
more than 5 % (2.2 % and a tenth of the pairs at 5000 Hz). Such verdicts are
two attractors only when their exponents lambda_1 differ by more than
``N_SIGMA_ATTRACTORS`` = 3 combined standard errors; the RMS decides nothing
there. Otherwise each is listed as an attractor of its own,
with its own evidence (:func:`merge_point_verdicts`). A failed chain point is
no attractor. Disagreements that involve ``undetermined`` or ``not_settled``
verdicts are listed too, but only two or more *decided* attractors (periodic,
quasiperiodic, chaotic) are called coexisting.
"""

from __future__ import annotations

import math

from ..analysis.verdict_rules import REGIMES
from . import fields as F

__all__ = ["REGIMES", "SYMMETRIES", "DECIDED", "RMS_TOLERANCE", "N_SIGMA_ATTRACTORS",
           "verdict_record", "verdict_label", "verdict_key", "check_verdict", "check_verdict_options", "same_attractor",
           "merge_point_verdicts", "coexisting_attractors", "attractor_text",
           "RepresentativeResponses", "Keepers"]

SYMMETRIES = ("symmetric", "symmetry broken", "weakly broken", "not applicable")
DECIDED = ("periodic", "quasiperiodic", "chaotic")
"""Regimes that are a verdict about an attractor (not ``not_settled`` or ``undetermined``)."""
RMS_TOLERANCE = 0.05
N_SIGMA_ATTRACTORS = 3.0
"""Standard errors by which the exponents of two irregular verdicts differ to be two attractors."""
TIMING_KEYS = ("seconds", "wall_seconds")
"""Budget entries that are wall-clock times (not deterministic: they go to the cost)."""


def verdict_record(verdict) -> tuple[dict, dict]:
    """(``verdict.to_dict()`` in plain JSON without wall-clock times, those times)."""
    d = F.jsonable(verdict.to_dict())
    budget = d.get("budget") or {}
    timing = {k: budget.pop(k) for k in TIMING_KEYS if k in budget}
    return d, timing


def verdict_key(v: dict) -> tuple:
    """(regime, period, symmetry) of a stored verdict (period only for periodic)."""
    regime = v.get("regime")
    return (regime, v.get("period") if regime == "periodic" else None, v.get("symmetry"))


def verdict_label(v: dict) -> str:
    """"period 2, symmetric", "chaotic, symmetry broken", "undetermined" (as Verdict.label)."""
    regime, period, symmetry = verdict_key(v)
    base = f"period {period}" if regime == "periodic" else str(regime).replace("_", " ")
    return base if symmetry in (None, "", "not applicable") else f"{base}, {symmetry}"


class RepresentativeResponses:
    """The recorded response of the largest-RMS point of every distinct verdict, per branch.

    A verdict's recorded response (a SimulationResult) is far larger than the
    point's record, so a sweep keeps only these: fed every point of a branch in
    sweep order (:meth:`offer`), it holds for each (direction, verdict key) the
    first point of largest RMS with its response. Whichever point of a verdict
    key has the largest RMS over all branches -- the first one on a tie, in
    branch and sweep order, as ``gearbif run`` picks its examples -- is then
    among those kept (:meth:`get`), and its response needs no computing again.
    A branch computed in a worker process returns its own keeper, which
    :meth:`update` merges.
    """

    def __init__(self):
        self._best: dict = {}   # (direction, verdict key) -> (rms, index, response)

    def offer(self, record: dict, response, verdict=None, initial_state=None) -> None:
        """Keep ``response`` if its point (a sweep point record) is its verdict's best so far."""
        v = record.get("verdict")
        rms = record.get("rms")
        if response is None or v is None or record.get("status") != "ok" or rms is None \
                or not math.isfinite(rms):
            return
        slot = (record["direction"], verdict_key(v))
        if slot not in self._best or rms > self._best[slot][0]:
            self._best[slot] = (float(rms), int(record["index"]), response)

    def update(self, other: "RepresentativeResponses") -> None:
        """Take the entries of another keeper (of other branches)."""
        self._best.update(other._best)

    def empty(self) -> "RepresentativeResponses":
        """A keeper with nothing kept (what a worker process fills for its branch)."""
        return RepresentativeResponses()

    def get(self, direction: str, index: int):
        """The kept response of point ``index`` of the ``direction`` branch, or None."""
        for (d, _), (_, i, response) in self._best.items():
            if d == direction and i == int(index):
                return response
        return None

    def __len__(self) -> int:
        return len(self._best)


class Keepers:
    """Several keepers offered the same sweep points (the protocol of :func:`run_branch`).

    A keeper has ``offer(record, response, verdict=None, initial_state=None)``,
    ``update(other)`` (merge what a worker process kept for its branch) and
    ``empty()`` (a copy with nothing kept, pickled to that worker).
    """

    def __init__(self, *keepers):
        self.keepers = tuple(keepers)

    def offer(self, record: dict, response, verdict=None, initial_state=None) -> None:
        for k in self.keepers:
            k.offer(record, response, verdict=verdict, initial_state=initial_state)

    def update(self, other: "Keepers") -> None:
        for mine, theirs in zip(self.keepers, other.keepers):
            mine.update(theirs)

    def empty(self) -> "Keepers":
        return Keepers(*(k.empty() for k in self.keepers))


# --------------------------------------------------------------------------- checks
def _numbers_or_null(value, field):
    F.keyed(value, field, lambda x, f: F.number(x, f, null=True))


def check_verdict(v, field: str = "verdict") -> dict:
    """Check a stored verdict field by field (FieldError naming the first bad one)."""
    F.mapping(v, field)
    p = field + "."
    F.string(F.required(v, "status", p), p + "status")
    regime = F.string(F.required(v, "regime", p), p + "regime", choices=REGIMES)
    period = F.integer(F.required(v, "period", p), p + "period", null=True, minimum=1)
    if regime == "periodic" and period is None:
        raise F.FieldError(p + "period", "must be an integer >= 1 for a periodic verdict, got None")
    if regime != "periodic" and period is not None:
        raise F.FieldError(p + "period", f"must be null for a {regime} verdict, got {period!r}")
    F.string(F.required(v, "symmetry", p), p + "symmetry", choices=SYMMETRIES)
    F.fraction(F.required(v, "confidence", p), p + "confidence")
    F.string(F.required(v, "rule", p), p + "rule")
    reasons = F.strings(F.required(v, "reasons", p), p + "reasons")
    if regime in ("undetermined", "not_settled") and not reasons:
        raise F.FieldError(p + "reasons", f"must say why the verdict is {regime}, got none")
    F.strings(F.required(v, "contradictions", p), p + "contradictions")
    lyap = F.mapping(F.required(v, "lyapunov", p), p + "lyapunov", null=True)
    if lyap is not None:
        for key in ("exponent", "error", "per_period", "error_per_period"):
            F.number(lyap.get(key), f"{p}lyapunov.{key}", null=True)
        F.integer(F.required(lyap, "periods", p + "lyapunov."), p + "lyapunov.periods", minimum=0)
    F.mapping(F.required(v, "orbit", p), p + "orbit", null=True)
    for i, o in enumerate(F.sequence(F.required(v, "unstable_orbits", p), p + "unstable_orbits")):
        F.mapping(o, f"{p}unstable_orbits[{i}]")
    F.mapping(F.required(v, "section", p), p + "section", null=True)
    F.mapping(F.required(v, "measures", p), p + "measures")
    _numbers_or_null(F.required(v, "budget", p), p + "budget")
    return v


def check_verdict_options(data, field: str = "verdict"):
    """VerdictOptions from a stored dict, every entry's type checked first (FieldError)."""
    from ..analysis.verdict import VerdictOptions
    from ..analysis.verdict_rules import VerdictThresholds

    checks = {"int": F.integer, "float": F.number, "bool": F.boolean, "str": F.string}

    def typed(d, cls, prefix):
        F.mapping(d, prefix)
        known = cls.__dataclass_fields__
        unknown = sorted(set(d) - set(known))
        if unknown:
            raise F.FieldError(prefix, f"has unknown option(s) {', '.join(unknown)}")
        for key, value in d.items():
            kind = known[key].type
            if kind == "VerdictThresholds":
                typed(value, VerdictThresholds, f"{prefix}.{key}")
            else:
                checks[kind](value, f"{prefix}.{key}")

    typed(data, VerdictOptions, field)
    return VerdictOptions.from_dict(data)


# --------------------------------------------------------------------------- attractors
def same_attractor(a: dict, b: dict, rtol: float = RMS_TOLERANCE) -> bool:
    r"""Whether two chain points (``verdict``, ``rms``) describe the same attractor (module doc).

    Same regime, period and symmetry, and then: for a periodic verdict (or one
    that decides nothing) the RMS within ``rtol`` of the larger; for a chaotic
    or quasiperiodic one the exponents within ``N_SIGMA_ATTRACTORS`` combined
    standard errors, :math:`|\lambda_a - \lambda_b| \le 3\sqrt{\sigma_a^2 + \sigma_b^2}`
    (a finite record's RMS of an irregular response is no evidence).
    """
    key = verdict_key(a["verdict"])
    if key != verdict_key(b["verdict"]):
        return False
    if key[0] in ("chaotic", "quasiperiodic"):
        la, lb = a["verdict"].get("lyapunov") or {}, b["verdict"].get("lyapunov") or {}
        try:
            diff = abs(float(la["exponent"]) - float(lb["exponent"]))
            err = math.hypot(float(la["error"]), float(lb["error"]))
        except (KeyError, TypeError, ValueError):
            return True          # no exponents to tell them apart: not two attractors by evidence
        return not diff > N_SIGMA_ATTRACTORS * err
    ra, rb = a.get("rms"), b.get("rms")
    if ra is None or rb is None:
        return ra is None and rb is None
    return abs(ra - rb) <= rtol * max(abs(ra), abs(rb))


def _evidence(entry: dict) -> dict:
    v = entry["verdict"]
    lyap = v.get("lyapunov") or {}
    orbit = v.get("orbit") or {}
    return {"direction": entry.get("direction"), "regime": v["regime"], "period": v.get("period"),
            "symmetry": v.get("symmetry"), "label": verdict_label(v), "rms": entry.get("rms"),
            "confidence": v.get("confidence"), "rule": v.get("rule"),
            "lyapunov_exponent": lyap.get("exponent"), "lyapunov_error": lyap.get("error"),
            "max_multiplier": orbit.get("max_multiplier"),
            "imbalance_relative": (v.get("measures") or {}).get("imbalance_relative"),
            "reasons": list(v.get("reasons") or []),
            "contradictions": list(v.get("contradictions") or [])}


def merge_point_verdicts(entries, rtol: float = RMS_TOLERANCE) -> dict:
    """The attractors that several chains found at one operating point.

    Parameters
    ----------
    entries : list of dict
        One per chain point: ``direction``, ``status``, ``rms`` [SI] and
        ``verdict`` (the stored verdict dict).
    rtol : RMS tolerance of :func:`same_attractor`.

    Returns
    -------
    dict
        ``attractors``: one entry per distinct attractor (chains that agree are
        merged: ``directions`` lists them), each with its own evidence
        (regime, period, symmetry, label, RMS, confidence, deciding rule,
        lambda_1 with its error, max |mu| of a periodic orbit, relative
        imbalance, reasons, contradictions); ``failed``: directions whose
        point failed; ``agree`` (one attractor); ``coexisting`` (two or more
        decided attractors).
    """
    groups: list[list[dict]] = []
    failed = []
    for e in entries:
        if e.get("status") != "ok" or e.get("verdict") is None:
            failed.append(e.get("direction"))
            continue
        for g in groups:
            if same_attractor(g[0], e, rtol):
                g.append(e)
                break
        else:
            groups.append([e])
    attractors = []
    for g in groups:
        ev = _evidence(g[0])
        ev.pop("direction")
        attractors.append({"directions": [e.get("direction") for e in g], **ev,
                           "rms_by_direction": {e.get("direction"): e.get("rms") for e in g}})
    decided = [a for a in attractors if a["regime"] in DECIDED]
    return {"attractors": attractors, "failed": failed, "agree": len(attractors) <= 1,
            "coexisting": len(decided) >= 2}


def coexisting_attractors(points, rtol: float = RMS_TOLERANCE) -> list[dict]:
    """Operating points where the chains disagree, each with its attractors.

    ``points``: records with ``mesh_frequency_hz``, ``torque``, ``direction``,
    ``status``, ``rms`` and ``verdict`` (map points, or sweep points). Returns
    one :func:`merge_point_verdicts` dict (plus ``mesh_frequency_hz``,
    ``torque``) per point with more than one attractor, ordered by torque and
    frequency.
    """
    by_point: dict = {}
    for p in points:
        if p.get("verdict") is None and p.get("status") == "ok":
            continue
        by_point.setdefault((p["torque"], p["mesh_frequency_hz"]), []).append(p)
    out = []
    for (torque, f), entries in sorted(by_point.items()):
        if len(entries) < 2:
            continue
        merged = merge_point_verdicts(entries, rtol)
        if not merged["agree"]:
            out.append({"mesh_frequency_hz": f, "torque": torque, **merged})
    return out


def attractor_text(a: dict, unit: str = "m") -> str:
    """One line of evidence of one attractor (summaries, reports); ``unit`` of the RMS."""
    parts = [f"{'/'.join(map(str, a['directions']))}: {a['label']}"]
    if a.get("rms") is not None:
        parts.append(f"RMS {a['rms']:.4g} {unit}")
    if a.get("lyapunov_exponent") is not None:
        err = a.get("lyapunov_error")
        parts.append(f"lambda_1 = {a['lyapunov_exponent']:.4g}"
                     + ("" if err is None else f" +- {err:.2g}") + " 1/s")
    if a.get("max_multiplier") is not None:
        parts.append(f"max |mu| = {a['max_multiplier']:.4g}")
    parts.append(f"rule {a.get('rule')}, confidence {a.get('confidence') or 0:.2f}")
    return "; ".join(parts)
