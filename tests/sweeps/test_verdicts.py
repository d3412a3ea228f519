"""Stored verdicts: the checks of a stored verdict and the merging of the chains' verdicts at a point.

The merge rule (docs in :mod:`gearbif.sweeps.verdicts`): two chain points are
the same attractor when regime, period and symmetry agree and, for periodic
orbits, the RMS differs by at most 5 % of the larger; chaotic or quasiperiodic
verdicts are two attractors only when their exponents differ beyond three
combined standard errors (a finite record's RMS of an irregular response is no
evidence); a failed point is no attractor; two or more decided attractors are
coexisting.
"""

from __future__ import annotations

import pytest

from gearbif.sweeps.fields import FieldError
from gearbif.sweeps.verdicts import (check_verdict, coexisting_attractors, merge_point_verdicts,
                                     same_attractor, verdict_label)


def verdict(regime="periodic", period=1, symmetry="symmetric", lam=-50.0, reasons=("r",)):
    return {"status": "ok", "regime": regime, "period": period if regime == "periodic" else None,
            "symmetry": symmetry, "confidence": 1.0 if regime == "periodic" else 0.0,
            "rule": {"periodic": "P", "chaotic": "C"}.get(regime, "U"), "reasons": list(reasons),
            "contradictions": [], "lyapunov": {"exponent": lam, "error": 5.0, "periods": 100,
                                               "per_period": lam / 1e3, "error_per_period": 5e-3},
            "orbit": {"max_multiplier": 0.9} if regime == "periodic" else None,
            "unstable_orbits": [], "section": None, "measures": {"imbalance_relative": 0.0},
            "budget": {"evidence_periods": 100}}


def point(direction, rms, status="ok", f=2000.0, torque=1130.0, **kw):
    return {"direction": direction, "rms": rms, "status": status, "mesh_frequency_hz": f,
            "torque": torque, "verdict": verdict(**kw)}


def test_same_regime_within_five_percent_is_one_attractor():
    merged = merge_point_verdicts([point("up", 1.00e-5), point("down", 1.04e-5)])
    assert merged["agree"] and not merged["coexisting"]
    (a,) = merged["attractors"]
    assert a["directions"] == ["up", "down"] and a["rms_by_direction"] == {"up": 1e-5, "down": 1.04e-5}


def test_the_five_percent_limit_is_relative_to_the_larger_rms():
    # 1.0 vs 1.0526...: 5 % of the larger is 0.0526..., just inside; 1.06 is outside
    assert same_attractor(point("up", 1.0), point("down", 1.0 / 0.95 - 1e-12))
    assert not same_attractor(point("up", 1.0), point("down", 1.06))
    assert same_attractor(point("up", 0.0), point("down", 0.0))


def test_different_rms_period_or_symmetry_are_coexisting_attractors_each_with_its_evidence():
    for other in (point("down", 2.0e-5), point("down", 1.0e-5, period=2),
                  point("down", 1.0e-5, symmetry="symmetry broken"),
                  point("down", 1.0e-5, regime="chaotic", lam=120.0)):
        merged = merge_point_verdicts([point("up", 1.0e-5), other])
        assert not merged["agree"] and merged["coexisting"]
        up, down = merged["attractors"]
        assert up["directions"] == ["up"] and down["directions"] == ["down"]
        assert down["label"] == verdict_label(other["verdict"])
        assert down["rms"] == other["rms"] and down["reasons"] == ["r"]
        assert down["lyapunov_exponent"] == other["verdict"]["lyapunov"]["exponent"]


def test_chaotic_verdicts_are_told_apart_by_their_exponents_not_by_their_rms():
    # RMS 30 % apart, exponents 10 +- 7.1 apart (within 3 sigma): one attractor
    a = point("up", 1.0e-5, regime="chaotic", lam=100.0)
    b = point("down", 1.3e-5, regime="chaotic", lam=110.0)
    merged = merge_point_verdicts([a, b])
    assert merged["agree"] and not merged["coexisting"]
    assert merged["attractors"][0]["rms_by_direction"] == {"up": 1.0e-5, "down": 1.3e-5}
    # the same RMS, exponents 50 apart (beyond 3 * 7.07): two coexisting attractors
    c = point("down", 1.0e-5, regime="chaotic", lam=150.0)
    merged = merge_point_verdicts([a, c])
    assert merged["coexisting"] and len(merged["attractors"]) == 2
    # the boundary: 3 sqrt(5^2 + 5^2) = 21.21...
    assert same_attractor(a, point("down", 1e-5, regime="chaotic", lam=121.2))
    assert not same_attractor(a, point("down", 1e-5, regime="chaotic", lam=121.3))
    # tori: lambda_1 = 0 for both, whatever the RMS; no exponent: nothing tells them apart
    q1, q2 = (point(d, r, regime="quasiperiodic", lam=0.5) for d, r in (("up", 1e-5), ("down", 2e-5)))
    assert same_attractor(q1, q2)
    bare = point("down", 3e-5, regime="chaotic")
    bare["verdict"]["lyapunov"] = None
    assert same_attractor(a, bare)


