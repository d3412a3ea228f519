"""``kill -9`` of a map's main process: its workers and the resource tracker exit too."""

from __future__ import annotations

import os
import signal
import time

import pytest

CASE = "masoumi2015-rotational"
GONE_WITHIN = 30.0   # s: bounded wait (the watchdog polls every 0.5 s; the kernel signal is at once)


@pytest.mark.slow
def test_killed_map_leaves_no_worker_running(tmp_path, process_tree):
    store = tmp_path / "m"
    # two chains (one torque, up and down) on two workers; points long enough to be killed
    # mid-way (the whole transient: no early end at a proven orbit, which takes a second here)
    proc = process_tree.start("map", CASE, "--mesh-frequency", "1500:1600:2", "--torque", "1130",
                              "--out", str(store), "--workers", "2", "--transient", "200000",
                              "--early-orbit", "0", "--periods", "5", "--no-progress")
    kids = process_tree.wait_for_descendants(proc, 3, timeout=180)  # 2 workers + resource tracker
    time.sleep(3.0)   # let the workers reach their points (import, initializer, numba cache)
    kids = process_tree.descendants(proc.pid)
    assert (store / "manifest.json").is_file() and not list((store / "points").iterdir())
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    left = process_tree.wait_gone(kids, GONE_WITHIN)
    assert not left, f"{len(left)} of {len(kids)} processes of the killed map still run"
