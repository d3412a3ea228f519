"""Shared fixtures of the gear-orbit tests: the rotational paper case and its orbit at 1800 Hz."""

from __future__ import annotations

import pytest

from gearbif import build_model, load_case
from gearbif.periodic import gear_periodic_orbit

F_LOSS = 1800.0        # rotational case: ring-planet contact loss once per mesh period


@pytest.fixture(scope="module")
def rot_model():
    return build_model(load_case("masoumi2015-rotational"))


@pytest.fixture(scope="module")
def rot_orbit(rot_model):
    return gear_periodic_orbit(rot_model, F_LOSS, transient_periods=20)
