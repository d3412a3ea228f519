"""The ``gearbif`` CLI: cases listing, case show/check, error policy, registry."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w

from gearbif._version import __version__
from gearbif.cli import main as cli_main
from gearbif.model.case import CaseError
from gearbif.model.casefile import builtin_case_names, builtin_case_path, load_case, loads_case

SRC = Path(__file__).resolve().parents[2] / "src"
BUILTINS = ("masoumi2015-rotational", "masoumi2015-translational")


def run_cli(*args: str, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    """Run ``python -m gearbif.cli`` in a subprocess with the source tree on the path."""
    env = dict(os.environ)
    env.pop("GEARBIF_DEBUG", None)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC)] + [p for p in [env.get("PYTHONPATH")] if p])
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "gearbif.cli", *args], capture_output=True,
                          text=True, env=env, timeout=120)


def run_main(capsys, *args: str) -> tuple[int, str, str]:
    status = cli_main.main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture(autouse=True)
def _no_debug_env(monkeypatch):
    monkeypatch.delenv("GEARBIF_DEBUG", raising=False)


def bad_case_file(tmp_path: Path, mutate) -> Path:
    data = tomllib.loads(builtin_case_path("masoumi2015-translational").read_text())
    mutate(data)
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    return path


# --------------------------------------------------------------------------- commands
def test_version_subprocess():
    result = run_cli("--version")
    assert result.returncode == 0
    assert result.stdout.strip() == f"gearbif {__version__}"


def test_cases_lists_builtins_with_summary(capsys):
    status, out, err = run_main(capsys, "cases")
    assert status == 0 and err == ""
    lines = out.splitlines()
    assert len(lines) == len(builtin_case_names())
    for name, line in zip(builtin_case_names(), lines):
        summary = load_case(name).description.strip().splitlines()[0]
        assert line.split()[0] == name
        assert line.endswith(summary)


@pytest.mark.parametrize("name", BUILTINS)
def test_case_show_loads_back_identically(capsys, name):
    status, out, err = run_main(capsys, "case", "show", name)
    assert status == 0 and err == ""
    assert loads_case(out) == load_case(name)


def test_case_show_subprocess_and_file(tmp_path):
    result = run_cli("case", "show", "masoumi2015-rotational")
    assert result.returncode == 0, result.stderr
    path = tmp_path / "copy.toml"
    path.write_text(result.stdout)
    again = run_cli("case", "show", str(path))
    assert again.returncode == 0 and again.stdout == result.stdout
    assert loads_case(again.stdout) == load_case("masoumi2015-rotational")


@pytest.mark.parametrize("name", BUILTINS)
def test_case_show_writes_the_unit_of_every_key_as_a_comment(capsys, name):
    from gearbif.model import case_schema

    status, out, _ = run_main(capsys, "case", "show", name)
    assert status == 0
    table, in_string = "", False
    for line in out.splitlines():
        if line.count('"""') % 2:
            in_string = not in_string
            continue
        if in_string:
            continue
        if line.startswith("["):
            table = line.strip("[]")
        elif " = " in line and not line.startswith((" ", "#")):
            key = case_schema.table(table).key(line.split(" = ")[0])
            if key.unit:
                assert line.rstrip().endswith(f"# {key.unit_comment()}") or \
                    f"# {key.unit_comment()} (" in line, line
    assert "mass = 1.64                     # kg\n" in out
    assert "bearing_stiffness = 2.19e9      # N/m\n" in out


def test_a_case_that_breaks_the_mesh_geometry_is_checked_with_one_warning_line(capsys, tmp_path):
    path = bad_case_file(tmp_path, lambda d: d["bodies"]["carrier"].update(radius=0.0895))
    status, out, err = run_main(capsys, "case", "check", str(path))
    assert status == 0 and "ok" in out
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gearbif: warning: CaseWarning: mesh geometry:")
    assert "r_c cos(alpha_s)" in lines[0] and "bodies.carrier.radius" in lines[0]