def test_an_undetermined_chain_disagrees_but_is_not_a_coexisting_attractor():
    merged = merge_point_verdicts([point("up", 1e-5), point("down", 1e-5, regime="undetermined",
                                                           reasons=("sign not resolved",))])
    assert not merged["agree"] and not merged["coexisting"]
    assert merged["attractors"][1]["reasons"] == ["sign not resolved"]


def test_a_failed_point_is_no_attractor():
    merged = merge_point_verdicts([point("up", 1e-5), point("down", None, status="failed: x")])
    assert merged["agree"] and merged["failed"] == ["down"] and len(merged["attractors"]) == 1


def test_coexisting_attractors_of_a_map_groups_by_operating_point():
    pts = [point("up", 1e-5, f=1000.0), point("down", 1e-5, f=1000.0),        # agree
           point("up", 1e-5, f=2000.0), point("down", 3e-5, f=2000.0),        # coexisting
           point("up", 1e-5, f=2000.0, torque=500.0), point("down", 1e-5, f=2000.0, torque=500.0)]
    (c,) = coexisting_attractors(pts)
    assert (c["mesh_frequency_hz"], c["torque"]) == (2000.0, 1130.0) and c["coexisting"]
    plain = [{k: v for k, v in p.items() if k != "verdict"} for p in pts]
    assert coexisting_attractors(plain) == []          # a plain sweep carries no regime


@pytest.mark.parametrize("change, message", [
    (lambda v: v.update(regime="chaos"), "field 'verdict.regime' must be one of"),
    (lambda v: v.update(period=None), "must be an integer >= 1 for a periodic verdict"),
    (lambda v: v.update(regime="chaotic"), "field 'verdict.period' must be null for a chaotic"),
    (lambda v: v.update(confidence=1.5), "field 'verdict.confidence' must be a finite number in"),
    (lambda v: v.update(symmetry="round"), "field 'verdict.symmetry' must be one of"),
    (lambda v: v.update(regime="undetermined", period=None, reasons=[]),
     "field 'verdict.reasons' must say why the verdict is undetermined"),
    (lambda v: v["lyapunov"].update(periods=1.5), "field 'verdict.lyapunov.periods'"),
    (lambda v: v["budget"].update(evidence_periods="many"), "field 'verdict.budget.evidence_periods'"),
    (lambda v: v.pop("reasons"), "field 'verdict.reasons' is missing"),
])
def test_a_damaged_verdict_is_refused_naming_the_field(change, message):
    v = verdict()
    check_verdict(verdict())
    change(v)
    with pytest.raises(FieldError) as err:
        check_verdict(v)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_representative_responses_keep_the_first_largest_rms_per_branch_and_verdict():
    """What gearbif run shows as examples: per distinct verdict the first point of largest RMS
    over the branches in order; the keeper holds it whichever branch it is on."""
    from gearbif.sweeps.verdicts import RepresentativeResponses

    def rec(direction, index, rms, status="ok", **kw):
        return {**point(direction, rms, status, **kw), "index": index}

    up, down = RepresentativeResponses(), RepresentativeResponses()
    for i, (rms, kw) in enumerate([(1.0, {}), (3.0, {}), (3.0, {}), (2.0, {"regime": "chaotic"}),
                                   (9.0, {"status": "failed"}), (float("nan"), {})]):
        status = kw.pop("status", "ok")
        up.offer(rec("up", i, rms, status, **kw), f"up{i}")
    for i, rms in enumerate([3.0, 5.0]):
        down.offer(rec("down", i, rms, regime="chaotic"), f"down{i}")
    up.offer(rec("up", 9, 8.0), None)           # no response (a failed record): nothing kept
    kept = RepresentativeResponses()
    kept.update(up)
    kept.update(down)
    assert kept.get("up", 1) == "up1"           # period 1: 3.0 first at index 1, not 2
    assert kept.get("up", 2) is None and kept.get("up", 4) is None and kept.get("up", 5) is None
    assert kept.get("up", 3) == "up3" and kept.get("down", 1) == "down1"   # chaotic, per branch
    assert kept.get("down", 0) is None and len(kept) == 3
