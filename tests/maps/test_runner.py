"""Stability-map runner: chains of verdicts, resume after kill -9, Dask path, per-point quantities.

One small map (rotational case, 4 frequencies x 2 torques, every point a
regime verdict with transient 100 and 20 recorded periods, so 16 points) is
computed once in this process as the reference; the other runs (a killed and
resumed CLI run, a Dask cluster run, partial resumes) must reproduce every
deterministic field of it exactly, and every point is the verdict
``classify_operating_point`` gives from the same start.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gearbif.analysis.verdict import VerdictOptions, classify_operating_point
from gearbif.cli import main as cli_main
from gearbif.maps import MapGrid, MapOptions, compute_map, compute_point, deterministic_fields, read_map
from gearbif.maps.store import StoreError, load_points, point_filename
from gearbif.model.casefile import dumps_case, load_case
from gearbif.sweeps.verdicts import REGIMES, verdict_record

CASE = "masoumi2015-rotational"
FREQ, TORQUE = "1000:3000:4", "500:1130:2"
# the machinery tests compute every point (the torque-scaling shortcut has its own tests)
VERDICT = VerdictOptions(transient_periods=100, record_periods=20)
OPTS = MapOptions(verdict=VERDICT, torque_scaling=False)
CLI_OPTS = ["--transient", "100", "--periods", "20", "--no-torque-scaling"]
N_POINTS = 16


@pytest.fixture(scope="module")
def case():
    return load_case(CASE)


@pytest.fixture(scope="module")
def grid(case):
    return MapGrid.from_specs(case, mesh_frequency=FREQ, torque=TORQUE)


@pytest.fixture(scope="module")
def reference(case, grid, tmp_path_factory):
    """The uninterrupted map, computed in this process."""
    out = tmp_path_factory.mktemp("maps") / "reference"
    res = compute_map(case, grid, OPTS, out, workers=0, progress=False)
    assert res.status == "ok" and res.counters["computed"] == N_POINTS
    return res


def by_key(points):
    return {(p["torque_index"], p["direction"], p["frequency_index"]): p for p in points}


def assert_same_map(points, reference):
    got, want = by_key(points), by_key(reference.points)
    assert sorted(got) == sorted(want) and len(got) == N_POINTS
    for k in want:
        assert deterministic_fields(got[k]) == deterministic_fields(want[k]), k


# --------------------------------------------------------------------------- the map itself
def test_reference_map_structure(reference, grid, case):
    pts = by_key(reference.points)
    nt, nf = grid.shape
    for ti in range(nt):
        for d in ("up", "down"):
            order = list(range(nf)) if d == "up" else list(range(nf))[::-1]
            for k, fi in enumerate(order):
                p = pts[(ti, d, fi)]
                assert p["mesh_frequency_hz"] == grid.mesh_frequency_hz[fi]
                assert p["torque"] == grid.torque[ti]
                assert p["chain_position"] == k
                assert p["start"] == ("equilibrium" if k == 0 else "previous")
                assert p["status"] == "ok" and p["regime"] in REGIMES
                assert (p["regime"], p["period"], p["symmetry"]) == tuple(
                    p["verdict"][k] for k in ("regime", "period", "symmetry"))
                assert 0.0 <= p["contact_loss_overall"] <= 1.0
                losses = list(p["contact_loss"].values())
                assert max(losses) <= p["contact_loss_overall"] <= min(1.0, sum(losses)) + 1e-15
                assert p["imbalance_rms"] is None or p["imbalance_rms"] >= 0
                assert len(p["final_state"]["q"]) == 4 and len(p["final_state"]["v"]) == 4
    # a chain's next point starts exactly where the previous one ended: the first
    # frequency of the down sweep is reached from its neighbour, so its state differs
    # from the up sweep's (which starts there at the equilibrium)
    assert pts[(0, "up", 0)]["final_state"] != pts[(0, "down", 0)]["final_state"]
    json.dumps(reference.to_dict(), allow_nan=False)
    first = reference.to_dict()["points"][0]
    assert {"mesh_frequency_hz", "torque", "direction", "regime", "rms", "verdict"} <= set(first)
    assert "final_state" not in first


def test_map_points_are_the_verdicts_of_classify_operating_point(reference, case, grid):
    """The first point of a chain is the verdict from the equilibrium, the next one the verdict
    from its final state: the same verdict dict (minus the wall-clock times), and the RMS,
    contact and final state of the verdict's recorded response."""
    pts = by_key(reference.points)
    start = None
    for fi in (0, 1):
        p = pts[(1, "up", fi)]
        v = classify_operating_point(case, grid.mesh_frequency_hz[fi], torque=grid.torque[1],
                                     options=VERDICT, initial_state=start)
        assert p["verdict"] == verdict_record(v)[0]
        assert p["start"] == ("equilibrium" if start is None else "previous")
        rec = v.record
        assert p["rms"] == rec.rms("sun.u") and p["peak_to_peak"] == rec.peak_to_peak("sun.u")
        assert p["final_state"] == {"q": rec.final_q.tolist(), "v": rec.final_v.tolist()}
        fr = rec.contact_fractions()
        assert p["contact_loss"] == {m: 1.0 - fr[m]["drive"] for m in fr}
        start = (rec.final_q, rec.final_v)      # the next point continues from here


