"""The split monodromy (end state at rtol, monodromy from a looser second pass) reproduces
the joint pass (monodromy integrated with the state at rtol) on both paper cases.

Tolerances come from the measured differences at monodromy_rtol = 1e-7 (largest entry
of |M_split - M_joint| / |M_joint|: 1.9e-5, multipliers: 1.2e-5, over the points below) with
a margin of about 10.
"""

from __future__ import annotations

import numpy as np
import pytest

from gearbif.model.case import CaseError
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model
from gearbif.periodic import GearFlowMap, floquet, gear_periodic_orbit

M_TOL = 2e-4           # relative to the largest entry of the joint monodromy
MU_TOL = 1e-4          # multipliers, absolute


@pytest.fixture(scope="module")
def tr_model():
    return build_model(load_case("masoumi2015-translational"))


def _nearest_distance(a, b) -> float:
    """Largest distance from a multiplier of ``a`` to the nearest one of ``b``."""
    return max(float(np.min(np.abs(b - m))) for m in a)


@pytest.mark.parametrize("case, f", [("rot", 1800.0), ("tr", 3000.0), ("tr", 7200.0)])
def test_split_monodromy_matches_the_joint_pass(case, f, rot_model, tr_model):
    model = rot_model if case == "rot" else tr_model
    orbit = gear_periodic_orbit(model, f, transient_periods=20)
    assert orbit.converged
    joint = GearFlowMap(model, 1, rtol=1e-10)
    split = GearFlowMap(model, 1, rtol=1e-10, monodromy_rtol=1e-7)
    xj, Mj, ij = joint(orbit.x0, f, True)
    xs, Ms, is_ = split(orbit.x0, f, True)
    # the end state is the plain pass at rtol: the same integration as the joint one's state
    np.testing.assert_allclose(xs, xj, rtol=0, atol=1e-12 * np.abs(xj).max())
    assert np.array_equal(is_.event_index, ij.event_index)
    assert np.abs(Ms - Mj).max() <= M_TOL * np.abs(Mj).max()
    mu_j, _ = floquet(Mj)
    mu_s, _ = floquet(Ms)
    assert _nearest_distance(mu_s, mu_j) <= MU_TOL and _nearest_distance(mu_j, mu_s) <= MU_TOL
    # fewer steps than the joint pass: the point of the split
    assert is_.counters["jacobian_products"] < ij.counters["jacobian_products"]


def test_split_monodromy_reuses_the_plain_pass_at_the_same_point(rot_model, rot_orbit):
    fm = GearFlowMap(rot_model, 1, rtol=1e-10, monodromy_rtol=1e-7)
    x, f = rot_orbit.x0, rot_orbit.p
    fm(x, f, False)
    before = fm.counters.flow_evaluations
    fm(x, f, True)
    assert fm.counters.flow_evaluations == before + 1           # only the monodromy pass
    fm(x + 1e-3 * fm.state_scale, f, True)                        # a new point: both passes
    assert fm.counters.flow_evaluations == before + 3
    assert fm.counters.monodromy_evaluations == 2


def test_different_contact_events_fall_back_to_the_joint_pass(rot_model, rot_orbit,
                                                              monkeypatch):
    """When the loose pass decides a contact event differently (a grazing), the monodromy
    is the joint pass's at rtol."""
    fm = GearFlowMap(rot_model, 1, rtol=1e-10, monodromy_rtol=1e-7)
    x, f = rot_orbit.x0, rot_orbit.p
    real_pass = fm._pass

    def pass_dropping_events_when_loose(x_, p_, with_monodromy, rtol, atol):
        x_end, M, info = real_pass(x_, p_, with_monodromy, rtol, atol)
        if rtol > fm.rtol:                      # the loose pass misses its last event
            info = type(info)(info.ok, info.message, info.event_time[:-1],
                              info.event_index[:-1], info.event_sign[:-1], info.mode_start,
                              info.mode_end, info.counters)
        return x_end, M, info

    monkeypatch.setattr(fm, "_pass", pass_dropping_events_when_loose)
    _, M, _ = fm(x, f, True)
    assert fm.counters.monodromy_fallbacks == 1
    _, M_joint, _ = GearFlowMap(rot_model, 1, rtol=1e-10)(x, f, True)
    np.testing.assert_array_equal(M, M_joint)


def test_newton_shooting_with_the_split_monodromy_finds_the_same_orbit(tr_model):
    """Newton's iterates use the looser monodromy; the fixed point is the residual's."""
    f = 8500.0
    a = gear_periodic_orbit(tr_model, f, transient_periods=20)
    b = gear_periodic_orbit(tr_model, f, transient_periods=20, monodromy_rtol=1e-7)
    assert a.converged and b.converged
    scale = np.abs(a.x0).max()
    assert np.abs(a.x0 - b.x0).max() <= 1e-7 * scale
    assert _nearest_distance(b.multipliers, a.multipliers) <= MU_TOL
    assert b.stable == a.stable


def test_monodromy_rtol_is_validated(rot_model):
    with pytest.raises(CaseError, match="monodromy_rtol"):
        GearFlowMap(rot_model, 1, rtol=1e-10, monodromy_rtol=1e-12)
    with pytest.raises(CaseError, match="monodromy_rtol"):
        GearFlowMap(rot_model, 1, rtol=1e-10, monodromy_rtol=-1.0)
