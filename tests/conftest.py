"""Suite-wide hooks: in CI a skip for a missing dependency is a failure (see strict_skips)."""

from strict_skips import pytest_make_collect_report, pytest_runtest_makereport  # noqa: F401
