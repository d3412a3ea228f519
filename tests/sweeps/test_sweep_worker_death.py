"""``kill -9`` of a parallel sweep's main process: fork server, workers and tracker exit too."""

from __future__ import annotations

import os
import signal
import time

import pytest

CASE = "masoumi2015-rotational"
GONE_WITHIN = 30.0   # s: bounded wait (the watchdog polls every 0.5 s; the kernel signal is at once)


@pytest.mark.slow
def test_killed_parallel_sweep_leaves_no_worker_running(tmp_path, process_tree):
    proc = process_tree.start("sweep", CASE, "--from", "1500", "--to", "1600", "--points", "2",
                              "--direction", "both", "--workers", "2", "--transient", "200000",
                              "--periods", "5", "--no-progress",
                              "--checkpoint", str(tmp_path / "ck.jsonl"))
    # fork server (or none with spawn) + 2 workers + resource tracker
    process_tree.wait_for_descendants(proc, 3, timeout=180)
    time.sleep(3.0)
    kids = process_tree.descendants(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    left = process_tree.wait_gone(kids, GONE_WITHIN)
    assert not left, f"{len(left)} of {len(kids)} processes of the killed sweep still run"
    assert (tmp_path / "ck.jsonl").read_text().count("\n") == 1   # header only: nothing finished
