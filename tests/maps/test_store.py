"""Map store: atomic writes, crash leftovers, manifest identity, grid parsing, CLI errors.

Nothing here integrates the gear model: these tests are fast.
"""

from __future__ import annotations

import json
import os

import pytest

from gearbif.analysis.verdict import VerdictOptions
from gearbif.cli import main as cli_main
from gearbif.maps import store as store_mod
from gearbif.maps.grid import (MapGrid, mesh_frequency_from_rpm, parse_range, range_values,
                               rpm_from_mesh_frequency)
from gearbif.maps.point import MapOptions
from gearbif.maps.store import (MapStore, StoreError, atomic_write_bytes, atomic_write_json,
                                load_points, new_manifest, point_filename, read_manifest)
from gearbif.model.case import CaseError
from gearbif.model.casefile import dumps_case, load_case

CASE = "masoumi2015-rotational"


@pytest.fixture(scope="module")
def case():
    return load_case(CASE)


def manifest_for(case, grid, options=None):
    return new_manifest(dumps_case(case), grid.to_dict(), (options or MapOptions()).to_dict(),
                        ["test"])


FAILED_VERDICT = {"status": "failed: made up by a test", "regime": "undetermined", "period": None,
                  "symmetry": "not applicable", "confidence": 0.0, "rule": "-",
                  "reasons": ["the integration failed: made up by a test"], "contradictions": [],
                  "lyapunov": None, "orbit": None, "unstable_orbits": [], "section": None,
                  "measures": {}, "budget": {}}


def record(ti, d, fi, n_frequencies=3, **extra):
    """A complete point record (of a failed verdict: no measurements) that loads."""
    position = fi if d == "up" else n_frequencies - 1 - fi
    rec = {"format": "gearbif-map-point", "format_version": 2, "torque_index": ti, "direction": d,
           "frequency_index": fi, "chain_position": position, "mesh_frequency_hz": 1000.0 + fi,
           "torque": 1130.0, "sun_speed_rpm": None,
           "start": "equilibrium" if position == 0 else "previous",
           "status": "failed: made up by a test", "rms": 1e-6, "notes": [], "cost": {},
           "final_state": None, "regime": "undetermined", "period": None,
           "symmetry": "not applicable", "verdict": FAILED_VERDICT}
    for key in ("peak_to_peak", "contact", "contact_loss", "contact_loss_overall", "imbalance",
                "imbalance_rms", "deflection_margin", "scaled_from_torque", "scale_factor"):
        rec[key] = None
    return {**rec, **extra}


# --------------------------------------------------------------------------- atomic writer
def test_atomic_write_orders_fsync_replace_dirsync(tmp_path, monkeypatch):
    """Content complete and fsync'ed before the rename; old file intact until it; dir synced after."""
    target = tmp_path / "p.json"
    target.write_text("old complete content\n")
    new = b'{"new": "content"}\n' * 1000
    calls = []
    real_replace, real_fsync = os.replace, os.fsync

    def fsync(fd):
        calls.append(("fsync", _is_dir_fd(fd)))
        real_fsync(fd)

    def replace(src, dst):
        # at the rename the final file still has its old, complete content ...
        assert open(dst).read() == "old complete content\n"
        # ... and the temporary file (same directory) holds the whole new content
        assert os.path.dirname(src) == os.path.dirname(dst)
        assert open(src, "rb").read() == new
        calls.append(("replace", None))
        real_replace(src, dst)

    monkeypatch.setattr(store_mod.os, "fsync", fsync)
    monkeypatch.setattr(store_mod.os, "replace", replace)
    atomic_write_bytes(target, new)
    assert target.read_bytes() == new
    assert calls == [("fsync", False), ("replace", None), ("fsync", True)]
    assert [p.name for p in tmp_path.iterdir()] == ["p.json"]


def _is_dir_fd(fd):
    import stat

    return stat.S_ISDIR(os.fstat(fd).st_mode)


def test_atomic_write_failure_keeps_old_file_and_removes_temp(tmp_path, monkeypatch):
    target = tmp_path / "p.json"
    atomic_write_json(target, {"a": 1})

    def crash(fd):
        raise OSError(5, "simulated I/O error during fsync")

    monkeypatch.setattr(store_mod.os, "fsync", crash)
    with pytest.raises(OSError):
        atomic_write_json(target, {"a": 2, "long": "x" * 10000})
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["p.json"]


