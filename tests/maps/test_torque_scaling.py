"""Maps use the torque-proportional law where it holds (issue 7) and compute where it fails."""

import numpy as np
import pytest

from gearbif.analysis.verdict import VerdictOptions
from gearbif.maps import compute_map
from gearbif.maps.grid import MapGrid
from gearbif.maps.point import MapOptions
from gearbif.model import load_case

# these tests check the scaling law and contact measures, not verdicts: a small evidence
# budget (a point it cannot resolve is undetermined, which is all these tests need)
BASE = dict(verdict=VerdictOptions(transient_periods=100, max_periods=150, record_periods=20,
                                   rtol=1e-10))
# the load-dependent maps need only the recorded RMS and contact fractions: no shooting and
# no evidence budget (their points are undetermined, which is not what these tests check)
RECORD_ONLY = dict(transient_periods=100, shooting=False, max_periods=0)


def _maps(tmp_path, name, freq, torque):
    case = load_case(name)
    grid = MapGrid.from_specs(case, torque=torque, mesh_frequency=freq)
    scaled = compute_map(case, grid, MapOptions(**BASE), tmp_path / "scaled", workers=0, progress=False)
    full = compute_map(case, grid, MapOptions(**BASE, torque_scaling=False), tmp_path / "full",
                       workers=0, progress=False)
    return grid, scaled, full


@pytest.mark.slow
def test_scaled_rows_equal_computed_rows(tmp_path):
    # 1500-2200 Hz on the rotational model includes contact loss near 1800 Hz
    grid, scaled, full = _maps(tmp_path, "masoumi2015-rotational", "1500:2200:4", "300:1130:3")
    assert scaled.counters["torque_scaling"]["reference_torque"] == 1130.0
    assert scaled.counters["computed"] == 8 and full.counters["computed"] == 24
    assert any(max(p["contact_loss"].values()) > 0 for p in full.points)
    for a, b in zip(scaled.points, full.points):
        assert (a["torque"], a["direction"], a["mesh_frequency_hz"]) == (
            b["torque"], b["direction"], b["mesh_frequency_hz"])
        assert a["rms"] == pytest.approx(b["rms"], rel=1e-7)
        assert (a["regime"], a["period"], a["symmetry"]) == (b["regime"], b["period"], b["symmetry"])
        if a["torque"] != 1130.0:
            assert a["scaled_from_torque"] == 1130.0 and b["scaled_from_torque"] is None
            # a scaled point carries the verdict of the point it is scaled from
            ref = scaled.point(grid.torque.index(1130.0), a["direction"], a["frequency_index"])
            lam = a["scale_factor"]
            same = lambda v: {k: x for k, x in v.items() if k not in ("torque", "measures")}  # noqa: E731
            assert same(a["verdict"]) == same(ref["verdict"]) and a["verdict"]["torque"] == a["torque"]
            assert a["verdict"]["measures"]["rms_sun_u"] == pytest.approx(
                lam * ref["verdict"]["measures"]["rms_sun_u"], rel=1e-14)
            assert a["verdict"]["measures"]["rms_sun_u"] == pytest.approx(
                b["verdict"]["measures"]["rms_sun_u"], rel=1e-7)
        np.testing.assert_allclose(a["final_state"]["q"], b["final_state"]["q"], rtol=1e-7,
                                   atol=1e-12)


@pytest.mark.slow
def test_load_dependent_case_is_computed_not_scaled(tmp_path):
    case = load_case("example-load-dependent")
    grid = MapGrid.from_specs(case, torque="500:1130:2", mesh_frequency="2000:2100:2")
    res = compute_map(case, grid, MapOptions(verdict=VerdictOptions(**RECORD_ONLY,
                                                                    record_periods=20)),
                      tmp_path / "m", workers=0, progress=False)
    scaling = res.counters["torque_scaling"]
    assert scaling["reference_torque"] is None
    assert "stiffness depends on torque" in scaling["reasons"]
    assert all(p["scaled_from_torque"] is None for p in res.points)
    rms = {(p["torque"], p["mesh_frequency_hz"], p["direction"]): p["rms"] for p in res.points}
    ratio = rms[(500.0, 2000.0, "up")] / rms[(1130.0, 2000.0, "up")]
    assert abs(ratio / (500.0 / 1130.0) - 1) > 1e-3      # not a scaled copy


@pytest.mark.slow
def test_load_dependent_map_boundaries_move_with_torque_and_the_report_says_so(tmp_path):
    """Issue 7: on the load-dependent example the contact-loss boundary moves with torque."""
    from gearbif.maps.boundaries import torque_dependence
    from gearbif.plotting.report import build_report

    case = load_case("example-load-dependent")
    grid = MapGrid.from_specs(case, torque="300:1130:2", mesh_frequency="2100:2500:3")
    res = compute_map(case, grid, MapOptions(verdict=VerdictOptions(**RECORD_ONLY,
                                                                       record_periods=30)),
                      tmp_path / "m", workers=0, progress=False)
    loss = {(p["torque"], p["mesh_frequency_hz"]): max(p["contact_loss"].values())
            for p in res.points if p["direction"] == "up"}
    # at 2300 and 2500 Hz the teeth separate at 300 N m but stay in contact at 1130 N m
    assert loss[(300.0, 2300.0)] > 0.05 and loss[(1130.0, 2300.0)] == 0.0
    dep = torque_dependence(res.points)
    assert dep.moves_with_torque and dep.scaled_points == 0
    assert "2300" in dep.summary
    rep = build_report([res], tmp_path / "report.html")
    html = (tmp_path / "report.html").read_text()
    assert "regime boundaries move with torque" in html
