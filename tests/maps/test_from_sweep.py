"""Map points given by a sweep: the map's chains at the sweep's torque computed once.

A frequency sweep with verdicts (rotational case, 4 frequencies, both
directions, small budgets) runs once with a :class:`SweepMapPoints` riding
along. The map of the same frequencies at the sweep's torque must then be,
in every deterministic field, the map computed from scratch, with its points
taken from the sweep (``given``) instead of computed; a given point whose start
state is not the chain's own is not used, and the map computes it.
"""

from __future__ import annotations

import numpy as np
import pytest

from gearbif.analysis.verdict import VerdictOptions, classify_operating_point
from gearbif.maps import MapGrid, MapOptions, SweepMapPoints, compute_map, deterministic_fields
from gearbif.maps.from_sweep import same_start
from gearbif.model.casefile import dumps_case, load_case
from gearbif.sweeps import frequency_sweep_spec, run_sweep
from gearbif.sweeps.verdicts import Keepers, RepresentativeResponses

CASE = "masoumi2015-rotational"
FREQS = (1000.0, 1500.0, 2000.0, 2500.0)
VERDICT = VerdictOptions(transient_periods=60, max_periods=400, record_periods=20)


@pytest.fixture(scope="module")
def case():
    return load_case(CASE)


@pytest.fixture(scope="module")
def swept(case):
    """(sweep result, keeper with the map points of its verdicts)."""
    keeper = SweepMapPoints(dumps_case(case), case.sun_torque, FREQS)
    spec = frequency_sweep_spec(case, FREQS[0], FREQS[-1], len(FREQS), direction="both",
                                verdict=VERDICT)
    assert tuple(spec.values) == FREQS
    sweep = run_sweep(spec, progress=False, keep=Keepers(RepresentativeResponses(), keeper))
    return sweep, keeper


def _grid(case, torques):
    spec = ",".join(f"{t:g}" for t in torques)
    return MapGrid(FREQS, tuple(torques), "1000:2500:4", spec, "hz", None)


def _fields(result):
    return {(p["torque_index"], p["direction"], p["frequency_index"]): deterministic_fields(p)
            for p in result.points}


@pytest.fixture(scope="module")
def reference(case, tmp_path_factory):
    """The map at the sweep's torque computed from scratch."""
    out = tmp_path_factory.mktemp("from_sweep") / "reference"
    res = compute_map(case, _grid(case, [case.sun_torque]), MapOptions(verdict=VERDICT), out,
                      workers=0, progress=False)
    assert res.status == "ok" and res.counters["computed"] == 2 * len(FREQS)
    return res


def test_the_sweep_keeps_a_map_point_of_every_verdict_on_the_row(swept):
    sweep, keeper = swept
    assert len(keeper) == 2 * len(FREQS)
    assert sorted(keeper.points) == sorted((d, i) for d in ("up", "down") for i in range(4))
    # the first point of each branch starts from the static equilibrium, the others not
    assert keeper.points[("up", 0)][0] is None and keeper.points[("down", 3)][0] is None
    assert keeper.points[("up", 1)][0] is not None
    # the map point carries the sweep's verdict of that point
    for branch in sweep.branches:
        for f, verdict in zip(branch.mesh_frequency_hz, branch.verdicts):
            point = keeper.points[(branch.direction, FREQS.index(float(f)))][1]
            assert point["verdict"] == verdict
            assert point["cost"]["computed_by"] == "sweep"


def test_given_points_make_the_map_computed_from_scratch(case, swept, reference, tmp_path):
    _, keeper = swept
    res = compute_map(case, _grid(case, [case.sun_torque]), MapOptions(verdict=VERDICT),
                      tmp_path / "map", workers=0, progress=False, given=keeper.given(0))
    assert res.counters["given"] == 2 * len(FREQS) and res.counters["computed"] == 0
    assert _fields(res) == _fields(reference)
    assert all(p["cost"]["computed_by"] == "sweep" for p in res.points)


def test_a_given_point_with_another_start_is_computed(case, swept, reference, tmp_path):
    _, keeper = swept
    given = keeper.given(0)
    start, point = given[(0, "up", 2)]
    q = list(start["q"])
    q[0] = float(np.nextafter(q[0], np.inf))       # one ulp: not the chain's start
    given[(0, "up", 2)] = ({"q": q, "v": start["v"]}, point)
    given[(0, "down", 3)] = (start, given[(0, "down", 3)][1])   # the first point: equilibrium
    res = compute_map(case, _grid(case, [case.sun_torque]), MapOptions(verdict=VERDICT),
                      tmp_path / "map", workers=0, progress=False, given=given)
    assert res.counters["computed"] == 2 and res.counters["given"] == 2 * len(FREQS) - 2
    assert _fields(res) == _fields(reference)
    computed = {(p["direction"], p["frequency_index"]) for p in res.points
                if p["cost"].get("computed_by") != "sweep"}
    assert computed == {("up", 2), ("down", 3)}


def test_other_torques_of_the_map_are_scaled_from_the_given_row(case, swept, tmp_path):
    _, keeper = swept
    torques = [0.5 * case.sun_torque, case.sun_torque]
    res = compute_map(case, _grid(case, torques), MapOptions(verdict=VERDICT), tmp_path / "map",
                      workers=0, progress=False, given=keeper.given(1))
    assert res.status == "ok"
    assert res.counters["given"] == 2 * len(FREQS)
    assert res.counters["computed"] + res.counters["torque_scaling"]["scaled_points"] \
        == 2 * len(FREQS)


def test_the_keeper_keeps_only_points_at_their_place_on_its_row(case):
    verdict = classify_operating_point(case, 1500.0, options=VERDICT)
    row = SweepMapPoints(dumps_case(case), case.sun_torque, FREQS)
    others = [SweepMapPoints(row.case_toml, 0.5 * case.sun_torque, FREQS),   # another torque
              SweepMapPoints(row.case_toml, case.sun_torque, FREQS[::2])]   # 1500 Hz not on it
    for keeper in [row] + others:
        keeper.offer({"index": 2, "direction": "up"}, None, verdict=verdict)  # not its place
        keeper.offer({"index": 1, "direction": "up"}, None, verdict=None)     # no verdict
    assert all(len(k) == 0 for k in [row] + others)
    for keeper in [row] + others:
        keeper.offer({"index": 1, "direction": "up", "seconds": 0.5}, None, verdict=verdict)
    assert len(row) == 1 and all(len(k) == 0 for k in others)
    start, point = row.points[("up", 1)]
    assert start is None and point["start"] == "equilibrium"
    assert point["regime"] == verdict.regime and point["mesh_frequency_hz"] == 1500.0
    # as compute_point gives it from the same start (everything but the cost)
    from gearbif.maps import compute_point
    again = compute_point(row.case_toml, 1500.0, case.sun_torque, None, MapOptions(verdict=VERDICT))
    assert deterministic_fields(point) == deterministic_fields(again)


def test_same_start_is_exact():
    a = {"q": [1.0, 2.0], "v": [0.0, -1.0]}
    assert same_start(None, None)
    assert not same_start(None, a) and not same_start(a, None)
    assert same_start(a, {"q": [1.0, 2.0], "v": [0.0, -1.0]})
    assert not same_start(a, {"q": [1.0, float(np.nextafter(2.0, 3.0))], "v": [0.0, -1.0]})
