"""pytest plugin: a test skipped for a missing dependency fails when CI asks for it.

``.ci/run`` sets ``GEARBIF_FAIL_ON_MISSING_DEPENDENCY=1``; every dependency of the
test suite is then installed by the ``[test]`` extras, so a skip whose reason is a
module that cannot be imported (``pytest.importorskip`` in a test or at module
level, or a skip that names an ImportError) means the distributed path, a backend
or a feature silently went untested: the test (or the collection of its module)
is reported as failed instead.  Other skips are left alone.  Without the
variable (a developer's partial environment) such skips stay skips.
"""

from __future__ import annotations

import os
import re

import pytest

ENV = "GEARBIF_FAIL_ON_MISSING_DEPENDENCY"
MISSING_DEPENDENCY = re.compile(r"could not import|no module named|modulenotfounderror|importerror", re.I)


def _strict() -> bool:
    return os.environ.get(ENV, "") not in ("", "0")


def _skip_reason(report) -> str:
    rep = report.longrepr
    if isinstance(rep, tuple) and len(rep) == 3:  # (path, line, reason) of a skip
        return str(rep[2])
    return str(rep)


def _fail_if_missing_dependency(report):
    if _strict() and report.skipped and not hasattr(report, "wasxfail"):
        reason = _skip_reason(report)
        if MISSING_DEPENDENCY.search(reason):
            report.outcome = "failed"
            report.longrepr = (f"skipped for a missing dependency, which {ENV}=1 forbids "
                               f"(install the [test] extras): {reason}")
    return report


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    return _fail_if_missing_dependency((yield))


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector):
    return _fail_if_missing_dependency((yield))