def test_the_geometry_warning_is_one_line_even_from_a_map_on_worker_processes(tmp_path):
    path = bad_case_file(tmp_path, lambda d: d["bodies"]["ring"].update(base_radius=0.1293))
    result = run_cli("map", str(path), "--mesh-frequency", "1800", "--torque", "1130",
                     "--transient", "2", "--periods", "3", "--max-periods", "100",
                     "--workers", "2", "--no-progress", "--out", str(tmp_path / "m"))
    assert result.returncode == 0, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gearbif: warning: CaseWarning: mesh geometry")


def test_case_reference_prints_the_committed_reference(capsys):
    status, out, _ = run_main(capsys, "case", "reference")
    assert status == 0
    assert out == (SRC.parent / "docs" / "CASE_FILE.md").read_text(encoding="utf-8")


def test_case_check(capsys):
    status, out, _ = run_main(capsys, "case", "check", "masoumi2015-rotational")
    assert status == 0
    assert "ok" in out and "18 DOFs, 4 free" in out


# --------------------------------------------------------------------------- errors
def _set(table_path: str, key: str, value):
    def mutate(d):
        for part in table_path.split("."):
            d = d.setdefault(part, {})
        d[key] = value
    return mutate


ERROR_CASES = [
    (_set("bodies.sun", "mass", -1.0), "bodies.sun.mass: must be a positive finite number, got -1.0"),
    (_set("bodies.sun", "mas", 1.0), "bodies.sun.mas: unknown key"),
    (_set("bodies.sun", "mass", float("nan")), "bodies.sun.mass: must be a positive finite number"),
    (_set("bodies.sun", "mass", True), "bodies.sun.mass: must be a positive finite number"),
    (_set("bodies.ring", "bearing_stiffness", -5.0), "bodies.ring.bearing_stiffness: must be"),
    (_set("meshes.sun_planet", "sin", [1.0, 2.0]),
     "meshes.sun_planet.sin: length 2 differs from cos (length 5)"),
    (_set("meshes.sun_planet", "phase", [0.0, 0.0]),
     "meshes.sun_planet.phase: needs one value per planet (3), got 2"),
    (_set("constraints", "locked", ["planet7.x"]),
     "constraints.locked: unknown DOF 'planet7.x' (the case has 3 planets)"),
    (_set("gearbox", "planets", 0), "gearbox.planets: must be an integer >= 1, got 0"),
    (_set("bodies.planet", "torsional_stiffness", 1.0), "bodies.planet.torsional_stiffness"),
    (_set("damping", "modal_ratios", [1.5]), "damping.modal_ratios[0]: must be a number in [0, 1)"),
]


@pytest.mark.parametrize("mutate, expected", ERROR_CASES, ids=[e[1][:40] for e in ERROR_CASES])
@pytest.mark.parametrize("command", ["show", "check"])
def test_bad_case_files_exit_2_with_one_line(capsys, tmp_path, mutate, expected, command):
    path = bad_case_file(tmp_path, mutate)
    status, out, err = run_main(capsys, "case", command, str(path))
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"gearbif: error: {path}: {expected}")


def test_bad_file_subprocess_has_no_traceback(tmp_path):
    path = bad_case_file(tmp_path, _set("bodies.sun", "mass", -1.0))
    result = run_cli("case", "show", str(path))
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr == (f"gearbif: error: {path}: bodies.sun.mass: must be a positive "
                             f"finite number, got -1.0\n")


def test_missing_file_and_invalid_toml(capsys, tmp_path):
    status, _, err = run_main(capsys, "case", "show", "x.toml")
    assert status == 2 and err == "gearbif: error: case file 'x.toml': not found\n"
    status, _, err = run_main(capsys, "case", "show", "no-such-case")
    assert status == 2 and err.startswith("gearbif: error: case file 'no-such-case': not found")
    bad = tmp_path / "x.toml"
    bad.write_text("[gearbox\nplanets = 3\n")
    status, _, err = run_main(capsys, "case", "show", str(bad))
    assert status == 2 and err.count("\n") == 1
    assert err.startswith(f"gearbif: error: {bad}: invalid TOML: ")


