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


def test_two_workers_give_the_one_process_run(run, tmp_path):
    """With a pool of two workers (the fork server started first, the continuation possibly
    started when the first sweep branch is done, the examples drawn while it runs, the
    report's parts on the workers) the run computes what the one-process run computes."""
    import json

    res1, out1 = run
    opts = RunOptions(band=(1400.0, 2600.0), points=5, transient_periods=40, max_periods=400,
                      record_periods=20, map_points=5, map_torque_factors=(0.5, 1.0),
                      map_transient_periods=40, map_max_periods=400, map_record_periods=20,
                      continuation_steps=2, max_examples=1)
    said = []
    res2 = run_analysis(CASE, tmp_path / "run", workers=2, options=opts, progress=False,
                        log=said.append)
    def timeless(d):     # (the summary's examples carry their seconds)
        return {k: [{a: b for a, b in e.items() if a != "seconds"} for e in v]
                if k == "examples" else v for k, v in d.items()}

    assert not res2.notes and timeless(res2.summary) == timeless(res1.summary)
    s1, s2 = load_result(out1 / "sweep.npz"), load_result(tmp_path / "run" / "sweep.npz")
    for b1, b2 in zip(s1.branches, s2.branches):
        assert b1.verdicts == b2.verdicts and (b1.final_q == b2.final_q).all()
    def strip(d):        # (when and how it ran; the counters' seconds)
        out = {k: v for k, v in d.items() if k not in ("created", "command_line")}
        out["counters"] = {k: v for k, v in d["counters"].items() if not k.endswith("seconds")}
        return out

    br1 = json.loads((out1 / "branch.json").read_text())
    br2 = json.loads((tmp_path / "run" / "branch.json").read_text())
    assert strip(br1) == strip(br2)
    names = sorted(p.name for p in (out1 / "figures").glob("*.png"))
    assert names == sorted(p.name for p in (tmp_path / "run" / "figures").glob("*.png"))
    for name in names:
        assert (out1 / "figures" / name).read_bytes() == \
            (tmp_path / "run" / "figures" / name).read_bytes()
    assert any(m.startswith("continuation: primary resonance") for m in said)


def test_the_continuation_plan_of_unfinished_branches():
    """The continuation started early is the run's only when its plan (peak, start, range) is
    the finished sweep's; a plan needs the up branch's start point."""
    from gearbif.pipeline_continuation import continuation_plan, same_plan
    from gearbif.sweeps.result import SweepBranch

    opts = RunOptions(continuation_steps=3)
    case = load_case(CASE)
    model = build_model(case)
    grid = [1000.0, 1500.0, 2000.0, 2500.0]

    def branch(direction, freqs, rms):
        recs = [{"index": k, "direction": direction, "mesh_frequency_hz": f, "torque": 1.0,
                 "rms": r, "peak_to_peak": 0.0, "mean": 0.0, "poincare": [0.0],
                 "poincare_velocity": [0.0], "separated_fraction": [0.0] * model.n_mesh,
                 "back_fraction": [0.0] * model.n_mesh, "status": "ok", "start": "x",
                 "rhs_evaluations": 0, "steps": 0, "rejected_steps": 0, "events": 0,
                 "seconds": 0.0, "final_q": [1e-6 * (k + 1)] * model.n, "final_v": [0.0] * model.n}
                for k, (f, r) in enumerate(zip(freqs, rms))]
        return SweepBranch.from_records(direction, recs)

    up = branch("up", grid, [1.0, 3.0, 2.0, 1.0])
    down = branch("down", grid[::-1], [1.0, 2.0, 5.0, 1.0])      # its peak at 1500 Hz
    full = continuation_plan([up, down], grid, model, case, "toml", opts, 1000.0, 2500.0)
    assert full[0] == 1500.0 and full[1][1] == 2000.0 and full[1][2] == 1125.0
    assert same_plan(full, full)
    early = continuation_plan([up, branch("down", grid[:1:-1], [1.0, 2.0])], grid, model,
                               case, "toml", opts, 1000.0, 2500.0, complete=False)
    assert early[0] == 1500.0 and same_plan(early, full)          # the up branch's peak
    before_peak = continuation_plan([up, branch("down", grid[:0:-1], [1.0, 2.0, 5.0])], grid,
                                     model, case, "toml", opts, 1000.0, 2500.0, complete=False)
    assert before_peak[0] == 1500.0                                # (5.0 at 1500 Hz: same)
    short_up = branch("up", grid[:2], [1.0, 3.0])                  # no start point at 2000 Hz
    assert continuation_plan([short_up, down], grid, model, case, "toml", opts, 1000.0,
                              2500.0, complete=False) is None
    other = continuation_plan([up, branch("down", grid[::-1], [9.0, 1.0, 1.0, 1.0])], grid,
                               model, case, "toml", opts, 1000.0, 2500.0)
    assert other[0] == 2500.0 and not same_plan(other, full)