def test_atomic_write_refuses_nan(tmp_path):
    with pytest.raises(ValueError):
        atomic_write_json(tmp_path / "x.json", {"a": float("nan")})
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- crash leftovers
def test_loader_ignores_temp_files_and_open_removes_them(tmp_path, case):
    grid = MapGrid.from_specs(case, mesh_frequency="1000:2000:3", torque="1130")
    d = tmp_path / "map"
    with MapStore.open(d, manifest_for(case, grid)) as st:
        st.write_point(record(0, "up", 0))
        st.write_point(record(0, "up", 1))
    pdir = d / "points"
    # what a crash mid-write leaves: a partial temporary file next to the finished points
    name = point_filename(0, "up", 2)
    (pdir / f".{name}.abc123.tmp").write_text('{"torque_index": 0, "dire')
    (pdir / "notes.txt").write_text("not a point")
    pts = load_points(d)
    assert sorted(pts) == [(0, "up", 0), (0, "up", 1)]
    assert pts[(0, "up", 1)]["rms"] == 1e-6
    with MapStore.open(d, manifest_for(case, grid), resume=True) as st:
        assert not list(pdir.glob(".*.tmp"))
        assert sorted(st.load_points()) == [(0, "up", 0), (0, "up", 1)]


def test_damaged_point_file_is_reported_not_silently_dropped(tmp_path, case):
    grid = MapGrid.from_specs(case, mesh_frequency="1000:2000:3", torque="1130")
    d = tmp_path / "map"
    with MapStore.open(d, manifest_for(case, grid)) as st:
        path = st.write_point(record(0, "down", 2))
    path.write_text(path.read_text()[:20])  # outside damage (atomic writing never does this)
    with pytest.raises(StoreError) as err:
        load_points(d)
    msg = str(err.value)
    assert "\n" not in msg and path.name in msg and "delete it" in msg


def test_point_file_must_hold_its_point(tmp_path, case):
    grid = MapGrid.from_specs(case, mesh_frequency="1000:2000:3", torque="1130")
    d = tmp_path / "map"
    with MapStore.open(d, manifest_for(case, grid)) as st:
        path = st.write_point(record(0, "up", 1))
    os.rename(path, path.with_name(point_filename(0, "up", 2)))
    with pytest.raises(StoreError, match="does not hold that point"):
        load_points(d)


def test_finished_point_is_never_overwritten(tmp_path, case):
    grid = MapGrid.from_specs(case, mesh_frequency="1000:2000:3", torque="1130")
    with MapStore.open(tmp_path / "m", manifest_for(case, grid)) as st:
        st.write_point(record(0, "up", 0, rms=1.0))
        with pytest.raises(StoreError, match="already finished"):
            st.write_point(record(0, "up", 0, rms=2.0))
        assert st.load_points()[(0, "up", 0)]["rms"] == 1.0


# --------------------------------------------------------------------------- manifest identity
def test_manifest_identity_and_refusals(tmp_path, case):
    grid = MapGrid.from_specs(case, mesh_frequency="1000:2000:3", torque="500:1130:2")
    d = tmp_path / "m"
    with MapStore.open(d, manifest_for(case, grid)):
        pass
    m = read_manifest(d)
    assert m["format"] == "gearbif-map-store" and m["format_version"] == 2
    assert m["case_toml"] == dumps_case(case) and m["grid"] == grid.to_dict()
    assert m["options"] == MapOptions().to_dict() and m["command_line"] == ["test"]
    assert "gearbif_version" in m and "created" in m

    def refused(manifest, resume, pattern):
        with pytest.raises(StoreError) as err:
            MapStore.open(d, manifest, resume=resume)
        msg = str(err.value)
        assert "\n" not in msg and str(d) in msg
        assert pattern in msg, msg

    refused(manifest_for(case, grid), False, "use --resume")
    other_grid = MapGrid.from_specs(case, mesh_frequency="1000:2000:4", torque="500:1130:2")
    refused(manifest_for(case, other_grid), True, "differs in grid (mesh_frequency_hz)")
    other_t = MapGrid.from_specs(case, mesh_frequency="1000:2000:3", torque="500:1200:2")
    refused(manifest_for(case, other_t), True, "differs in grid (torque)")
    refused(manifest_for(case, grid, MapOptions(verdict=VerdictOptions(record_periods=20))), True,
            "differs in options (verdict)")
    refused(manifest_for(case.with_(sun_torque=100.0), grid), True, "differs in case")
    # the same grid written differently is the same grid
    same = MapGrid.from_specs(case, mesh_frequency="1e3:2e3:3", torque="5e2:1130:2")
    with MapStore.open(d, manifest_for(case, same), resume=True) as st:
        assert st.manifest["created"] == m["created"]  # the stored manifest is kept


