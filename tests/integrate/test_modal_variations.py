"""Variational equations in modal coordinates (``gear_flow(var_basis=...)``).

An explicit Runge-Kutta method commutes with a constant change of coordinates of a
linear system, so on the same steps the modal monodromy, transformed back, is the
physical one up to rounding, once neither applies a saltation matrix: measured 4e-15
(rotational case at 1800 Hz, six contact events) and 5e-14 (translational, 8500 Hz),
largest entry relative to the largest of M. The physical path forms a saltation
matrix at every contact event from the jump of the computed field, which the event
location leaves at its tolerance (the exact field is continuous there): that moves
its monodromy by 5.1e-10 against the modal one at monodromy_rtol 1e-7. The
tolerances are those values with a margin of 20 to 100.
"""

from __future__ import annotations

import numpy as np
import pytest

import gearbif.integrate.flow as flow
from gearbif.bifurcation import OrbitContinuationOptions
from gearbif.model.case import CaseError
from gearbif.model.casefile import load_case
from gearbif.model.gear_model import build_model
from gearbif.periodic import GearFlowMap, floquet

SAME_STEPS_TOL = 1e-12
SALTATION_TOL = 1e-8
POINTS = [("masoumi2015-rotational", 1800.0), ("masoumi2015-translational", 8500.0)]


@pytest.fixture(scope="module", params=POINTS, ids=lambda p: f"{p[0][11:]}-{p[1]:.0f}")
def near_orbit(request):
    """(model, flow map, state after 20 periods, f): near the period-1 orbit."""
    name, f = request.param
    model = build_model(load_case(name))
    fm = GearFlowMap(model, 1, rtol=1e-10)
    x = model.equilibrium_state()
    for _ in range(20):
        x, _, _ = fm(x, f)
    return model, fm, x, f


def _monodromy(model, fm, x, f, **kw):
    args = fm.args(f)
    mode0 = flow.initial_mode(model, args, 0.0, x)
    return flow.gear_flow(model, args, x, 0.0, 1.0, rtol=1e-7, atol=1e3 * fm.atol, mode0=mode0,
                          V0=np.eye(2 * model.n), **kw)


def test_modal_and_physical_monodromies_agree(near_orbit, monkeypatch):
    model, fm, x, f = near_orbit
    modal = _monodromy(model, fm, x, f, var_basis="modal")
    physical = _monodromy(model, fm, x, f, var_basis="physical")
    assert modal.ok and physical.ok
    # the state takes the same steps and sees the same events: V is not in the step control
    np.testing.assert_array_equal(modal.y_end, physical.y_end)
    np.testing.assert_array_equal(modal.event_index, physical.event_index)
    assert modal.counters[2] == physical.counters[2]
    if model.case.name.endswith("rotational"):
        assert modal.event_index.size >= 2          # the contact losses the point is about
    scale = np.abs(physical.V_end).max()
    assert np.abs(modal.V_end - physical.V_end).max() <= SALTATION_TOL * scale
    # without the physical path's saltation matrices: the same numbers up to rounding
    plain_ctrl = flow.step_control
    monkeypatch.setattr(flow, "step_control",
                        lambda *a, **k: plain_ctrl(*a, **{**k, "continuous_field": True}))
    unsalted = _monodromy(model, fm, x, f, var_basis="physical")
    assert np.abs(modal.V_end - unsalted.V_end).max() <= SAME_STEPS_TOL * scale


def test_the_split_monodromy_multipliers_do_not_depend_on_the_basis(near_orbit):
    model, _, x, f = near_orbit
    kw = dict(rtol=1e-10, monodromy_rtol=1e-7)
    _, M_modal, _ = GearFlowMap(model, 1, **kw)(x, f, True)           # "auto": modal here
    _, M_phys, _ = GearFlowMap(model, 1, var_basis="physical", **kw)(x, f, True)
    mu_m, mu_p = floquet(M_modal)[0], floquet(M_phys)[0]
    assert max(float(np.min(np.abs(mu_p - m))) for m in mu_m) <= 1e-7


def test_auto_keeps_the_physical_basis_where_the_modal_one_would_change_the_result(near_orbit):
    """One column (the one-column product) and V in the step-size control (its error norm
    would be measured in other coordinates) take the physical path, bit for bit."""
    model, fm, x, f = near_orbit
    args = fm.args(f)
    for V0, var_error in ((np.eye(2 * model.n)[:, :1], False), (np.eye(2 * model.n), True)):
        runs = [flow.gear_flow(model, args, x, 0.0, 1.0, rtol=1e-7, atol=1e3 * fm.atol,
                               V0=V0, var_error=var_error, var_basis=b)
                for b in ("auto", "physical")]
        np.testing.assert_array_equal(runs[0].V_end, runs[1].V_end)


def test_bad_bases_are_refused_naming_the_field(rot_model):
    args = rot_model.args(1800.0)
    x = rot_model.equilibrium_state()
    with pytest.raises(CaseError, match="^var_basis: must be one of"):
        flow.gear_flow(rot_model, args, x, 0.0, 1.0, rtol=1e-8, atol=1e-12,
                       V0=np.eye(x.size), var_basis="eigen")
    with pytest.raises(CaseError, match="^var_basis: must be one of"):
        GearFlowMap(rot_model, 1, var_basis="eigen")
    with pytest.raises(CaseError, match="^options.var_basis: must be one of"):
        OrbitContinuationOptions(var_basis="eigen")
    condensed = build_model(load_case("masoumi2015-translational").with_(condense_above_hz=1e5))
    with pytest.raises(CaseError, match="^var_basis: this model has no modal basis"):
        GearFlowMap(condensed, 1, var_basis="modal")
    cargs = condensed.args(3000.0)
    y = condensed.equilibrium_state()
    with pytest.raises(CaseError, match="^var_basis: this model has no modal basis"):
        flow.gear_flow(condensed, cargs, y, 0.0, 0.1, rtol=1e-8, atol=1e-12,
                       V0=np.eye(y.size), var_basis="modal")
    # the default takes the physical product of a condensed model
    fr = flow.gear_flow(condensed, cargs, y, 0.0, 0.1, rtol=1e-8, atol=1e-12, V0=np.eye(y.size))
    assert fr.ok and np.all(np.isfinite(fr.V_end))
