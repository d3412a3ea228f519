"""The README's Python example runs as written and says what its comments say."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"


def _python_example() -> str:
    text = README.read_text(encoding="utf-8")
    m = re.search(r"## Python\n\n```python\n(.*?)```", text, re.S)
    assert m, "README: no Python example under '## Python'"
    return m.group(1)


@pytest.mark.slow
def test_readme_python_example_runs_with_the_verdict_pipeline(monkeypatch, default_verdict):
    """Executed as written; the verdict of 5000 Hz is the default one (shared with the other
    tests of the run, not recomputed), and the example prints the chaotic label and a
    positive exponent."""
    import gearbif.analysis as analysis
    from gearbif.analysis.verdict import classify_operating_point

    code = _python_example()
    assert "classify_operating_point" in code and "operating_point import" not in code

    def shared(case, f, **kw):
        return default_verdict(case, f) if not kw else classify_operating_point(case, f, **kw)

    monkeypatch.setattr(analysis, "classify_operating_point", shared, raising=False)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), {"__name__": "readme"})
    lines = out.getvalue().splitlines()
    assert len(lines) == 5
    assert lines[3].startswith("chaotic, symmetry broken ")
    assert float(lines[3].split()[3]) > 0          # lambda_1 [1/s]
    assert "positive beyond 3 standard errors" in lines[4]