def test_store_lock_and_foreign_directory(tmp_path, case):
    grid = MapGrid.from_specs(case, mesh_frequency="1000:2000:3", torque="1130")
    d = tmp_path / "m"
    with MapStore.open(d, manifest_for(case, grid)):
        with pytest.raises(StoreError, match="in use by another"):
            MapStore.open(d, manifest_for(case, grid), resume=True)
    with MapStore.open(d, manifest_for(case, grid), resume=True):
        pass  # released
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "data.csv").write_text("1,2\n")
    with pytest.raises(StoreError, match="not empty and holds no map"):
        MapStore.open(foreign, manifest_for(case, grid))
    with pytest.raises(StoreError, match="no map here"):
        read_manifest(tmp_path / "nothing")


# --------------------------------------------------------------------------- grid
def test_range_values_are_linspace_with_exact_end_points():
    import numpy as np

    assert range_values(*parse_range("1000:3000:5", "x")) == (1000.0, 1500.0, 2000.0, 2500.0, 3000.0)
    v = range_values(*parse_range("0.1:0.7:7", "x"))
    assert v[0] == 0.1 and v[-1] == 0.7 and np.allclose(v, np.linspace(0.1, 0.7, 7), rtol=0, atol=1e-15)
    assert parse_range("1130", "x") == (1130.0, 1130.0, 1)
    assert parse_range(" -5 : 5 : 3 ", "x") == (-5.0, 5.0, 3)


@pytest.mark.parametrize("text, fragment", [
    ("1000:3000", "expected a range A:B:N"),
    ("1:2:3:4", "expected a range A:B:N"),
    ("a:3000:5", "must be numbers"),
    ("1000:3000:0", "integer >= 1"),
    ("1000:3000:2.5", "integer >= 1"),
    ("3000:1000:5", "needs A < B"),
    ("1000:1000:5", "needs A < B"),
    ("1000:2000:1", "needs A == B"),
    ("nan:2000:5", "finite"),
    ("1000:inf:5", "finite"),
    ("", "expected a range"),
])
def test_parse_range_errors_are_one_line(text, fragment):
    with pytest.raises(CaseError) as err:
        parse_range(text, "--mesh-frequency", positive=True)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("--mesh-frequency:") and fragment in msg


def test_frequencies_must_be_positive_torques_not_negative(case):
    with pytest.raises(CaseError, match="positive"):
        MapGrid.from_specs(case, mesh_frequency="0:1000:3", torque="1130")
    with pytest.raises(CaseError, match="positive"):
        MapGrid.from_specs(case, rpm="-100:100:3", torque="1130")
    g = MapGrid.from_specs(case, mesh_frequency="1000", torque="0:1000:3")
    assert g.torque == (0.0, 500.0, 1000.0) and g.shape == (3, 1) and g.size == 6
    with pytest.raises(CaseError, match=r"^--torque: must be >= 0 N m, got -500 \(reverse drive "
                                        r"is not supported"):
        MapGrid.from_specs(case, mesh_frequency="1000", torque="-500:500:3")


def test_rpm_to_mesh_frequency_through_the_tooth_numbers(case):
    # independent: ring fixed, the carrier turns at n_s z_s/(z_s+z_r); the ring-planet mesh
    # passes z_r ring teeth per carrier revolution, so f_m = z_r * carrier revolutions per second
    zs, zr = case.sun_teeth, case.ring_teeth
    for rpm in (300.0, 1500.0, 4321.0):
        carrier_rev_per_s = rpm / 60.0 * zs / (zs + zr)
        assert mesh_frequency_from_rpm(rpm, case) == pytest.approx(zr * carrier_rev_per_s, rel=1e-15)
        assert rpm_from_mesh_frequency(mesh_frequency_from_rpm(rpm, case), case) == pytest.approx(rpm, rel=1e-14)
    g = MapGrid.from_specs(case, rpm="1000:3000:3", torque="1130")
    assert g.frequency_unit == "rpm" and g.sun_speed_rpm == (1000.0, 2000.0, 3000.0)
    assert g.mesh_frequency_hz[1] == pytest.approx(2000 / 60 * zs * zr / (zs + zr), rel=1e-15)
    assert MapGrid.from_dict(json.loads(json.dumps(g.to_dict()))) == g


def test_rpm_refused_without_tooth_numbers(case):
    with pytest.raises(CaseError) as err:
        MapGrid.from_specs(case.with_(ring_teeth=None), rpm="1000:3000:3", torque="1130")
    msg = str(err.value)
    assert "gearbox.ring_teeth" in msg and "--mesh-frequency" in msg and "\n" not in msg
    with pytest.raises(CaseError, match="exactly one of"):
        MapGrid.from_specs(case, torque="1130")


