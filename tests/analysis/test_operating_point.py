"""Issue 5 acceptance on the full paper model: a periodic and a chaotic point.

The frequencies come from docs/REGIMES.md (found by sweeping, not from the
paper): 5300 Hz is a symmetric period-1 orbit with contact loss every mesh
cycle, 5000 Hz a chaotic attractor on which the cyclic symmetry is broken.

The chaotic point is checked by what holds on any trajectory of the attractor,
not by one machine's trajectory (which the floating point of another machine,
or another tolerance, changes after a few Lyapunov times).  Measured over eight
trajectories (rtol 1e-8 .. 1e-10, three perturbed starts), 1000 + 200 periods:

- lambda_1: with 600 averaging periods 94..116 1/s with standard errors 44..63
  (lambda_1 / error only 1.5..2.7: "> 2 errors" failed on three of them);
  with 2400 periods (seven of the trajectories) 108..125 1/s, lambda_1 / error
  5.7..15, hence LYAPUNOV_PERIODS = 2400 and the bar of 3 standard errors;
- 0-1 test K by its documented rule (maximum over the principal
  observables): 0.976..0.986 against the chaos threshold 0.8;
- sun bearing imbalance 1.84..1.89 of the nominal mesh force, symmetry index
  1.52..1.53, against 0.1 (the symmetric orbit at 5300 Hz gives 2e-14 at rtol
  1e-8..1e-10: round-off, the bars 1e-9 and 1e-8 of the periodic test);
- distinct stroboscopic points 196..200 of 200, against 150.
"""

import numpy as np
import pytest

from gearbif.analysis.operating_point import classify_operating_point
from gearbif.analysis.poincare import count_distinct_points
from gearbif.integrate.result import SimulationOptions
from gearbif.model import build_model, load_case

OPTS = SimulationOptions(transient_periods=1000, periods=200, samples_per_period=50, rtol=1e-9)
LYAPUNOV_PERIODS = 2400
LYAPUNOV_SIGMAS = 3.0


@pytest.fixture(scope="module")
def model():
    return build_model(load_case("masoumi2015-translational"))


@pytest.fixture(scope="module")
def periodic(model):
    return classify_operating_point(model, 5300.0, options=OPTS, lyapunov_periods=300)


@pytest.fixture(scope="module")
def chaotic(model):
    return classify_operating_point(model, 5000.0, options=OPTS, lyapunov_periods=LYAPUNOV_PERIODS)


@pytest.mark.slow
def test_periodic_point_is_period_one_and_balanced(periodic):
    rec = periodic.to_dict()
    assert rec["regime"] == "periodic" and rec["period"] == 1
    # exponent clearly negative (the orbit's largest Floquet exponent is about -113 1/s)
    assert rec["largest_lyapunov"] < -2 * rec["largest_lyapunov_error"] < 0
    sim = periodic.simulation
    x = sim.coordinate("sun.u")[:: sim.samples_per_period]
    assert count_distinct_points(x[:, None], 1e-6 * np.std(sim.coordinate("sun.u"))) == 1
    # balanced: the sun bearing force is at solver-noise level
    assert rec["imbalance_force_rms_relative"] < 1e-9
    assert rec["symmetry_index"] < 1e-8
    assert any(fr["separated"] > 0 for fr in rec["contact"].values())   # it does lose contact


@pytest.mark.slow
def test_chaotic_point_breaks_the_symmetry(chaotic):
    rec = chaotic.to_dict()
    assert rec["regime"] == "chaotic"
    assert rec["largest_lyapunov"] > LYAPUNOV_SIGMAS * rec["largest_lyapunov_error"] > 0
    sim = chaotic.simulation
    strobe = sim.coordinate("sun.u")[:: sim.samples_per_period]
    assert count_distinct_points(strobe[:, None], 1e-4 * np.std(strobe)) > 150
    # the 0-1 test as the classifier runs it: stroboscopic samples, several principal observables
    evidence = rec["evidence"]
    assert evidence["zero_one"]["status"] == "ok" and evidence["zero_one_source"] == "computed"
    assert evidence["zero_one_K"] > 0.8 and evidence["zero_one_category"] == "chaotic"
    # chaos-induced imbalance: a large fraction of the nominal mesh force
    assert rec["imbalance_force_rms_relative"] > 0.1
    assert rec["symmetry_index"] > 0.1


@pytest.mark.slow
def test_classification_is_reproducible(model):
    """Same input, same answer, bit for bit, on one machine (a short record is enough to show it)."""
    short = SimulationOptions(transient_periods=300, periods=120, samples_per_period=20, rtol=1e-9)
    a, b = (classify_operating_point(model, 5000.0, options=short, lyapunov_periods=100).to_dict()
            for _ in range(2))
    for key in ("regime", "period", "largest_lyapunov", "imbalance_force_rms", "confidence", "evidence"):
        assert a[key] == b[key]
