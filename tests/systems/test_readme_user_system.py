"""The README's user-defined system runs as written and finds the Duffing folds."""

import os
import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def readme_example() -> str:
    text = README.read_text(encoding="utf-8")
    m = re.search(r"<!-- user-system-example -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README: the user-system example block is missing"
    return m.group(1)


def test_readme_user_system_runs_as_written(tmp_path):
    code = readme_example()
    assert len([ln for ln in code.splitlines() if ln.strip()]) <= 14
    script = tmp_path / "readme_example.py"
    script.write_text(code, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    folds = [float(v) for v in re.findall(r"[0-9.]+", proc.stdout.strip().splitlines()[-1])]
    assert len(folds) == 2
    assert 1.2 < folds[0] < 1.3 and 1.5 < folds[1] < 1.7
