"""Generated system modules of these tests go to a fresh cache folder of the session."""

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def system_cache(tmp_path_factory):
    """``GEARBIF_CACHE_DIR`` for the session (subprocesses inherit it)."""
    folder = tmp_path_factory.mktemp("gearbif-cache")
    old = os.environ.get("GEARBIF_CACHE_DIR")
    os.environ["GEARBIF_CACHE_DIR"] = str(folder)
    yield folder
    if old is None:
        os.environ.pop("GEARBIF_CACHE_DIR", None)
    else:
        os.environ["GEARBIF_CACHE_DIR"] = old
