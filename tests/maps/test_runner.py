"""Stability-map runner: chains, resume after kill -9, Dask path, per-point quantities.

One small map (rotational case, 4 frequencies x 2 torques, transient 100 and 20
recorded periods, so 16 points) is computed once in this process as the
reference; the other runs (a killed and resumed CLI run, a Dask cluster run,
partial resumes) must reproduce every deterministic field of it exactly.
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

from gearbif.cli import main as cli_main
from gearbif.maps import MapGrid, MapOptions, compute_map, compute_point, deterministic_fields, read_map
from gearbif.maps.store import StoreError, load_points, point_filename
from gearbif.model.casefile import dumps_case, load_case

CASE = "masoumi2015-rotational"
FREQ, TORQUE = "1000:3000:4", "500:1130:2"
# the machinery tests compute every point (the torque-scaling shortcut has its own tests)
OPTS = MapOptions(transient_periods=100, periods=20, lyapunov_periods=0, torque_scaling=False)
CLI_OPTS = ["--transient", "100", "--periods", "20", "--lyapunov-periods", "0",
            "--no-torque-scaling"]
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
                assert p["status"] == "ok" and p["regime"] in (
                    "periodic", "quasiperiodic", "chaotic", "not_settled")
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
    assert {"mesh_frequency_hz", "torque", "direction", "regime", "rms"} <= set(first)
    assert "final_state" not in first


def test_point_matches_a_direct_simulation(reference, case, grid):
    """The first point of a chain is simulate() from the equilibrium; its RMS and contact data agree."""
    from gearbif import simulate

    p = by_key(reference.points)[(1, "up", 0)]
    sim = simulate(case, grid.mesh_frequency_hz[0], torque=grid.torque[1], transient_periods=100,
                   periods=20)
    assert p["rms"] == sim.rms("sun.u") and p["peak_to_peak"] == sim.peak_to_peak("sun.u")
    assert p["final_state"]["q"] == sim.final_q.tolist()
    fr = sim.contact_fractions()
    assert p["contact_loss"] == {m: 1.0 - fr[m]["drive"] for m in fr}
    # the next point continues from this one's final state
    nxt = by_key(reference.points)[(1, "up", 1)]
    sim2 = simulate(case, grid.mesh_frequency_hz[1], torque=grid.torque[1], transient_periods=100,
                    periods=20, initial_state=(sim.final_q, sim.final_v))
    assert nxt["rms"] == sim2.rms("sun.u")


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
        assert {"mesh_frequency_hz", "torque", "direction", "regime", "rms"} <= set(entry)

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


# --------------------------------------------------------------------------- Lyapunov evidence
@pytest.mark.slow
def test_point_lyapunov_and_classification_evidence(case, grid):
    from gearbif.analysis.lyapunov import gear_lyapunov
    from gearbif.integrate.simulate import simulate

    opts = MapOptions(transient_periods=100, periods=20, lyapunov_periods=10, torque_scaling=False)
    f, t = grid.mesh_frequency_hz[1], grid.torque[1]
    p = compute_point(dumps_case(case), f, t, None, opts)
    json.dumps(p, allow_nan=False)
    sim = simulate(case, f, torque=t, transient_periods=100, periods=20)
    lyap = gear_lyapunov(case, f, torque=t, m=1, transient_periods=0, periods=10,
                         initial_state=(sim.final_q, sim.final_v), seed=0)
    assert p["lyapunov"]["largest"] == lyap.largest and p["lyapunov"]["status"] == "ok"
    assert p["lyapunov"]["per_period"] == pytest.approx(lyap.largest / f, rel=1e-14)
    ev = p["classification"]["evidence"]
    assert ev["lyapunov_per_period"] == pytest.approx(lyap.largest / f, rel=1e-14)
    assert ev["lyapunov_sign"] in ("positive", "zero", "negative")
    # a negative exponent and a repeating section cannot be called chaotic
    if lyap.largest < 0 and p["period"] is not None:
        assert p["regime"] == "periodic"
    assert math.isfinite(p["cost"]["seconds"]) and "lyapunov" in p["cost"]
    assert np.isfinite(p["rms"])
    from gearbif.analysis.imbalance import imbalance

    direct = imbalance(sim, case)
    assert p["imbalance"]["symmetry_index"] == direct.symmetry_index
    # the sun's translations are locked in this case: no force on its bearing
    assert p["imbalance_rms"] == direct.bearings["sun"].rms == 0.0


# --------------------------------------------------------------------------- a failed point
def test_failed_point_is_recorded_as_failed_and_not_continued_from(case, monkeypatch):
    """A simulation cut short by its step limit: status with where, no number, no end state."""
    import dataclasses

    real = MapOptions.simulation_options
    monkeypatch.setattr(MapOptions, "simulation_options",
                        lambda self: dataclasses.replace(real(self), max_steps=200))
    p = compute_point(dumps_case(case), 2000.0, 1130.0, None, OPTS)
    json.dumps(p, allow_nan=False)
    assert p["status"].startswith("maximum number of steps reached at t = ")
    assert "in the transient" in p["status"]
    measured = ("rms", "peak_to_peak", "contact", "contact_loss", "contact_loss_overall",
                "regime", "classification", "imbalance", "deflection_margin")
    assert all(p[k] is None for k in measured)
    assert p["final_state"] is None          # the next point starts from the equilibrium
    assert any(n.startswith("simulation failed: maximum number of steps") for n in p["notes"])
