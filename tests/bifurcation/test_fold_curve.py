"""Two-parameter continuation of folds and grazings through the gear machinery.

(a) The paper's rotational case is positively homogeneous in the torque while
no back-side contact occurs: with w = Delta - b every mesh force is
k(t) max(w, 0) and the load enters linearly, so T -> alpha T maps orbits to
orbits with w -> alpha w. Its fold curve is therefore the vertical line
f = f_fold, and the state on it moves linearly with T.

(b) With a static transmission error (a T-independent excitation) the
homogeneity is broken and the folds move with the torque: the fold located
at T1 = 1130 N m, continued in (f, T), must pass through the fold located
independently by a one-parameter run at T2 = 950 N m; so must the grazing
curve (onset of contact loss on a ring-planet mesh).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gearbif import build_model, load_case
from gearbif.bifurcation import FoldCurveOptions, continue_orbits, fold_curve, grazing_curve
from gearbif.model.case import CaseError

T1, T2 = 1130.0, 950.0


def test_fold_curve_of_the_homogeneous_model_is_vertical(rot_model, rot_branch):
    fold = rot_branch.specials("fold")[1]             # left fold, ~1600.5 Hz
    curve = fold_curve(rot_model, fold, 1300.0, options=FoldCurveOptions(max_steps=20))
    assert curve.status == "bound" and curve.torque[-1] == pytest.approx(1300.0)
    assert len(curve) >= 3
    np.testing.assert_allclose(curve.mesh_frequency_hz, fold.mesh_frequency_hz, rtol=1e-7)
    # state on the curve: affine in T (homogeneity), x(T) = x_b + (T / T1) (x(T1) - x_b)
    x = curve.states
    lam = curve.torque / T1
    slope = (x[-1] - x[0]) / (lam[-1] - lam[0])
    for xi, li in zip(x[1:-1], lam[1:-1]):
        np.testing.assert_allclose(xi, x[0] + (li - lam[0]) * slope,
                                   atol=1e-6 * np.abs(x).max())


@pytest.fixture(scope="module")
def te_model():
    case = load_case("masoumi2015-rotational")
    case = case.with_(name="rotational-with-transmission-error",
                      sun_planet=dataclasses.replace(case.sun_planet, error_cos=(2e-6,),
                                                     error_sin=(0.0,)),
                      ring_planet=dataclasses.replace(case.ring_planet, error_cos=(0.0,),
                                                      error_sin=(1.5e-6,)))
    return build_model(case)


@pytest.fixture(scope="module")
def te_branches(te_model):
    return {T: continue_orbits(te_model, 1500.0, 1900.0, torque=T) for T in (T1, T2)}


@pytest.mark.slow
def test_fold_curves_pass_through_the_folds_located_at_another_torque(te_model, te_branches):
    at1, at2 = te_branches[T1].specials("fold"), te_branches[T2].specials("fold")
    assert len(at1) == 2 and len(at2) == 2
    for f1, f2 in zip(at1, at2):
        # the folds really moved (the check is not trivial) ...
        assert abs(f1.mesh_frequency_hz - f2.mesh_frequency_hz) > 10.0
        curve = fold_curve(te_model, f1, T2)
        assert curve.status == "bound" and curve.torque[-1] == pytest.approx(T2)
        # ... and the curve lands on the fold of the independent run
        assert curve.mesh_frequency_hz[-1] == pytest.approx(f2.mesh_frequency_hz, abs=0.05)
        assert curve.frequency_at(T2) == pytest.approx(f2.mesh_frequency_hz, abs=0.05)
        # on the way the fold frequency varies monotonically (no spurious wiggles)
        d = np.diff(curve.mesh_frequency_hz)
        assert np.all(d < 0) or np.all(d > 0)


@pytest.mark.slow
def test_grazing_curve_passes_through_the_grazing_at_another_torque(te_model, te_branches):
    g1 = next(sp for sp in te_branches[T1].specials("grazing")
              if sp.mesh == "ring-planet1" and sp.entering)
    g2 = next(sp for sp in te_branches[T2].specials("grazing")
              if sp.mesh == "ring-planet1" and sp.entering)
    curve = grazing_curve(te_model, g1, T2)
    assert curve.status == "bound" and curve.kind == "grazing" and curve.mesh == "ring-planet1"
    assert curve.mesh_frequency_hz[-1] == pytest.approx(g2.mesh_frequency_hz, abs=0.05)
    assert abs(g1.mesh_frequency_hz - g2.mesh_frequency_hz) > 10.0


def test_fold_curve_input_errors(rot_model, rot_branch):
    fold = rot_branch.specials("fold")[0]
    graz = rot_branch.specials("grazing")[0]
    with pytest.raises(CaseError, match="fold"):
        fold_curve(rot_model, graz, 1200.0)
    with pytest.raises(CaseError, match="torque_to"):
        fold_curve(rot_model, fold, fold.torque)
    with pytest.raises(CaseError, match="torque_to"):
        fold_curve(rot_model, fold, float("nan"))
    with pytest.raises(CaseError, match="grazing"):
        grazing_curve(rot_model, fold, 1200.0)
