"""Which coordinates a cutoff condenses, and the Guyan reduction of the modes."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from gearbif.model.case import CaseError
from gearbif.model.casefile import dumps_case, load_case, loads_case
from gearbif.model.condensation import guyan_frequencies_hz
from gearbif.model.gear_model import build_model


def test_guyan_reduction_of_a_three_spring_chain():
    """ground -k1- m1 -k2- m2 -k3- ground, m2 condensed: K_red = k1 + k2 - k2^2 / (k2 + k3)."""
    k1, k2, k3, m1, m2 = 3.0e6, 5.0e6, 2.0e6, 2.0, 0.5
    K = np.array([[k1 + k2, -k2], [-k2, k2 + k3]])
    lin = SimpleNamespace(n=2, k_mean=K, mass=np.array([m1, m2]))
    f = guyan_frequencies_hz(lin, [1])
    k_red = k1 + k2 - k2 ** 2 / (k2 + k3)
    assert f.shape == (1,)
    assert f[0] == pytest.approx(np.sqrt(k_red / m1) / (2 * np.pi), rel=1e-13)


@pytest.mark.parametrize("cutoff, coordinates", [
    (1e5, ("ring.theta",)),
    (3e4, ("ring.theta", "carrier.theta")),
    (2e4, ("ring.x", "ring.y", "ring.theta", "carrier.theta")),
])
def test_the_paper_case_condenses_its_support_modes(cutoff, coordinates):
    case = load_case("masoumi2015-translational").with_(condense_above_hz=cutoff)
    model = build_model(case)
    cond = model.condensation
    assert cond.coordinates == coordinates
    full = build_model(load_case("masoumi2015-translational"))
    assert model.n == full.n - len(coordinates)
    assert set(model.dof_names) == set(full.dof_names) - set(coordinates)
    assert np.all(cond.removed_hz > cutoff)
    # the modes that stay move little: the condensed supports are far stiffer than the meshes
    assert cond.max_frequency_shift < 1e-3
    assert cond.fastest_hz < cutoff
    assert model.fastest_rate_hz < full.fastest_rate_hz
    assert "condensed above" in cond.summary() and coordinates[0] in cond.summary()
    # the kernel state of the static equilibrium is the reduced one
    assert model.equilibrium_state().shape == (2 * model.n,)


def test_the_ring_rotation_is_the_stiffest_mode():
    cond = build_model(load_case("masoumi2015-translational").with_(condense_above_hz=1e5)).condensation
    assert cond.removed_hz[0] == pytest.approx(182665.0, rel=1e-4)
    assert cond.max_frequency_shift < 1e-6      # measured 2.85e-7


@pytest.mark.parametrize("cutoff, words", [
    (1e7, "no natural frequency lies above"),
    (5000.0, "is not carried by single coordinates"),
])
def test_cutoffs_that_cannot_be_condensed_are_refused(cutoff, words):
    case = load_case("masoumi2015-translational").with_(condense_above_hz=cutoff)
    with pytest.raises(CaseError, match="constraints.condense_above_hz") as exc:
        build_model(case)
    assert words in str(exc.value)


def test_the_cutoff_round_trips_through_the_case_file():
    case = load_case("masoumi2015-translational").with_(condense_above_hz=1e5)
    text = dumps_case(case)
    assert "condense_above_hz" in text
    back = loads_case(text)
    assert back.condense_above_hz == 1e5
    assert "condense_above_hz" not in dumps_case(load_case("masoumi2015-translational"))


@pytest.mark.parametrize("value", ["-1.0", "0.0", "\"fast\"", "1e12"])
def test_bad_cutoffs_in_a_case_file_name_the_key(value):
    text = dumps_case(load_case("masoumi2015-translational"))
    text += f"\n[constraints]\ncondense_above_hz = {value}\n"
    with pytest.raises(CaseError, match="constraints.condense_above_hz"):
        loads_case(text)
