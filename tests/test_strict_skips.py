"""The CI rule "no test is skipped for a missing dependency", on a throw-away test suite."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from strict_skips import ENV

SUITE = {
    "test_in_test.py": "import pytest\n\ndef test_a():\n    pytest.importorskip('gearbif_no_such_module')\n",
    "test_module_level.py": "import pytest\npytest.importorskip('gearbif_no_such_module')\n\n"
                            "def test_b():\n    pass\n",
    "test_other_skip.py": "import pytest\n\ndef test_c():\n    pytest.skip('needs a GPU')\n\n"
                          "def test_d():\n    pass\n",
}


def _run(tmp_path: Path, strict: bool) -> subprocess.CompletedProcess:
    for name, text in SUITE.items():
        (tmp_path / name).write_text(text)
    env = dict(os.environ)
    env.pop(ENV, None)
    if strict:
        env[ENV] = "1"
    here = str(Path(__file__).resolve().parent)
    env["PYTHONPATH"] = os.pathsep.join([here] + [p for p in [env.get("PYTHONPATH")] if p])
    # --continue-on-collection-errors: show every outcome (without it the failed collection of
    # test_module_level.py interrupts the session, which fails it just the same)
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "strict_skips",
                           "-p", "no:cacheprovider", "--continue-on-collection-errors", str(tmp_path)],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)


def test_missing_dependency_skips_fail_only_when_ci_asks(tmp_path):
    lenient = _run(tmp_path, strict=False)
    assert lenient.returncode == 0, lenient.stdout
    assert "1 passed, 3 skipped" in lenient.stdout
    strict = _run(tmp_path, strict=True)
    assert strict.returncode == 1, strict.stdout
    out = strict.stdout
    assert "1 failed, 1 passed, 1 skipped, 1 error" in out
    assert "needs a GPU" in out  # an unrelated skip stays a skip
    assert out.count("skipped for a missing dependency") >= 2
    assert "gearbif_no_such_module" in out


@pytest.mark.parametrize("module", ["dask", "distributed"])
def test_dask_extras_are_installed(module):
    """The [test] extras carry dask and distributed, so the Dask map test runs (never skips)."""
    try:
        __import__(module)
    except ImportError as exc:
        pytest.fail(f"{module} is not installed ({exc}): pip install -e '.[test]'")