def test_default_map_options_are_the_verdict_defaults(case):
    """A map point with default options is the verdict of ``classify_operating_point`` with
    default options (what ``gearbif classify`` uses) at the same start."""
    assert MapOptions().verdict == VerdictOptions()
    p = compute_point(dumps_case(case), 1900.0, 1130.0, None, MapOptions())
    v = classify_operating_point(case, 1900.0)
    assert p["verdict"] == verdict_record(v)[0] and p["regime"] == v.regime


def test_compute_point_is_deterministic(case, grid, reference):
    toml = dumps_case(case)
    prev = by_key(reference.points)[(0, "down", 3)]["final_state"]
    a = compute_point(toml, grid.mesh_frequency_hz[2], grid.torque[0], prev, OPTS)
    b = compute_point(toml, grid.mesh_frequency_hz[2], grid.torque[0], prev, OPTS.to_dict())
    assert a["cost"]["computation_id"] != b["cost"]["computation_id"]
    assert deterministic_fields(a) == deterministic_fields(b)
    ref = by_key(reference.points)[(0, "down", 2)]
    assert {k: ref[k] for k in deterministic_fields(a)} == deterministic_fields(a)


def test_partial_resume_computes_only_missing_points(reference, case, grid, tmp_path):
    d = tmp_path / "partial"
    shutil.copytree(reference.out_dir, d)
    pdir = d / "points"
    removed = [point_filename(0, "up", fi) for fi in (2, 3)] + \
              [point_filename(1, "down", fi) for fi in (3, 2, 1, 0)]
    for name in removed:
        (pdir / name).unlink()
    kept = {p.name: p.read_bytes() for p in pdir.iterdir()}
    with cf.ThreadPoolExecutor(max_workers=2) as ex:  # any executor will do
        res = compute_map(case, grid, OPTS, d, resume=True, scheduler=ex, progress=False)
    assert res.counters["loaded"] == N_POINTS - len(removed)
    assert res.counters["computed"] == len(removed)
    for name, data in kept.items():
        assert (pdir / name).read_bytes() == data  # finished points untouched
    assert_same_map(res.points, reference)
    assert_same_map(read_map(d).points, reference)


def test_resume_refuses_a_gap_in_a_sweep(reference, case, grid, tmp_path):
    d = tmp_path / "gap"
    shutil.copytree(reference.out_dir, d)
    (d / "points" / point_filename(1, "up", 1)).unlink()
    with pytest.raises(StoreError, match="misses frequency index 1"):
        compute_map(case, grid, OPTS, d, resume=True, workers=0, progress=False)


# --------------------------------------------------------------------------- kill -9 and resume
def _point_files(d: Path):
    return sorted(p for p in (d / "points").glob("t*.json")) if (d / "points").is_dir() else []


@pytest.mark.slow
def test_killed_cli_run_resumes_without_recomputing(reference, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("GEARBIF_DEBUG", raising=False)
    d = tmp_path / "killed"
    argv = ["map", CASE, "--mesh-frequency", FREQ, "--torque", TORQUE, "--out", str(d),
            *CLI_OPTS, "--no-progress"]
    with open(tmp_path / "stderr.txt", "wb") as err:
        proc = subprocess.Popen([sys.executable, "-m", "gearbif.cli", *argv, "--workers", "2"],
                                stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
        try:
            deadline = time.monotonic() + 600
            while len(_point_files(d)) < 4 and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.01)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)  # the run and its workers, like a crash
            proc.wait()
    assert proc.returncode == -signal.SIGKILL, (tmp_path / "stderr.txt").read_text()
    before = {p.name: p.read_bytes() for p in _point_files(d)}
    assert 4 <= len(before) < N_POINTS, sorted(before)
    first_run = {json.loads(b)["cost"]["run_id"] for b in before.values()}
    assert len(first_run) == 1
    # what a crash mid-write would also leave: a partial temporary file
    (d / "points" / f".{point_filename(1, 'down', 0)}.x1y2z3.tmp").write_bytes(b'{"torque_ind')

    status = cli_main.main(["map", "--out", str(d), "--resume", "--json", "--workers", "1",
                            "--no-progress"])
    out, _ = capsys.readouterr()
    assert status == 0
    resumed = json.loads(out)
    assert resumed["counters"]["loaded"] == len(before)
    assert resumed["counters"]["computed"] == N_POINTS - len(before)
    files = _point_files(d)
    assert len(files) == N_POINTS and not list((d / "points").glob(".*.tmp"))
    for name, data in before.items():
        assert (d / "points" / name).read_bytes() == data  # nothing finished was recomputed
    records = load_points(d)
    runs = [r["cost"]["run_id"] for r in records.values()]
    assert runs.count(first_run.pop()) == len(before) and len(set(runs)) == 2
    assert len({r["cost"]["computation_id"] for r in records.values()}) == N_POINTS
    assert_same_map(list(records.values()), reference)  # = the uninterrupted map, exactly
    for entry in resumed["points"]:
        assert {"mesh_frequency_hz", "torque", "direction", "regime", "rms", "verdict"} <= set(entry)

    # a finished map: --resume --json prints the same map and computes nothing
    status = cli_main.main(["map", "--out", str(d), "--resume", "--json"])
    out, _ = capsys.readouterr()
    again = json.loads(out)
    assert status == 0 and again["counters"]["computed"] == 0 and again["counters"]["loaded"] == N_POINTS
    assert again["points"] == resumed["points"]
    assert {p.name: p.read_bytes() for p in _point_files(d)} == {p.name: p.read_bytes() for p in files}


