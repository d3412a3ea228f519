"""Bad case files and options through the command line: one line on stderr, exit status 2."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w

from gearbif.model.casefile import builtin_case_path

ROT = "masoumi2015-rotational"
TRANS = "masoumi2015-translational"
SRC = Path(__file__).resolve().parents[2] / "src"


def refused(cli, *args) -> str:
    """The message of a command refused with one line ``gearbif: error: ...`` and status 2."""
    err = cli.refused(*args)
    assert err.startswith("gearbif: error: "), err
    return err[len("gearbif: error: "):].rstrip("\n")


def case_file(tmp_path, change, name=ROT) -> str:
    data = copy.deepcopy(tomllib.loads(builtin_case_path(name).read_text()))
    change(data)
    path = tmp_path / "bad.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    return str(path)


def _planets(data):
    data["gearbox"] = {"planets": 100_000}
    for mesh in data["meshes"].values():
        mesh.pop("phase")
    data.pop("constraints")


FILE_CASES = {
    "base_radius": (lambda d: d["bodies"]["sun"].update(base_radius=1e300),
                    "bodies.sun.base_radius: out of range, got 1e+300 m"),
    "mean_stiffness": (lambda d: d["meshes"]["sun_planet"].update(mean_stiffness=1e300),
                       "meshes.sun_planet.mean_stiffness: out of range, got 1e+300 N/m"),
    "sun_torque": (lambda d: d["load"].update(sun_torque=1e300),
                   "load.sun_torque: out of range, got 1e+300 N m"),
    "negative_k": (lambda d: d["meshes"]["sun_planet"].update(cos=[-7e8, 0, 0, 0, 0],
                                                              sin=[0.0] * 5),
                   "meshes.sun_planet: the mesh stiffness must stay positive over the mesh "
                   "cycle, got a minimum of -8.03e+07 N/m"),
    "planets": (_planets, "gearbox.planets: too many planets, got 100000 (allowed at most 100; "
                          "the model's matrices alone would need about 11.5 TB)"),
    "name": (lambda d: d.update(name="x\x1b[2J\x07"),
             "name: must hold printable characters only, got 'x\\x1b[2J\\x07'"),
}


@pytest.mark.parametrize("command", [["case", "check"], ["modes"], ["case", "show"]])
@pytest.mark.parametrize("which", sorted(FILE_CASES))
def test_bad_case_files_are_refused_by_every_command(tmp_path, cli, command, which):
    change, expected = FILE_CASES[which]
    path = case_file(tmp_path, change)
    assert refused(cli, *command, path).startswith(f"{path}: {expected}")


def test_deep_nesting_is_refused(tmp_path, cli):
    path = tmp_path / "deep.toml"
    path.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    assert refused(cli, "case", "check", str(path)) == (
        f"{path}: arrays or inline tables nested too deeply, got 5000 levels at line 1 "
        f"(allowed at most 32)")


@pytest.mark.parametrize("args, expected", [
    (["--mesh-frequency", "1e-300"], "--mesh-frequency: too low for this model, got 1e-300 Hz "
                                     "(allowed 0.4393 to 4.393e+07 Hz"),
    (["--mesh-frequency", "1e-3"], "--mesh-frequency: too low for this model, got 0.001 Hz"),
    (["--mesh-frequency", "1e300"], "--mesh-frequency: too high for this model, got 1e+300 Hz"),
    (["--mesh-frequency", "1800", "--torque", "1e300"],
     "--torque: out of range, got 1e+300 N m (allowed 0 to 1e+09 N m)"),
    (["--mesh-frequency", "1800", "--torque", "-500"],
     "--torque: must be >= 0 N m, got -500 (reverse drive is not supported"),
    (["--mesh-frequency", "1800", "--torque", "1e9"], "--torque: the static displacement of "),
    (["--mesh-frequency", "1800", "--rtol", "1e-20"],
     "--rtol: below what double precision can deliver, got 1e-20 (allowed 2.2e-14 <= rtol < 1"),
    (["--mesh-frequency", "1800", "--periods", "1000000000"],
     "options.periods x options.samples_per_period: too many recorded samples, got "
     "1000000000 x 100 = 1e+11 (allowed at most 1e+07"),
    (["--mesh-frequency", "1800", "--samples-per-period", "1000000000"],
     "options.periods x options.samples_per_period: too many recorded samples, got "
     "50 x 1000000000 = 5e+10"),
])
def test_simulate_refuses_what_cannot_be_computed(cli, args, expected):
    assert refused(cli, "simulate", ROT, *args).startswith(expected)


def test_simulate_refuses_output_beyond_the_memory_budget(cli):
    message = refused(cli, "simulate", TRANS, "--mesh-frequency", "1800", "--periods", "90000")
    assert message.startswith("options.periods x options.samples_per_period: the output arrays "
                              "would need 7.11 GB, got 90000 x 100 samples of 18 coordinates")


def test_the_installed_entry_point_prints_one_line_and_no_warning(tmp_path):
    """A fresh interpreter: no traceback, no RuntimeWarning before the line."""
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "{b = " * 5000 + "1" + "}" * 5000 + "\n")
    env = {**os.environ, "PYTHONPATH": str(SRC), "PYTHONWARNINGS": "default"}
    env.pop("GEARBIF_DEBUG", None)
    for args in (["case", "check", str(deep)],
                 ["simulate", ROT, "--mesh-frequency", "1e-300"]):
        proc = subprocess.run([sys.executable, "-m", "gearbif.cli", *args], env=env,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2, proc.stderr
        assert len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr
        assert proc.stderr.startswith("gearbif: error: ")
