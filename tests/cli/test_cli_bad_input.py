"""Bad input across the CLI ends in one line on stderr and exit status 2 (issue 10).

Sizes beyond what can be held (sweep points, map grids), a continuation whose
start orbit fails, output paths that cannot be written (checked before the run),
usage errors, damaged result and branch files given to ``report``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from gearbif import build_model, load_case
from gearbif.bifurcation import orbit_branch
from gearbif.integrate.result import SimulationOptions
from gearbif.periodic.shooting import ShootingOptions
from gearbif.sweeps.sweep import (BYTES_PER_NUMBER, SWEEP_MEMORY_LIMIT, check_sweep_size,
                                  frequency_sweep_spec, point_numbers, run_branch)

CASE = "masoumi2015-rotational"
SHORT = ["--transient", "2", "--periods", "3"]


# --------------------------------------------------------------------------- sizes
def test_sweep_of_a_billion_points_is_refused_with_the_estimate(cli):
    err = cli.refused("sweep", CASE, "--from", "1500", "--to", "2000", "--points", "1000000000")
    assert err.startswith("gearbif: error: --points: 1000000000 points would hold about ")
    assert "TB of point records in memory" in err and "limit of 2 GB" in err
    assert "use at most" in err


def test_the_largest_allowed_sweep_fits_and_one_more_point_does_not():
    model = build_model(load_case(CASE))
    opts = SimulationOptions(transient_periods=10, periods=50)
    per_point = point_numbers(model, opts, 1) * BYTES_PER_NUMBER
    most = int(SWEEP_MEMORY_LIMIT // per_point)
    check_sweep_size(most, 1, model, opts, 1)
    with pytest.raises(ValueError, match=f"use at most {most} points"):
        check_sweep_size(most + 1, 1, model, opts, 1)
    with pytest.raises(ValueError, match="points: "):   # the API refuses it before any allocation
        frequency_sweep_spec(model, 1500.0, 2000.0, 10 ** 9, options=opts)


def test_sweep_memory_estimate_is_what_the_records_take():
    """BYTES_PER_NUMBER: the records' measured memory (tracemalloc) within the estimate's margin."""
    import tracemalloc

    model = build_model(load_case("masoumi2015-translational"))
    opts = SimulationOptions(transient_periods=2, periods=40)
    spec = frequency_sweep_spec(model, 1500.0, 1600.0, 3, options=opts)
    text = [json.dumps(r) for r in run_branch(spec, "up", model=model)] * 40
    tracemalloc.start()
    records = [json.loads(t) for t in text]
    measured = tracemalloc.get_traced_memory()[0] / len(records)
    tracemalloc.stop()
    estimate = point_numbers(model, opts, 1) * BYTES_PER_NUMBER
    assert len(records[0]["poincare"]) == 40
    # the estimate adds the stacked arrays (8 bytes a number) to the records: above, not far above
    assert measured < estimate < 2.0 * measured, (measured, estimate)


def test_map_grid_of_a_billion_frequencies_is_refused_at_once(cli, tmp_path):
    out = tmp_path / "m"
    err = cli.refused("map", CASE, "--mesh-frequency", "1000:2000:1000000000", "--torque",
                  "1130", "--out", str(out))
    assert "1000000000 frequencies x 1 torques give 2000000000 map points" in err
    assert "more than the limit of 200000" in err and "TB of memory" in err
    assert not out.exists()
    err = cli.refused("map", CASE, "--mesh-frequency", "1000:2000:1000", "--torque", "0:1:101",
                  "--out", str(out))
    assert "give 202000 map points" in err


@pytest.mark.parametrize("spec,message", [
    ("nan:2000:3", "A and B must be finite"), ("1000:inf:3", "A and B must be finite"),
    ("1000:2000:0", "N of A:B:N must be an integer >= 1, got 0"),
    ("1000:2000:-1", "N of A:B:N must be an integer >= 1, got -1"),
    ("1000:2000:1e3", "N of A:B:N must be an integer >= 1, got '1e3'"),
    ("", "expected a range A:B:N"), ("2000:1000:3", "needs A < B"),
    ("0:1000:3", "values must be positive"), ("a:b:3", "A and B of A:B:N must be numbers"),
])
def test_bad_map_ranges(cli, tmp_path, spec, message):
    err = cli.refused("map", CASE, "--mesh-frequency", spec, "--torque", "1130",
                  "--out", str(tmp_path / "m"))
    assert message in err and "--mesh-frequency" in err


# --------------------------------------------------------------------------- continue
def test_continue_whose_start_orbit_fails_without_torque(cli, monkeypatch, tmp_path):
    """It used to raise TypeError formatting options.torque (None): now a report and status 3
    (a numerical failure, not bad input)."""
    real = orbit_branch.gear_periodic_orbit

    def one_newton_step(*args, **kwargs):   # a start orbit that genuinely does not converge
        return real(*args, **{**kwargs, "options": ShootingOptions(max_iter=1),
                              "transient_periods": 0})

    monkeypatch.setattr(orbit_branch, "gear_periodic_orbit", one_newton_step)
    out_json = tmp_path / "c.json"
    status, out, err = cli.run("continue", CASE, "--from", "1800", "--to", "1900",
                           "--no-progress", "--out", str(out_json))
    assert status == 3, err
    assert "T = 1130 N m" in out and "status: start_failed (start orbit not found: " in out
    assert "maximum iterations (1) reached" in out and "no branch: try another --from" in out
    data = json.loads(out_json.read_text())
    assert data["options"]["torque"] == 1130.0 and data["branch"] == []
    status, out, _ = cli.run("continue", CASE, "--from", "1800", "--to", "1900",
                         "--no-progress", "--json")
    assert status == 3 and json.loads(out)["status"] == "start_failed"
    # nothing to draw: the plot and the graph are not written, and it says so
    plot, graph = tmp_path / "b.png", tmp_path / "g.graphml"
    status, out, err = cli.run("continue", CASE, "--from", "1800", "--to", "1900", "--diagram",
                           "--no-progress", "--plot", str(plot), "--graph", str(graph))
    assert status == 3 and err.startswith("gearbif: failed: continue: "), err
    assert f"not written (no branch to draw): {graph}, {plot}" in out
    assert not plot.exists() and not graph.exists()
    # the report shows the failed continuation
    status, _, err = cli.run("report", str(out_json), "--out", str(tmp_path / "r.html"))
    assert status == 0, err
    (branch,) = json.loads((tmp_path / "r.json").read_text())["branches"]
    assert branch["status"] == "start_failed" and branch["branch"] == []


def test_continue_refuses_a_period_it_cannot_integrate(cli):
    err = cli.refused("continue", CASE, "--from", "1800", "--to", "1900",
                  "--period", "1000000000")
    assert "--period: must be at most 1000 mesh periods" in err


# --------------------------------------------------------------------------- output paths
@pytest.mark.parametrize("command", [
    ["simulate", CASE, "--mesh-frequency", "1800", *SHORT],
    ["sweep", CASE, "--from", "1500", "--to", "2000", "--points", "2", *SHORT],
])
@pytest.mark.parametrize("option,value,message", [
    ("--out", "", "--out: needs a file name, got ''"),
    ("--out", "{tmp}", "is a directory, not a file"),
    ("--out", "{tmp}/no/such/x.npz", "does not exist"),
    ("--plot", "", "--plot: needs a"),
])
def test_output_paths_are_checked_before_the_run(cli, tmp_path, command, option, value,
                                                  message):
    err = cli.refused(*command, option, value.format(tmp=tmp_path))
    assert message in err


@pytest.mark.parametrize("args,message", [
    (["sweep", CASE, "--from", "1500", "--to", "2000", "--points", "2", "--plot", "x.txt"],
     "--plot: must name a .png file, got 'x.txt'"),
    (["sweep", CASE, "--from", "1500", "--to", "2000", "--points", "2", "--checkpoint", ""],
     "--checkpoint: needs a file name"),
    (["continue", CASE, "--from", "1800", "--to", "1900", "--graph", "{tmp}/g.json"],
     "is a directory, not a file"),
    (["continue", CASE, "--from", "1800", "--to", "1900", "--out", "{tmp}/nope/c.json"],
     "does not exist"),
    (["modes", CASE, "--plot", ""], "--plot: needs a file name"),
    (["modes", CASE, "--plot", "{tmp}"], "--plot: must name a .png file"),
    (["classify", CASE, "--mesh-frequency", "1800", "--plot", ""], "--plot: needs a folder name"),
    (["simulate", CASE, "--mesh-frequency", "1800", "--plot", "{tmp}/f.txt"],
     "exists and is not a folder"),   # a plot folder that is a file
    (["report", CASE, "--out", ""], "--out: needs a file name"),
    (["report", CASE, "--out", "{tmp}"], "is a directory, not a file"),
])
def test_more_output_paths(cli, tmp_path, args, message):
    (tmp_path / "g.json").mkdir()
    (tmp_path / "f.txt").write_text("a file")
    err = cli.refused(*[a.format(tmp=tmp_path) for a in args])
    assert message in err


# --------------------------------------------------------------------------- usage errors
@pytest.mark.parametrize("args", [
    [], ["nocommand"], ["case"], ["cases", "extra"], ["simulate", CASE, "--mesh-frequency", "abc"],
    ["sweep", CASE, "--from", "1", "--to", "2", "--points", "3", "--method", "nope"],
    ["sweep", CASE, "--from", "1", "--to", "2", "--points", "1e9"],
])
def test_usage_errors_are_one_line(cli, args):
    err = cli.refused(*args)
    assert err.startswith("gearbif") and "error:" in err and "-h')" in err


# --------------------------------------------------------------------------- report inputs
def _continue_json(cli, tmp_path, *extra):
    path = tmp_path / "branch.json"
    status, _, err = cli.run("continue", CASE, "--from", "1800", "--to", "1850", "--max-steps",
                         "6", "--no-progress", "--out", str(path), *extra)
    assert status == 0, err
    return path


def test_report_reads_the_json_of_continue(cli, tmp_path):
    path = _continue_json(cli, tmp_path)
    data = json.loads(path.read_text())
    assert data["format"] == "gearbif.continuation" and data["case_toml"]
    status, out, err = cli.run("report", str(path), "--out", str(tmp_path / "r.html"))
    assert status == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert "Continuation and bifurcations" in doc["sections"]
    (branch,) = doc["branches"]
    assert len(branch["branch"]) == len(data["branch"])
    assert [p["mesh_frequency_hz"] for p in branch["branch"]] == \
        [p["mesh_frequency_hz"] for p in data["branch"]]
    assert doc["case"]["name"] == CASE
    assert len(branch["special_points"]) == len(data["special_points"]) + \
        len(data["other_special_points"])


def _damage_cases(tmp_path, good: dict) -> dict:
    b = json.loads(json.dumps(good))
    b["branch"][0]["mesh_frequency_hz"] = "fast"
    c = json.loads(json.dumps(good))
    c["branch"][1]["stable"] = "yes"
    d = json.loads(json.dumps(good))
    d.pop("branch")
    return {"bad_frequency.json": (b, "field 'branch[0].mesh_frequency_hz' must be a finite "
                                      "number > 0, got 'fast'"),
            "bad_stable.json": (c, "field 'branch[1].stable' must be true or false"),
            "no_branch.json": (d, "field 'branch' is missing")}


def test_report_refuses_damaged_inputs_in_one_line(cli, tmp_path):
    good = json.loads(_continue_json(cli, tmp_path).read_text())
    for name, (doc, message) in _damage_cases(tmp_path, good).items():
        (tmp_path / name).write_text(json.dumps(doc))
        err = cli.refused("report", str(tmp_path / name), "--out", str(tmp_path / "r.html"))
        assert name in err and message in err, err
    cases = {"empty.npz": b"", "garbage.npz": bytes(range(256)) * 4, "empty.json": b"",
             "truncated.json": json.dumps(good).encode()[:200], "list.json": b"[1, 2]",
             "deep.json": b"[" * 100000 + b"]" * 100000}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        err = cli.refused("report", str(tmp_path / name), "--out", str(tmp_path / "r.html"))
        assert name in err
    (tmp_path / "dir.npz").mkdir()
    assert "not a gearbif run or map directory" in cli.refused(
        "report", str(tmp_path / "dir.npz"), "--out", str(tmp_path / "r.html"))
    assert "empty name" in cli.refused("report", "", "--out", str(tmp_path / "r.html"))


def test_report_refuses_a_damaged_npz_result(cli, tmp_path):
    path = tmp_path / "s.npz"
    status, _, err = cli.run("simulate", CASE, "--mesh-frequency", "1800", *SHORT, "--out",
                         str(path))
    assert status == 0, err
    data = path.read_bytes()
    arrays = dict(np.load(path))
    variants = {"truncated.npz": data[: len(data) // 2]}
    flipped = bytearray(data)
    flipped[len(data) // 3: len(data) // 3 + 64] = bytes(64)
    variants["flipped.npz"] = bytes(flipped)
    for name, blob in variants.items():
        (tmp_path / name).write_bytes(blob)
    np.savez(tmp_path / "short.npz", **{**arrays, "q": arrays["q"][:5]})
    np.savez(tmp_path / "no_q.npz", **{k: v for k, v in arrays.items() if k != "q"})
    for name, message in (("truncated.npz", "damaged"), ("flipped.npz", "damaged"),
                          ("short.npz", "array 'q' has shape (5, 4), expected (300, 4)"),
                          ("no_q.npz", "KeyError: 'q'")):
        err = cli.refused("report", str(tmp_path / name), "--out", str(tmp_path / "r.html"))
        assert name in err and message in err, err


# --------------------------------------------------------------------------- classify
def test_classify_needs_a_record_and_a_known_coordinate(cli):
    assert "--record-periods: must be an integer >= 1, got 0" in cli.refused(
        "classify", CASE, "--mesh-frequency", "1800", "--record-periods", "0")
    assert "--coordinate: unknown or locked coordinate 'nope'" in cli.refused(
        "classify", CASE, "--mesh-frequency", "1800", "--coordinate", "nope")


@pytest.mark.parametrize("command", ["lyapunov", "classify"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_lyapunov_and_classify_name_their_torque_option(cli, command, value):
    assert f"--torque: must be a finite number of N m, got {float(value)}" in cli.refused(
        command, CASE, "--mesh-frequency", "1800", f"--torque={value}")


# --------------------------------------------------------------------------- the error line itself
def test_control_characters_are_escaped_in_the_error_line(cli):
    err = cli.refused("modes", "a\x1b[31mred\tx\x07")
    assert "\x1b" not in err and "\t" not in err and "\x07" not in err
    assert "a\\x1b[31mred\\tx\\x07" in err


def test_warnings_before_an_error_are_dropped_and_after_success_one_line(cli, monkeypatch):
    import warnings

    from gearbif.cli import cmd_cases

    real = cmd_cases.run

    def noisy(args, fail):
        warnings.warn("overflow encountered in multiply", RuntimeWarning)
        warnings.warn("overflow encountered in multiply", RuntimeWarning)
        if fail:
            raise ValueError("x: must be finite")
        return real(args)

    monkeypatch.setattr(cmd_cases, "run", lambda args: noisy(args, False))
    status, out, err = cli.run("cases")
    assert status == 0 and out
    assert err == "gearbif: warning: RuntimeWarning: overflow encountered in multiply\n"
    monkeypatch.setattr(cmd_cases, "run", lambda args: noisy(args, True))
    assert cli.refused("cases") == "gearbif: error: x: must be finite\n"


@pytest.mark.parametrize("doc,message", [
    ([1], "not a gearbif run file (not a JSON object)"),
    ({"format": "gearbif.run", "files": [1]}, "field 'files' must be an object"),
    ({"format": "gearbif.run", "files": {"sweep": 5}}, "field 'files.sweep' must be null or a string"),
    ({"format": "gearbif.run", "files": {"examples": [{"nofile": 1}]}},
     "field 'files.examples[0].file' is missing"),
    ({"format": "gearbif.run", "files": {"examples": [{"file": "x.npz", "verdict": "x"}]}},
     "field 'files.examples[0].verdict' must be an object"),
    ({"format": "gearbif.run", "files": {"examples": [{"file": "x.npz", "verdict": {"regime": 1}}]}},
     "field 'files.examples[0].verdict.status' is missing"),
    ({"format": "gearbif.run", "timings": 5}, "field 'timings' must be an object"),
    ({"format": "gearbif.run", "notes": [1]}, "field 'notes[0]' must be a string"),
])
def test_report_refuses_a_damaged_run_folder(cli, tmp_path, doc, message):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "run.json").write_text(json.dumps(doc))
    err = cli.refused("report", str(folder), "--out", str(tmp_path / "r.html"))
    assert "run.json" in err and message in err, err


def test_continue_refuses_a_huge_overlay_sweep_before_continuing(cli, monkeypatch):
    def must_not_run(*args, **kwargs):
        raise AssertionError("the continuation ran before the refusal")

    monkeypatch.setattr(orbit_branch, "gear_periodic_orbit", must_not_run)
    err = cli.refused("continue", CASE, "--from", "1800", "--to", "1900", "--plot", "b.png",
                  "--overlay-sweep", "--sweep-points", "1000000000")
    assert err.startswith("gearbif: error: --sweep-points: 1000000000 points would hold about ")


def test_a_fifo_is_not_written_to_or_read(cli, tmp_path):
    """Opening a FIFO blocks until someone reads it: such paths are refused at once."""
    import os

    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    sweep = ["sweep", CASE, "--from", "1500", "--to", "2000", "--points", "2", *SHORT]
    assert "--checkpoint: " in cli.refused(*sweep, "--checkpoint", str(fifo))
    assert "exists and is not a regular file" in cli.refused(*sweep, "--out", str(fifo))
    assert "not a regular file" in cli.refused("report", str(fifo), "--out",
                                               str(tmp_path / "r.html"))


def test_numbas_first_class_function_notice_is_not_reported(cli, monkeypatch):
    """numba flags the integrator's function pointers as experimental whenever it compiles
    (a cold start): not a warning about the user's run, so not printed."""
    import warnings

    from numba.core.errors import NumbaExperimentalFeatureWarning

    from gearbif.cli import cmd_cases

    real = cmd_cases.run

    def compiling(args):
        warnings.warn("\x1b[1mFirst-class function type feature is experimental\x1b[0m",
                      NumbaExperimentalFeatureWarning)
        warnings.warn("overflow encountered in multiply", RuntimeWarning)
        return real(args)

    monkeypatch.setattr(cmd_cases, "run", compiling)
    status, out, err = cli.run("cases")
    assert status == 0 and out
    assert err == "gearbif: warning: RuntimeWarning: overflow encountered in multiply\n"