# --------------------------------------------------------------------------- Dask
@pytest.mark.slow
def test_dask_cluster_gives_the_same_map(reference, case, grid, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        res = compute_map(case, grid, OPTS, tmp_path / "dask", scheduler=client, progress=False)
        pids = {p["cost"]["pid"] for p in res.points}
        worker_pids = set(client.run(os.getpid).values())
    assert res.status == "ok" and res.counters["computed"] == N_POINTS
    assert res.counters["executor"].startswith("dask") and res.counters["workers"] == 2
    assert pids <= worker_pids and os.getpid() not in pids
    assert_same_map(res.points, reference)


# --------------------------------------------------------------------------- verdict evidence
def test_point_verdict_evidence_and_imbalance(reference, case, grid):
    """A periodic point is periodic by a converged, stable shooting orbit the trajectory
    approached; the imbalance is that of the recorded response."""
    from gearbif.analysis.imbalance import imbalance

    p = by_key(reference.points)[(1, "up", 1)]
    json.dumps(p, allow_nan=False)
    v = p["verdict"]
    assert v["regime"] == "periodic" and v["rule"] == "P", v["reasons"]
    orbit = v["orbit"]
    assert orbit["converged"] and orbit["stable"] and orbit["max_multiplier"] < 1
    assert orbit["distance_after"] <= orbit["distance"] or orbit["distance_after"] <= 1e-7
    assert all(abs(complex(*m)) <= orbit["max_multiplier"] + 1e-12 for m in orbit["multipliers"])
    budget = v["budget"]
    assert budget["evidence_periods"] <= VERDICT.max_periods and "wall_seconds" not in budget
    assert math.isfinite(p["cost"]["seconds"]) and "wall_seconds" in p["cost"]["verdict"]
    prev = by_key(reference.points)[(1, "up", 0)]["final_state"]
    rec = classify_operating_point(case, grid.mesh_frequency_hz[1], torque=grid.torque[1],
                                   options=VERDICT,
                                   initial_state=(np.array(prev["q"]), np.array(prev["v"]))).record
    direct = imbalance(rec, case)
    assert p["imbalance"]["symmetry_index"] == direct.symmetry_index
    # the sun's translations are locked in this case: no force on its bearing
    assert p["imbalance_rms"] == direct.bearings["sun"].rms == 0.0
    assert p["symmetry"] == "not applicable"


# --------------------------------------------------------------------------- a failed point
def test_failed_point_is_recorded_as_failed_and_not_continued_from(case, monkeypatch):
    """An integration cut short by its step limit: status with where, no number, no end state."""
    from gearbif.analysis import dynamics

    real = dynamics.GearDynamics.__init__
    monkeypatch.setattr(dynamics.GearDynamics, "__init__",
                        lambda self, *a, **k: real(self, *a, **{**k, "max_steps": 200}))
    p = compute_point(dumps_case(case), 2000.0, 1130.0, None, OPTS)
    json.dumps(p, allow_nan=False)
    assert p["status"].startswith("failed: transient: maximum number of steps reached")
    measured = ("rms", "peak_to_peak", "contact", "contact_loss", "contact_loss_overall",
                "imbalance", "imbalance_rms", "deflection_margin")
    assert all(p[k] is None for k in measured)
    assert p["regime"] == "undetermined" and "integration failed" in p["verdict"]["reasons"][0]
    assert p["final_state"] is None          # the next point starts from the equilibrium
    assert any(n.startswith("verdict failed: failed: transient: maximum number of steps")
               for n in p["notes"])
    from gearbif.maps.point_file import check_point_record

    check_point_record({**p, "torque_index": 0, "direction": "up", "frequency_index": 0,
                        "chain_position": 0, "sun_speed_rpm": None}, 4)