# --------------------------------------------------------------------------- CLI input errors
@pytest.mark.parametrize("argv, fragment", [
    ([CASE, "--mesh-frequency", "1000:3000", "--torque", "1130", "--out", "{d}"], "A:B:N"),
    ([CASE, "--mesh-frequency", "3000:1000:4", "--torque", "1130", "--out", "{d}"], "needs A < B"),
    ([CASE, "--mesh-frequency", "1000:3000:4", "--torque", "1130:1000:2", "--out", "{d}"], "--torque"),
    ([CASE, "--mesh-frequency", "1000:3000:4", "--rpm", "1:2:2", "--torque", "1", "--out", "{d}"],
     "only one of"),
    ([CASE, "--torque", "1130", "--out", "{d}"], "--mesh-frequency"),
    ([CASE, "--mesh-frequency", "1000:3000:4", "--out", "{d}"], "--torque"),
    ([CASE, "--mesh-frequency", "1000:3000:4", "--torque", "1130"], "--out"),
    (["--mesh-frequency", "1000:3000:4", "--torque", "1130", "--out", "{d}"], "CASE is required"),
    (["--out", "{d}", "--resume"], "no map here"),
    ([CASE, "--mesh-frequency", "1000:3000:4", "--torque", "1130", "--out", "{d}", "--periods", "0"],
     "verdict.record_periods: must be an integer >= 1"),
    ([CASE, "--mesh-frequency", "1000:3000:4", "--torque", "1130", "--out", "{d}",
      "--max-periods", "-5"], "verdict.max_periods: must be an integer >= 0"),
    ([CASE, "--mesh-frequency", "1000:3000:4", "--torque", "1130", "--out", "{d}", "--workers", "-1"],
     "--workers"),
    (["no-such-case", "--mesh-frequency", "1000:3000:4", "--torque", "1130", "--out", "{d}"],
     "not found"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, capsys, argv, fragment, monkeypatch):
    monkeypatch.delenv("GEARBIF_DEBUG", raising=False)
    d = str(tmp_path / "m")
    status = cli_main.main(["map", *[a.format(d=d) for a in argv]])
    out, err = capsys.readouterr()
    assert status == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gearbif: error:") and fragment in lines[0], err
    assert not (tmp_path / "m" / "points").exists() or fragment == "no map here"


def test_cli_refuses_mismatched_store_before_computing(tmp_path, capsys, case, monkeypatch):
    monkeypatch.delenv("GEARBIF_DEBUG", raising=False)
    d = tmp_path / "m"
    grid = MapGrid.from_specs(case, mesh_frequency="1000:3000:4", torque="500:1130:2")
    opts = MapOptions(verdict=VerdictOptions(transient_periods=100, record_periods=20))
    with MapStore.open(d, manifest_for(case, grid, opts)):
        pass
    def argv(torque="500:1130:2", *extra):
        return ["map", CASE, "--mesh-frequency", "1000:3000:4", "--torque", torque, "--out", str(d),
                "--transient", "100", "--periods", "20", "--no-progress", *extra]

    for args, fragment in ((argv("500:1130:2", "--resume", "--periods", "30"), "differs in options (verdict)"),
                           (argv(), "use --resume"),
                           (argv("500:1130:3", "--resume"), "differs in grid (torque)")):
        status = cli_main.main(args)
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert status == 2 and len(lines) == 1 and fragment in lines[0], err
    # --resume without CASE takes everything from the manifest; a given range is still checked
    status = cli_main.main(["map", "--out", str(d), "--resume", "--mesh-frequency", "1000:3000:5"])
    out, err = capsys.readouterr()
    assert status == 2 and "differs in grid (mesh_frequency_hz)" in err and len(err.strip().splitlines()) == 1
    assert list((d / "points").iterdir()) == []


def test_a_store_of_the_old_format_is_refused_in_one_line(tmp_path, case, cli):
    """Version 1 stores (regimes of the old classifier) are refused, not read or converted."""
    grid = MapGrid.from_specs(case, mesh_frequency="1000:2000:3", torque="1130")
    d = tmp_path / "old"
    with MapStore.open(d, manifest_for(case, grid)) as st:
        st.write_point(record(0, "up", 0))
    manifest = json.loads((d / "manifest.json").read_text())
    manifest["format_version"] = 1
    (d / "manifest.json").write_text(json.dumps(manifest))
    status, out, err = cli.run("map", "--out", str(d), "--resume")
    assert status == 2 and out == "" and err.count("\n") == 1
    assert "format version 1" in err and "compute the map again into a new --out" in err
    status, _, err = cli.run("report", str(d), "--out", str(tmp_path / "r.html"))
    assert status == 2 and "format version 1" in err and err.count("\n") == 1