def test_usage_errors_exit_2(capsys):
    for argv in ([], ["frobnicate"], ["case"], ["case", "show"], ["cases", "--bogus"]):
        status, _, err = run_main(capsys, *argv)
        assert status == 2, argv
        assert "gearbif" in err and "Traceback" not in err
    assert run_cli("case").returncode == 2


def test_help_exits_0(capsys):
    status, out, _ = run_main(capsys, "--help")
    assert status == 0 and "cases" in out and "case" in out


def test_debug_reraises(monkeypatch, tmp_path, capsys):
    path = bad_case_file(tmp_path, _set("gearbox", "planets", 0))
    with pytest.raises(CaseError, match="gearbox.planets"):
        cli_main.main(["--debug", "case", "show", str(path)])
    monkeypatch.setenv("GEARBIF_DEBUG", "1")
    with pytest.raises(CaseError, match="gearbox.planets"):
        cli_main.main(["case", "show", str(path)])
    result = run_cli("case", "show", str(path), env_extra={"GEARBIF_DEBUG": "1"})
    assert result.returncode == 1 and "Traceback" in result.stderr


def test_keyboard_interrupt_exits_130(monkeypatch, capsys):
    from gearbif.cli import cmd_case

    def interrupted(source):
        raise KeyboardInterrupt

    monkeypatch.setattr(cmd_case, "load_case", interrupted)
    status, _, err = run_main(capsys, "case", "show", "masoumi2015-rotational")
    assert status == 130 and err == "gearbif: interrupted\n"


def test_os_error_is_one_line(monkeypatch, capsys):
    from gearbif.cli import cmd_case

    def unreadable(source):
        raise PermissionError(13, "Permission denied", "secret.toml")

    monkeypatch.setattr(cmd_case, "load_case", unreadable)
    status, _, err = run_main(capsys, "case", "show", "secret.toml")
    assert status == 2 and err == "gearbif: error: secret.toml: Permission denied\n"


def test_internal_error_is_one_line_with_status_1(monkeypatch, capsys):
    from gearbif.cli import cmd_case

    def buggy(source):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(cmd_case, "load_case", buggy)
    status, _, err = run_main(capsys, "case", "show", "masoumi2015-rotational")
    assert status == 1 and err.count("\n") == 1
    assert err.startswith("gearbif: internal error: ZeroDivisionError: division by zero")


# --------------------------------------------------------------------------- registry
def test_registry_lists_modes_and_skips_missing_modules():
    assert cli_main.COMMAND_MODULES[:2] == ("cmd_cases", "cmd_case")
    assert "cmd_modes" in cli_main.COMMAND_MODULES
    modules = cli_main.load_command_modules(("cmd_cases", "cmd_does_not_exist"))
    assert [m.__name__ for m in modules] == ["gearbif.cli.cmd_cases"]
    parser = cli_main.build_parser(("cmd_cases",))
    assert parser.parse_args(["cases"]).handler.__module__ == "gearbif.cli.cmd_cases"


def test_registry_does_not_hide_broken_imports(monkeypatch):
    real_import = cli_main.importlib.import_module

    def fake_import(name):
        if name == "gearbif.cli.cmd_broken":
            raise ModuleNotFoundError("No module named 'missing_dependency'",
                                      name="missing_dependency")
        return real_import(name)

    monkeypatch.setattr(cli_main.importlib, "import_module", fake_import)
    with pytest.raises(ModuleNotFoundError, match="missing_dependency"):
        cli_main.load_command_modules(("cmd_cases", "cmd_broken"))
