"""A condensed model reproduces the full model's responses, orbits and special points.

The condensation (``condense_above_hz = 1e5``: the ring rotation, 183 kHz,
25 times the highest excitation harmonic here) neglects the inertia of a
coordinate whose support is 40-100 times stiffer than the meshes. Its error
is a modelling error, deterministic and the same on any machine: the bounds
below are the measured differences with a margin of 5-10.
"""

from __future__ import annotations

import numpy as np
import pytest

from gearbif import build_model, load_case
from gearbif.analysis.condensation_error import condensation_error
from gearbif.analysis.lyapunov import gear_damping_trace
from gearbif.bifurcation.orbit_branch import continue_orbits
from gearbif.integrate.result import SimulationOptions
from gearbif.kernels import gear as gk
from gearbif.periodic.gear_orbits import gear_periodic_orbit

CASE = load_case("masoumi2015-translational")
FULL = build_model(CASE)
CONDENSED = build_model(CASE.with_(condense_above_hz=1e5))


def test_steady_state_with_contact_loss_matches_the_full_model():
    opts = SimulationOptions(transient_periods=300, periods=20, rtol=1e-8)
    err = condensation_error(CONDENSED, 2100.0, options=opts)
    assert err.status == "ok"
    # measured: RMS within 1.9e-5 (a mesh force), contact fractions identical, 6.8x fewer steps
    assert err.max_rms_relative < 2e-4
    assert err.rms_relative["sun.theta"] < 1e-5
    assert err.contact_difference < 1e-3
    assert err.steps_ratio > 3.0
    assert "against the full model" in err.report()


def test_periodic_orbit_and_multipliers_match_the_full_model():
    a = gear_periodic_orbit(FULL, 3000.0)
    b = gear_periodic_orbit(CONDENSED, 3000.0)
    assert a.status == b.status == "converged"
    assert len(b.multipliers) == len(a.multipliers) - 2
    # the two removed multipliers belong to the ring-rotation mode, damped to ~0 in a period
    ma = np.sort(np.abs(a.multipliers))[::-1][:12]
    mb = np.sort(np.abs(b.multipliers))[::-1][:12]
    assert np.max(np.abs(ma - mb)) < 1e-5          # measured 9e-7
    assert b.counters["steps"] < a.counters["steps"] / 2


@pytest.mark.slow
def test_grazing_and_neimark_sacker_points_within_1e6_of_the_full_model():
    pa = continue_orbits(FULL, 7500.0, 7300.0)
    pb = continue_orbits(CONDENSED, 7500.0, 7300.0)
    kinds_a = sorted((s.kind, s.mesh or "") for s in pa.special_points)
    kinds_b = sorted((s.kind, s.mesh or "") for s in pb.special_points)
    assert kinds_a == kinds_b and len(kinds_a) >= 4     # ring-planet grazings, an NS point
    for sa in pa.special_points:
        sb = next(s for s in pb.special_points if (s.kind, s.mesh) == (sa.kind, sa.mesh))
        # measured 2.7e-7 (grazing at 7345.27 Hz) and 5.3e-7 (NS at 7324.00 Hz)
        assert abs(sb.mesh_frequency_hz / sa.mesh_frequency_hz - 1.0) < 1e-6


def test_damping_trace_is_the_trace_of_the_condensed_jacobian():
    f = 3000.0
    args = CONDENSED.args(f)
    n = CONDENSED.n
    y = np.zeros(2 * n)
    mode = np.ones(CONDENSED.n_mesh, dtype=np.int64)
    J = np.empty((2 * n, 2 * n))
    gk.gear_jacobian(0.3, y, mode, args, J)
    # kernel time is mesh cycles: tr J per cycle = tr J per second / f_m
    assert np.trace(J) * f == pytest.approx(gear_damping_trace(CONDENSED), rel=1e-10)
    assert gear_damping_trace(CONDENSED) != pytest.approx(gear_damping_trace(FULL), rel=1e-6)
