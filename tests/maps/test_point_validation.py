"""Map stores with damaged point files, directories for files, refused maps: one line, exit 2.

A small real map (rotational case, 2 frequencies x 2 torques, the lower torque
scaled from the higher, a verdict at every point) is computed once; each test damages a copy
of it the way an outside edit would and checks that the store is refused with
one line naming the file and the field, before anything is computed.
"""

from __future__ import annotations

import json
import math
import shutil

import pytest

from gearbif.analysis.verdict import VerdictOptions
from gearbif.maps import MapGrid, MapOptions, compute_map, read_map
from gearbif.maps.point_file import check_point_record
from gearbif.maps.store import StoreError, load_points, point_filename
from gearbif.model.casefile import load_case
from gearbif.sweeps.fields import FieldError

CASE = "masoumi2015-rotational"
OPTS = MapOptions(verdict=VerdictOptions(transient_periods=20, record_periods=10))


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    case = load_case(CASE)
    grid = MapGrid.from_specs(case, mesh_frequency="1500:1800:2", torque="800:1130:2")
    out = tmp_path_factory.mktemp("valid") / "map"
    res = compute_map(case, grid, OPTS, out, workers=0, progress=False)
    assert res.status == "ok" and len(res.points) == 8
    assert any(p["scaled_from_torque"] is not None for p in res.points)   # scaled points too
    assert all(p["verdict"]["lyapunov"] is not None for p in res.points)
    return out


@pytest.fixture
def store(finished, tmp_path):
    out = tmp_path / "map"
    shutil.copytree(finished, out)
    (out / "lock").unlink(missing_ok=True)
    return out


def edit_point(store, name, change, allow_nan=False):
    path = store / "points" / name
    rec = json.loads(path.read_text())
    change(rec)
    path.write_text(json.dumps(rec, allow_nan=allow_nan))
    return path


def set_path(rec, dotted, value):
    *head, last = dotted.split(".")
    for key in head:
        rec = rec[key]
    rec[last] = value


def snapshot(store):
    return {p.name: p.read_bytes() for p in sorted((store / "points").iterdir())}


def test_a_valid_store_loads_and_resumes(store, cli):
    """No false alarm: every real record (computed and scaled) passes every check."""
    for rec in load_points(store, 4, None).values():
        assert rec["format"] == "gearbif-map-point"
    status, out, err = cli.run("map", "--out", str(store), "--resume", "--json")
    assert status == 0, err
    assert json.loads(out)["counters"]["computed"] == 0


DAMAGE = [   # (field, value written, what the message says)
    ("rms", math.nan, "field 'rms' must be a finite number or null, got NaN"),
    ("rms", "big", "field 'rms' must be a finite number >= 0, got 'big'"),
    ("rms", -1e-6, "field 'rms' must be a finite number >= 0, got -1e-06"),
    ("rms", math.inf, "field 'rms' must be a finite number or null, got Infinity"),
    ("regime", 5, "field 'regime' must be one of 'periodic'"),
    ("regime", "chaos", "field 'regime' must be one of"),
    ("regime", "chaotic", "field 'regime' must equal verdict.regime ('periodic'), got 'chaotic'"),
    ("period", 0, "field 'period' must be null or an integer >= 1, got 0"),
    ("symmetry", "round", "field 'symmetry' must be one of 'symmetric'"),
    ("format_version", 1, "field 'format_version' must be 2 (a point of an earlier gearbif"),
    ("verdict", None, "field 'verdict' must be an object, got None"),
    ("verdict.regime", "chaos", "field 'verdict.regime' must be one of"),
    ("verdict.confidence", 2.0, "field 'verdict.confidence' must be a finite number in [0, 1]"),
    ("verdict.reasons", "because", "field 'verdict.reasons' must be a list"),
    ("final_state", "oops", "field 'final_state' must be null or an object, got 'oops'"),
    ("final_state.q", [0.0], "field 'final_state.q' must have 4 entries, got 1"),
    ("final_state.v", "x", "field 'final_state.v' must be a list, got 'x'"),
    ("final_state.q", [0.0, 0.0, None, 0.0], "field 'final_state.q[2]' must be a finite number"),
    ("contact_loss_overall", 2.0, "field 'contact_loss_overall' must be a finite number in [0, 1], got 2.0"),
    ("contact.sun-planet1.drive", "yes", "field 'contact.sun-planet1.drive'"),
    ("verdict.lyapunov.exponent", "fast",
     "field 'verdict.lyapunov.exponent' must be null or a finite number"),
    ("verdict.lyapunov.periods", 2.5, "field 'verdict.lyapunov.periods' must be an integer >= 0"),
    ("verdict.budget.periods", "all", "field 'verdict.budget.periods' must be null or a finite"),
    ("imbalance.sun_rms", -3.0, "field 'imbalance.sun_rms'"),
    ("mesh_frequency_hz", "1500", "field 'mesh_frequency_hz' must be a finite number > 0"),
    ("torque", True, "field 'torque' must be a finite number, got True"),
    ("status", "", "field 'status' must be 'ok' or a failure text"),
    ("status", None, "field 'status' must be a string, got None"),
    ("start", "middle", "field 'start' must be one of 'equilibrium', 'previous'"),
    ("notes", "none", "field 'notes' must be a list, got 'none'"),
    ("format", "other", "field 'format' must be one of 'gearbif-map-point'"),
    ("cost", [], "field 'cost' must be an object"),
    ("verdict.period", 97, "field 'period' must equal verdict.period (97), got 1"),
    ("deflection_margin.sun-planet1", "wide", "field 'deflection_margin.sun-planet1'"),
]


