"""``gearbif run``: the map's chains at the case torque are the sweep's branches, computed once.

With the sweep's frequencies and budgets (as ``--quick`` has them), every map
point at the case torque is the sweep's verdict at that point, taken from the
sweep instead of computed again; the other torques are scaled from them.
"""

from __future__ import annotations

import pytest

from gearbif.io import load_result
from gearbif.maps import read_map
from gearbif.model.casefile import dumps_case, load_case
from gearbif.model.gear_model import build_model
from gearbif.pipeline import RunOptions, run_analysis
from gearbif.pipeline_map import map_chains_of_sweep, map_grid
from gearbif.sweeps import frequency_sweep_spec

CASE = "masoumi2015-rotational"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    opts = RunOptions(band=(1400.0, 2600.0), points=5, transient_periods=40, max_periods=400,
                      record_periods=20, map_points=5, map_torque_factors=(0.5, 1.0),
                      map_transient_periods=40, map_max_periods=400, map_record_periods=20,
                      continuation_steps=2, max_examples=1)
    out = tmp_path_factory.mktemp("shared") / "run"
    res = run_analysis(CASE, out, workers=1, options=opts, progress=False)
    return res, out


def test_map_points_at_the_case_torque_are_the_sweeps_verdicts(run):
    res, out = run
    sweep = load_result(out / "sweep.npz")
    case = load_case(CASE)
    m = read_map(out / "map")
    assert m.status == "ok" and len(m.points) == 2 * 2 * 5
    row = [p for p in m.points if p["torque"] == case.sun_torque]
    assert len(row) == 10
    for p in row:
        assert p["cost"]["computed_by"] == "sweep"
        branch = sweep.branch(p["direction"])
        i = list(branch.mesh_frequency_hz).index(p["mesh_frequency_hz"])
        assert p["verdict"] == branch.verdicts[i]
        assert p["final_state"]["q"] == list(branch.final_q[i])
    # the half torque: scaled from them (the response is torque-proportional here)
    assert all(p["scaled_from_torque"] == case.sun_torque
               for p in m.points if p["torque"] != case.sun_torque)
    assert not res.notes


def _shared(opts, case_name="masoumi2015-translational"):
    case = load_case(case_name)
    model = build_model(case)
    lo, hi = 1000.0, 9000.0
    spec = frequency_sweep_spec(case, lo, hi, opts.points, direction="both",
                                verdict=opts.verdict_options())
    grid = map_grid(case, opts, lo, hi, [])
    return map_chains_of_sweep(case, dumps_case(case), model, opts, spec, grid)


def test_quick_runs_share_the_map_chains_and_full_runs_scale_them():
    quick = RunOptions.quick()
    assert quick.map_points == quick.points
    assert quick.verdict_options(map_=True) == quick.verdict_options()
    assert RunOptions.quick(points=9).map_points == 9
    assert _shared(quick) is not None
    # the full job maps 0.5, 1 and 1.5 times the torque: the case torque is scaled from 1.5
    assert _shared(RunOptions()) is None
    # other frequencies or budgets than the sweep's: nothing shared
    assert _shared(RunOptions.quick(map_points=9)) is None
    assert _shared(RunOptions.quick(map_max_periods=1000)) is None
