"""Continuation boundaries (fold curves) overlaid on a brute-force map in the report."""

import numpy as np

from gearbif.bifurcation.fold_curve import FoldCurve
from gearbif.analysis.verdict import VerdictOptions
from gearbif.maps import compute_map
from gearbif.maps.grid import MapGrid
from gearbif.maps.point import MapOptions
from gearbif.model import load_case
from gearbif.plotting.report import build_report
from gearbif.plotting.report_maps import map_figures


def test_fold_curve_is_drawn_on_the_map(tmp_path):
    case = load_case("masoumi2015-rotational")
    grid = MapGrid.from_specs(case, torque="500:1130:2", mesh_frequency="1550:1850:3")
    mr = compute_map(case, grid, MapOptions(verdict=VerdictOptions(transient_periods=50, record_periods=10)),
                     tmp_path / "m", workers=0, progress=False)
    # a vertical fold curve (the paper case is torque-proportional: folds do not move)
    curve = FoldCurve("masoumi2015-rotational", "fold", 1, np.full(5, 1600.5),
                      np.linspace(500, 1130, 5), np.zeros((5, 8)), (), "completed", "")
    plain = map_figures(mr, "m")[0]
    overlaid = map_figures(mr, "m", [curve])[0]
    assert overlaid.png != plain.png          # the curve changed the picture
    rep = build_report([mr, curve], tmp_path / "r.html")     # a FoldCurve is a valid input
    html = (tmp_path / "r.html").read_text()
    assert "Speed × torque map" in html and rep.figures >= 2