@pytest.mark.parametrize("field,value,message", DAMAGE, ids=[f"{d[0]}={d[1]!r}" for d in DAMAGE])
def test_damaged_field_is_refused_naming_file_and_field(store, cli, field, value, message):
    name = point_filename(1, "up", 1)
    edit_point(store, name, lambda r: set_path(r, field, value), allow_nan=True)
    before = snapshot(store)
    status, out, err = cli.run("map", "--out", str(store), "--resume", "--json")
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("gearbif: error: store ")
    assert name in err and message in err, err
    assert snapshot(store) == before          # nothing computed, nothing written
    with pytest.raises(StoreError, match="delete it"):  # the report's reader refuses it too
        read_map(store)


def test_missing_field_is_refused(store, cli):
    name = point_filename(0, "down", 0)
    edit_point(store, name, lambda r: r.pop("final_state"))
    status, _, err = cli.run("map", "--out", str(store), "--resume")
    assert status == 2 and f"{name} is damaged: field 'final_state' is missing" in err


def test_wrong_chain_position_is_refused(store, cli):
    name = point_filename(0, "down", 0)          # the second point of the down sweep
    edit_point(store, name, lambda r: r.update(chain_position=0, start="equilibrium"))
    status, _, err = cli.run("map", "--out", str(store), "--resume")
    assert status == 2 and "field 'chain_position' must be 1" in err and name in err


def test_a_record_that_is_not_an_object_is_refused(store, cli):
    path = store / "points" / point_filename(0, "up", 0)
    path.write_text("[1, 2, 3]")
    status, _, err = cli.run("map", "--out", str(store), "--resume")
    assert status == 2 and "must be a JSON object, got a list of 3" in err


def test_directory_where_a_point_file_should_be(store, cli):
    """Refused as such (it used to be taken for an unfinished point, then 'already finished')."""
    name = point_filename(0, "up", 1)
    (store / "points" / name).unlink()           # the last point of that sweep ...
    (store / "points" / name).mkdir()            # ... replaced by a directory
    status, out, err = cli.run("map", "--out", str(store), "--resume")
    assert status == 2 and err.count("\n") == 1
    assert f"point file {name} is a directory" in err and "already finished" not in err


def test_check_point_record_knows_the_case(store):
    rec = json.loads((store / "points" / point_filename(0, "up", 0)).read_text())
    check_point_record(dict(rec), 4, list(rec["contact"]))
    with pytest.raises(FieldError, match="must name the meshes a, b"):
        check_point_record(dict(rec), 4, ["a", "b"])
    with pytest.raises(FieldError, match="final_state.q' must have 5 entries"):
        check_point_record(dict(rec), 5, None)


def test_damaged_manifest_is_one_line(store, cli):
    manifest = json.loads((store / "manifest.json").read_text())
    del manifest["case_toml"]
    (store / "manifest.json").write_text(json.dumps(manifest))
    status, _, err = cli.run("map", "--out", str(store), "--resume")
    assert status == 2 and err.count("\n") == 1
    assert "manifest.json is damaged: field 'case_toml' is missing" in err


def test_refused_map_leaves_no_store_and_the_corrected_command_runs(tmp_path, cli):
    """--torque 5000 lies beyond the stiffness table: refused before manifest.json is written."""
    out = tmp_path / "m"
    common = ["map", "example-load-dependent", "--mesh-frequency", "1500:1600:2", "--out", str(out),
              "--transient", "2", "--periods", "3", "--max-periods", "100", "--workers", "1",
              "--no-progress"]
    status, _, err = cli.run(*common, "--torque", "5000")
    assert status == 2 and err.count("\n") == 1
    assert "torque 5000 N·m outside the table range [200, 1500]" in err
    assert not out.exists()
    status, _, err = cli.run(*common, "--torque", "1000")
    assert status == 0, err
    assert len(list((out / "points").glob("*.json"))) == 4


def test_refused_torque_in_an_existing_directory_leaves_it_empty(tmp_path, cli):
    out = tmp_path / "m"
    out.mkdir()
    status, _, err = cli.run("map", "example-load-dependent", "--mesh-frequency", "1500",
                         "--torque", "100:1000:2", "--out", str(out), "--workers", "1")
    assert status == 2 and "torque 100 N·m outside the table range" in err
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("key,value,message", [
    ("verdict.rtol", "x", "options.verdict.rtol' must be a finite number, got 'x'"),
    ("verdict.record_periods", 2.5, "options.verdict.record_periods' must be an integer, got 2.5"),
    ("verdict.thresholds.n_sigma", [], "options.verdict.thresholds.n_sigma' must be a finite"),
    ("verdict.budget", 9, "options.verdict' has unknown option(s) budget"),
    ("verdict", [], "options.verdict' must be an object"),
    ("torque_scaling", "yes", "options.torque_scaling' must be true or false"),
])
def test_damaged_manifest_options(store, cli, key, value, message):
    manifest = json.loads((store / "manifest.json").read_text())
    set_path(manifest["options"], key, value)
    (store / "manifest.json").write_text(json.dumps(manifest))
    status, _, err = cli.run("map", "--out", str(store), "--resume")
    assert status == 2 and err.count("\n") == 1 and message in err, err


def test_points_that_is_a_file(store, cli):
    shutil.rmtree(store / "points")
    (store / "points").write_text("not a directory")
    status, _, err = cli.run("map", "--out", str(store), "--resume")
    assert status == 2 and "points is not a directory" in err
