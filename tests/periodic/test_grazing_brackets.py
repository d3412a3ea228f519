"""Grazing margins from one integration: known brackets and a flow-map pass sampled for them.

The integrator's steps do not depend on where output is requested, so the brackets of a
nearby orbit sampled with the coarse samples (``refine_hint``), and a flow-map pass that
also produces the orbit samples (``GearFlowMap.sampled``, the continuation's final
residual), give the same samples and margins as the two separate integrations, and the
same end state as the plain map.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gearbif.model.case import CaseError
from gearbif.periodic import (FlowCounters, GearFlowMap, grazing_margins,
                              orbit_samples_and_margins)
from gearbif.periodic.grazing import sample_grid, sampled_orbit

F_LOSS = 1800.0        # rotational case: ring-planet contact loss once per mesh period
                       # (rot_model, rot_orbit at F_LOSS: conftest.py)


def _same(a, b):
    for name in ("loss", "back", "loss_tau", "back_tau"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_known_brackets_give_the_same_margins_in_one_integration(rot_model, rot_orbit):
    plain = FlowCounters()
    g = grazing_margins(rot_model, rot_orbit, counters=plain)
    assert g.second_pass and g.refined and plain.flow_evaluations == 2
    hinted = FlowCounters()
    h = grazing_margins(rot_model, rot_orbit, refine_hint=g.refined, counters=hinted)
    _same(g, h)
    assert not h.second_pass and hinted.flow_evaluations == 1
    # a nearby orbit: its minima sit at the same samples (or the neighbours given with them)
    near = dataclasses.replace(rot_orbit, x0=rot_orbit.x0 * (1 + 1e-4))
    wide = {(i + d) % 200 for i in g.refined for d in (-1, 0, 1)}
    _same(grazing_margins(rot_model, near), grazing_margins(rot_model, near, refine_hint=wide))
    # a wrong hint costs the second integration, not the result
    wrong = grazing_margins(rot_model, rot_orbit, refine_hint=[(i + 50) % 200 for i in g.refined])
    _same(g, wrong)
    assert wrong.second_pass
    with pytest.raises(CaseError, match="refine_hint"):
        grazing_margins(rot_model, rot_orbit, refine_hint=[200])


def test_a_sampled_flow_map_pass_is_the_plain_map_and_the_monitor_integration(rot_model,
                                                                                rot_orbit):
    fm = GearFlowMap(rot_model, 1, rtol=rot_orbit.tolerances["rtol"])
    x = rot_orbit.x0 * (1 + 1e-6)
    x_end, _, info = fm(x, F_LOSS)
    grid = sample_grid(1, 64, 200, ())
    x_sampled, info_sampled, fr = fm.sampled(x, F_LOSS, grid.tau)
    np.testing.assert_array_equal(x_sampled, x_end)
    np.testing.assert_array_equal(info_sampled.event_index, info.event_index)
    orbit = dataclasses.replace(rot_orbit, x0=x, tolerances=fm.tolerances())
    s0, g0 = orbit_samples_and_margins(rot_model, orbit, 64)
    s1, g1 = sampled_orbit(rot_model, orbit, grid, fr)
    np.testing.assert_array_equal(s1.q, s0.q)
    np.testing.assert_array_equal(s1.contact, s0.contact)
    assert s1.rms("sun.u") == s0.rms("sun.u")
    _same(g0, g1)
    # the split monodromy at (x, f) reuses the sampled pass as its end state
    fm_split = GearFlowMap(rot_model, 1, rtol=1e-9, monodromy_rtol=1e-7)
    fm_split.sampled(x, F_LOSS, grid.tau)
    before = fm_split.counters.flow_evaluations
    fm_split(x, F_LOSS, True)
    assert fm_split.counters.flow_evaluations - before == 1


def test_sample_grid_orders_the_groups(rot_model):
    grid = sample_grid(2, 8, 10, (3,), refine_points=4)
    assert np.all(np.diff(grid.tau) >= 0) and np.all((grid.tau >= 0) & (grid.tau < 2))
    np.testing.assert_allclose(grid.tau[grid.samples], np.arange(16) / 8)
    np.testing.assert_allclose(grid.tau[grid.coarse], np.arange(20) / 10)
    np.testing.assert_allclose(grid.tau[grid.brackets[3]], 0.3 + (np.arange(5) - 2) * 0.05)
    with pytest.raises(CaseError, match="margin_samples_per_period"):
        sample_grid(1, 8, 0)
