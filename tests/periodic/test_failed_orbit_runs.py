"""Failed integrations in the orbit tools: samples, grazing margins, the transient before shooting.

As for simulations: what was computed before the failure is kept (and equals
the uninterrupted integration), the rest is NaN with contact code 2, the
status says what failed and where, and the measures refuse with one line.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from gearbif.integrate.flow import gear_flow
from gearbif.integrate.result import CONTACT_UNKNOWN, FailedRunError
from gearbif.kernels import rk
from gearbif.periodic import grazing_margins, orbit_samples
from gearbif.periodic.gear_orbits import initial_guess

F_LOSS = 1800.0        # rotational case: ring-planet contact loss once per mesh period
                       # (rot_model, rot_orbit at F_LOSS: conftest.py)


@pytest.fixture(scope="module")
def half_the_steps(rot_model, rot_orbit):
    """Half the steps one period of the orbit takes at its tolerances."""
    tol = rot_orbit.tolerances
    fr = gear_flow(rot_model, rot_model.args(F_LOSS, rot_orbit.parameters["torque"]), rot_orbit.x0,
                   0.0, 1.0, rtol=tol["rtol"], atol=tol["atol"], max_events=0)
    assert fr.ok and fr.counters[rk.C_NSTEP] > 10
    return int(fr.counters[rk.C_NSTEP]) // 2


def _one_line(exc) -> str:
    assert "\n" not in str(exc.value)
    return str(exc.value)


def test_orbit_samples_of_a_failed_integration(rot_model, rot_orbit, half_the_steps):
    assert rot_orbit.converged
    full = orbit_samples(rot_model, rot_orbit)
    assert full.success and full.computed_samples == full.t.size
    s = orbit_samples(rot_model, rot_orbit, max_steps=half_the_steps)
    assert re.fullmatch(r"maximum number of steps reached at t = \S+ s \(mesh period 1 of 1\)",
                        s.status), s.status
    k = s.computed_samples
    assert 0 < k < s.t.size
    for a in (s.q, s.v, s.mesh_deflection, s.mesh_force):
        assert np.all(np.isnan(a[k:])) and np.all(np.isfinite(a[:k]))
    assert np.all(s.contact[k:] == CONTACT_UNKNOWN)
    assert np.array_equal(s.contact[:k], full.contact[:k])
    np.testing.assert_allclose(s.q[:k], full.q[:k], rtol=0, atol=1e-12 * np.max(np.abs(full.q)))
    for call in (lambda: s.rms(), lambda: s.peak_to_peak(), lambda: s.max_abs("mesh:ring-planet1")):
        with pytest.raises(FailedRunError) as exc:
            call()
        assert s.status in _one_line(exc)
    x = full.coordinate("sun.u")[:k]
    assert s.rms(computed_only=True) == pytest.approx(np.std(x), rel=1e-9)


def test_grazing_margins_of_a_failed_integration(rot_model, rot_orbit, half_the_steps):
    ok = grazing_margins(rot_model, rot_orbit)
    assert ok.success and np.all(np.isfinite(ok.test_functions()))
    gm = grazing_margins(rot_model, rot_orbit, max_steps=half_the_steps)
    assert gm.status.startswith("maximum number of steps reached at t = ") and not gm.success
    assert np.all(np.isnan(gm.loss)) and np.all(np.isnan(gm.back))
    with pytest.raises(FailedRunError) as exc:
        gm.test_functions()
    assert gm.status in _one_line(exc)


def test_failed_transient_before_shooting_says_where(rot_model):
    with pytest.raises(FailedRunError) as exc:
        initial_guess(rot_model, F_LOSS, rot_model.case.sun_torque, None, 20, 1e-8, 1e-16,
                      max_steps=50)
    assert re.fullmatch(r"transient before shooting: maximum number of steps reached at "
                        r"t = \S+ s \(mesh period \d+ of 20\)", _one_line(exc))


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_step_limit_must_be_a_positive_integer(rot_model, rot_orbit, bad):
    with pytest.raises(ValueError, match="max_steps: must be a positive integer"):
        orbit_samples(rot_model, rot_orbit, max_steps=bad)
    with pytest.raises(ValueError, match="max_steps: must be a positive integer"):
        grazing_margins(rot_model, rot_orbit, max_steps=bad)
