"""``gearbif simulate`` and ``gearbif sweep``: JSON keys, files, plots, bad input -> exit 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gearbif import SimulationOptions, load_case, simulate
from gearbif._version import __version__
from gearbif.cli import main as cli_main
from gearbif.io import load_result, read_metadata
from gearbif.model.casefile import loads_case
from gearbif.sweeps import frequency_sweep

CASE = "masoumi2015-rotational"
SHORT = ["--transient", "20", "--periods", "5"]
SRC = Path(__file__).resolve().parents[2] / "src"


@pytest.fixture(autouse=True)
def _no_debug_env(monkeypatch):
    monkeypatch.delenv("GEARBIF_DEBUG", raising=False)


def run_main(capsys, *args):
    status = cli_main.main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


def test_simulate_json_keys_and_values(capsys):
    status, out, err = run_main(capsys, "simulate", CASE, "--mesh-frequency", "1800", *SHORT, "--json")
    assert status == 0, err
    data = json.loads(out)
    for key in ("coordinate", "rms", "peak_to_peak", "status", "counters", "contact_fractions",
                "events", "case", "mesh_frequency_hz", "torque", "gearbif_version"):
        assert key in data
    assert data["coordinate"] == "sun.u" and data["unit"] == "m"
    assert data["case"] == CASE and data["mesh_frequency_hz"] == 1800.0 and data["torque"] == 1130.0
    assert data["gearbif_version"] == __version__ and data["status"] == "ok"
    ref = simulate(CASE, 1800.0, options=SimulationOptions(transient_periods=20, periods=5))
    assert data["rms"] == ref.rms("sun.u")                    # metres, mean removed
    assert data["rms"] == pytest.approx(np.std(ref.coordinate("sun.u")), rel=1e-12)
    assert data["events"] == len(ref.events)
    assert set(data["contact_fractions"]) == set(ref.mesh_names)


def test_simulate_options_reach_the_simulation(capsys):
    status, out, _ = run_main(capsys, "simulate", CASE, "--mesh-frequency", "2500", "--torque", "800",
                              "--transient", "10", "--periods", "3", "--samples-per-period", "40",
                              "--rtol", "1e-7", "--coordinate", "planet2.u", "--json")
    data = json.loads(out)
    assert status == 0 and data["torque"] == 800.0 and data["coordinate"] == "planet2.u"
    assert data["options"]["samples_per_period"] == 40 and data["options"]["rtol"] == 1e-7
    ref = simulate(CASE, 2500.0, torque=800.0, options=SimulationOptions(
        transient_periods=10, periods=3, samples_per_period=40, rtol=1e-7))
    assert data["rms"] == ref.rms("planet2.u")


def test_simulate_out_and_plots(capsys, tmp_path):
    npz, js, png, folder = (tmp_path / "r.npz", tmp_path / "r.json", tmp_path / "o.png",
                            tmp_path / "plots")
    status, out, _ = run_main(capsys, "simulate", CASE, "--mesh-frequency", "1800", *SHORT,
                              "--out", str(npz), "--plot", str(png))
    assert status == 0 and "RMS" in out
    assert out.splitlines()[-1] == f"written: {npz}, {png}"
    r = load_result(npz)
    assert loads_case(read_metadata(npz)["case_toml"]) == load_case(CASE)
    assert r.mesh_frequency_hz == 1800.0 and png.stat().st_size > 10_000
    assert run_main(capsys, "simulate", CASE, "--mesh-frequency", "1800", *SHORT, "--out", str(js),
                    "--plot", str(folder))[0] == 0
    assert json.loads(js.read_text())["rms"] == r.rms()
    status, out, _ = run_main(capsys, "simulate", CASE, "--mesh-frequency", "1800", *SHORT,
                              "--out", str(js), "--json")
    assert status == 0 and json.loads(out)["written"] == [str(js)]
    assert sorted(os.listdir(folder)) == ["overview.png", "phase_portrait.png", "poincare.png",
                                          "spectrum.png", "time_history.png"]


def test_sweep_json_points(capsys):
    status, out, err = run_main(capsys, "sweep", CASE, "--from", "3000", "--to", "3200", "--points",
                                "3", "--direction", "both", *SHORT, "--workers", "1",
                                "--no-progress", "--json")
    assert status == 0, err
    data = json.loads(out)
    pts = data["points"]
    assert [(p["direction"], p["mesh_frequency_hz"]) for p in pts] == [
        ("up", 3000.0), ("up", 3100.0), ("up", 3200.0),
        ("down", 3200.0), ("down", 3100.0), ("down", 3000.0)]
    ref = frequency_sweep(CASE, 3000.0, 3200.0, 3, "both", progress=False,
                          options=SimulationOptions(transient_periods=20, periods=5))
    assert [p["rms"] for p in pts[:3]] == list(ref.branch("up").rms)
    assert [p["rms"] for p in pts[3:]] == list(ref.branch("down").rms)
    assert all(len(p["poincare"]) == 5 for p in pts)
    assert data["coordinate"] == "sun.u" and data["unit"] == "m"


def test_sweep_files_checkpoint_and_table(capsys, tmp_path):
    npz, png, ck = tmp_path / "s.npz", tmp_path / "s.png", tmp_path / "s.ckpt"
    def args_with(periods):
        return ["sweep", CASE, "--from", "3000", "--to", "3100", "--points", "2", "--transient",
                "20", "--periods", periods, "--no-progress", "--checkpoint", str(ck)]

    args = args_with("5")
    status, out, _ = run_main(capsys, *args, "--out", str(npz), "--plot", str(png))
    assert status == 0 and "3100" in out and "2 points computed" in out
    assert load_result(npz).branch("up").mesh_frequency_hz.tolist() == [3000.0, 3100.0]
    assert png.stat().st_size > 10_000
    status, out, _ = run_main(capsys, *args)          # resumed entirely from the checkpoint
    assert status == 0 and "0 points computed, 2 resumed" in out
    status, _, err = run_main(capsys, *args_with("6"))
    assert status == 2 and "different sweep" in err


def test_failed_simulation_reports_writes_nothing_and_exits_3(capsys, tmp_path):
    full = simulate(CASE, 1800.0, options=SimulationOptions(transient_periods=20, periods=5))
    limit = full.counters["steps"] - 30                # stops inside the recorded periods
    npz, png = tmp_path / "r.npz", tmp_path / "o.png"
    status, out, err = run_main(capsys, "simulate", CASE, "--mesh-frequency", "1800", *SHORT,
                                "--max-steps", str(limit), "--out", str(npz), "--plot", str(png))
    assert status == 3
    assert err.count("\n") == 1 and err.startswith(
        "gearbif: failed: simulation: maximum number of steps reached at t = ")
    assert "recorded period" in err and err.rstrip().endswith(f"not written: {npz}, {png}")
    assert not npz.exists() and not png.exists()
    assert "status: maximum number of steps reached" in out and "RMS (mean removed) n/a" in out
    js = tmp_path / "r.json"
    status, out, err = run_main(capsys, "simulate", CASE, "--mesh-frequency", "1800", *SHORT,
                                "--max-steps", str(limit), "--out", str(js), "--json")
    assert status == 3 and err.count("\n") == 1 and "not written" not in err
    data = json.loads(out)
    assert data.pop("written") == [str(js)]            # it says where it wrote
    assert data == json.loads(js.read_text())         # the summary records the failure
    assert data["status"].startswith("maximum number of steps reached at t = ")
    assert data["rms"] is None and data["contact_fractions"] is None
    assert 0 < data["computed_samples"] < data["samples"] == 500
    assert data["options"]["max_steps"] == limit


def test_failed_sweep_points_show_as_failed_and_exit_3(capsys, tmp_path):
    png = tmp_path / "s.png"
    status, out, err = run_main(capsys, "sweep", CASE, "--from", "3000", "--to", "3100",
                                "--points", "2", *SHORT, "--max-steps", "50", "--no-progress",
                                "--plot", str(png))
    assert status == 3 and err.count("\n") == 1
    assert err.startswith("gearbif: failed: sweep: 2 of 2 points failed (first: up point 0: "
                          "maximum number of steps reached at t = ")
    assert err.rstrip().endswith(f"not written: {png}") and not png.exists()
    rows = [ln for ln in out.splitlines() if ln.strip().startswith("up ")]
    assert len(rows) == 2 and all("nan" in r and "in the transient" in r for r in rows)


def test_failed_run_in_a_real_process_exits_3_without_traceback():
    env = dict(os.environ)
    env.pop("GEARBIF_DEBUG", None)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC)] + [p for p in [env.get("PYTHONPATH")] if p])
    proc = subprocess.run([sys.executable, "-m", "gearbif.cli", "simulate", CASE,
                           "--mesh-frequency", "3000", "--transient", "2", "--periods", "2",
                           "--max-steps", "5"], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 3 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("gearbif: failed: simulation: ")


@pytest.mark.parametrize("args, names", [
    (["simulate", CASE, "--mesh-frequency", "-5"], "--mesh-frequency"),
    (["simulate", CASE, "--mesh-frequency", "0"], "--mesh-frequency"),
    (["simulate", CASE, "--mesh-frequency", "nan"], "--mesh-frequency"),
    (["simulate", CASE, "--mesh-frequency", "100", "--periods", "0"], "--periods"),
    (["simulate", CASE, "--mesh-frequency", "100", "--rtol", "2"], "--rtol"),
    (["simulate", CASE, "--mesh-frequency", "100", "--max-steps", "0"], "--max-steps"),
    (["sweep", CASE, "--from", "10", "--to", "20", "--points", "2", "--max-steps", "-1"],
     "--max-steps"),
    (["simulate", CASE, "--mesh-frequency", "100", "--coordinate", "sun.x"], "--coordinate"),
    (["simulate", CASE, "--mesh-frequency", "100", "--coordinate", "bogus"], "--coordinate"),
    (["simulate", "no-such-case", "--mesh-frequency", "100"], "no-such-case"),
    (["sweep", CASE, "--from", "-1", "--to", "10", "--points", "3"], "--from"),
    (["sweep", CASE, "--from", "20", "--to", "10", "--points", "3"], "--from"),
    (["sweep", CASE, "--from", "10", "--to", "10", "--points", "3"], "--from"),
    (["sweep", CASE, "--from", "10", "--to", "20", "--points", "0"], "--points"),
    (["sweep", CASE, "--from", "10", "--to", "20", "--points", "2", "--coordinate", "ring.u"],
     "--coordinate"),
    (["sweep", CASE, "--from", "10", "--to", "20", "--points", "2", "--workers", "0"], "--workers"),
    (["sweep", "no-such-case", "--from", "10", "--to", "20", "--points", "2"], "no-such-case"),
])
def test_bad_input_one_line_exit_2(capsys, args, names):
    status, out, err = run_main(capsys, *args)
    assert status == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("gearbif: error: ") and names in err


def test_usage_errors_exit_2(capsys):
    assert run_main(capsys, "simulate", CASE)[0] == 2                         # missing option
    assert run_main(capsys, "sweep", CASE, "--from", "1", "--to", "2")[0] == 2
    assert run_main(capsys, "sweep", CASE, "--from", "1", "--to", "2", "--points", "2",
                    "--direction", "sideways")[0] == 2


def test_console_entry_point_runs(tmp_path):
    """The real process path (python -m gearbif.cli), once: JSON on stdout, exit 0."""
    env = dict(os.environ)
    env.pop("GEARBIF_DEBUG", None)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC)] + [p for p in [env.get("PYTHONPATH")] if p])
    proc = subprocess.run([sys.executable, "-m", "gearbif.cli", "simulate", CASE,
                           "--mesh-frequency", "3000", "--transient", "2", "--periods", "2",
                           "--json"], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["rms"] > 0


def test_simulate_condensed_prints_the_reduction_and_its_error(cli):
    status, out, err = cli.run("simulate", "masoumi2015-translational", "--mesh-frequency", "3000",
                               "--transient", "100", "--periods", "10", "--condense-above", "1e5",
                               "--compare-full")
    assert status == 0, err
    assert "condensed above 1e+05 Hz: ring.theta" in err
    assert "against the full model at 3000 Hz: RMS differ by at most" in out


@pytest.mark.parametrize("value, words", [("-5", "must be a positive finite frequency"),
                                          ("1e7", "no natural frequency lies above"),
                                          ("5000", "not carried by single coordinates"),
                                          ("0.5", "out of range")])
def test_simulate_refuses_bad_cutoffs(cli, value, words):
    err = cli.refused("simulate", "masoumi2015-translational", "--mesh-frequency", "3000",
                      "--condense-above", value)
    assert "--condense-above" in err and words in err


def test_compare_full_needs_a_condensed_model(cli):
    err = cli.refused("simulate", "masoumi2015-translational", "--mesh-frequency", "3000",
                      "--periods", "2", "--transient", "2", "--compare-full")
    assert "--compare-full" in err


def test_case_check_prints_the_condensation(cli, tmp_path):
    from gearbif.model.casefile import dumps_case

    path = tmp_path / "condensed.toml"
    path.write_text(dumps_case(load_case("masoumi2015-translational").with_(condense_above_hz=3e4)))
    status, out, err = cli.run("case", "check", str(path))
    assert status == 0, err
    assert "condensed above 3e+04 Hz: ring.theta" in out and "carrier.theta" in out
