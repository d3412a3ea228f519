"""Session fixtures shared by the test directories: the rotational paper case and its
primary-resonance branch (computed once per test run)."""

from __future__ import annotations

import pytest

from gearbif import build_model, load_case
from gearbif.bifurcation import continue_orbits


@pytest.fixture(scope="session")
def rot_model():
    return build_model(load_case("masoumi2015-rotational"))


@pytest.fixture(scope="session")
def rot_branch(rot_model):
    """Period-1 branch of the rotational case from 1500 to 1950 Hz (through both folds)."""
    return continue_orbits(rot_model, 1500.0, 1950.0)
