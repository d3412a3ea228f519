"""Shared fixture of the gear-orbit tests: the rotational paper case's orbit at 1800 Hz
(the case itself is the session fixture ``rot_model`` of tests/conftest.py)."""

from __future__ import annotations

import pytest

from gearbif.periodic import gear_periodic_orbit

F_LOSS = 1800.0        # rotational case: ring-planet contact loss once per mesh period


@pytest.fixture(scope="module")
def rot_orbit(rot_model):
    return gear_periodic_orbit(rot_model, F_LOSS, transient_periods=20)
