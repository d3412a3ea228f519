"""Load-dependent mesh stiffness tables: interpolation, case-file keys, the model at a torque."""

from __future__ import annotations

import pickle
import tomllib

import numpy as np
import pytest
import tomli_w

from gearbif.model.case import CaseError
from gearbif.model.casefile import builtin_case_path, dumps_case, load_case, loads_case
from gearbif.model.gear_model import build_model, static_equilibrium
from gearbif.model.stiffness_table import StiffnessTable, case_at_torque

TORQUES = (300.0, 500.0, 800.0, 1130.0, 1500.0)


def poly_table(torques, degree, extrapolate=False) -> tuple[StiffnessTable, callable]:
    """A table whose coefficients are polynomials of the torque of the given degree."""
    rng = np.random.default_rng(degree)
    c = rng.normal(size=(degree + 1, 5))   # columns: mean, cos1, cos2, sin1, sin2

    def exact(T):
        x = T / 1000.0
        v = sum(c[p] * x**p for p in range(degree + 1))
        return 6e8 + 1e7 * v[0], 1e7 * v[1:3], 1e7 * v[3:5]

    rows = [exact(T) for T in torques]
    table = StiffnessTable(torques=tuple(torques), mean=tuple(float(r[0]) for r in rows),
                           cos=tuple(tuple(r[1]) for r in rows),
                           sin=tuple(tuple(r[2]) for r in rows), extrapolate=extrapolate)
    return table, exact


# --------------------------------------------------------------------------- interpolation
@pytest.mark.parametrize("nodes", [1, 2, 3, 4, 5])
def test_exact_at_the_nodes(nodes):
    table, _ = poly_table(TORQUES[:nodes], 3)
    for j, T in enumerate(table.torques):
        mean, cos, sin = table.at(T)
        assert mean == table.mean[j]
        assert tuple(cos) == table.cos[j] and tuple(sin) == table.sin[j]


@pytest.mark.parametrize("nodes, degree", [(1, 0), (2, 1), (3, 2), (4, 3), (5, 3)])
def test_polynomials_of_the_interpolation_degree_are_reproduced(nodes, degree):
    """Constant / line / parabola / not-a-knot cubic spline reproduce polynomials of their degree."""
    table, exact = poly_table(TORQUES[:nodes], degree, extrapolate=True)
    for T in np.linspace(200.0, 1700.0, 31):
        mean, cos, sin = table.at(T)
        m0, c0, s0 = exact(T)
        assert mean == pytest.approx(m0, rel=1e-12)
        np.testing.assert_allclose(cos, c0, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(sin, s0, rtol=1e-9, atol=1e-6)


def test_spline_is_c2_and_not_c3_at_interior_nodes():
    """Smooth between nodes: value, slope and curvature continuous; the third derivative jumps."""
    torques = TORQUES
    mean = (5.0e8, 5.6e8, 5.9e8, 6.2e8, 6.3e8)
    table = StiffnessTable(torques=torques, mean=mean)
    h = 1e-3
    for T in torques[1:-1]:
        for order in (0, 1, 2):
            left = table.derivative(T - h, order)[0]
            right = table.derivative(T + h, order)[0]
            # continuous: the change across the node is bounded by 2 h max|next derivative|
            bound = 2 * h * max(abs(table.derivative(T - h, order + 1)[0]),
                                abs(table.derivative(T + h, order + 1)[0]))
            assert abs(right - left) <= 1.01 * bound + 1e-9 * abs(left)
    # the third derivative is piecewise constant and jumps at the 2nd..(n-1)th interior node
    # except where not-a-knot removes the knot (second and second-to-last nodes)
    T = torques[2]
    jump = table.derivative(T + h, 3)[0] - table.derivative(T - h, 3)[0]
    assert abs(jump) > 1e-6 * abs(table.derivative(T + h, 3)[0])
    # finite differences of at() agree with the spline derivative between nodes
    T = 650.0
    fd = (table.at(T + 1e-2)[0] - table.at(T - 1e-2)[0]) / 2e-2
    assert fd == pytest.approx(table.derivative(T, 1)[0], rel=1e-6)


def test_outside_the_range_is_refused_unless_asked():
    table, exact = poly_table((300.0, 700.0, 1130.0), 2)
    with pytest.raises(CaseError) as info:
        table.at(2000.0, "meshes.sun_planet.stiffness_table")
    assert str(info.value) == ("meshes.sun_planet.stiffness_table: torque 2000 N·m outside the "
                               "table range [300, 1130] (set extrapolate = true to allow)")
    with pytest.raises(CaseError, match="outside the table range"):
        table.at(299.999)
    wide = StiffnessTable(table.torques, table.mean, table.cos, table.sin, extrapolate=True)
    assert wide.at(2000.0)[0] == pytest.approx(exact(2000.0)[0], rel=1e-12)


def test_table_validation_and_pickling():
    with pytest.raises(CaseError, match="strictly ascending"):
        StiffnessTable(torques=(500.0, 300.0), mean=(1e8, 1e8))
    with pytest.raises(CaseError, match="one value per torque"):
        StiffnessTable(torques=(300.0, 500.0), mean=(1e8,))
    with pytest.raises(CaseError, match="same number of harmonics"):
        StiffnessTable(torques=(300.0, 500.0), mean=(1e8, 1e8), cos=((1.0,), (1.0,)),
                       sin=((1.0, 2.0), (1.0, 2.0)))
    table, _ = poly_table(TORQUES, 3)
    table.at(600.0)   # builds the cached spline
    again = pickle.loads(pickle.dumps(table))
    assert again == table and again.at(600.0)[0] == table.at(600.0)[0]
    assert not table.is_constant
    assert StiffnessTable((1.0, 2.0), (3e8, 3e8)).is_constant


# --------------------------------------------------------------------------- case file
def table_case_dict(extrapolate=None) -> dict:
    data = tomllib.loads(builtin_case_path("masoumi2015-translational").read_text())
    sp = data["meshes"]["sun_planet"]
    cos, sin = sp.pop("cos"), sp.pop("sin")
    k = sp.pop("mean_stiffness")
    factors = (0.85, 0.93, 1.0, 1.04)
    sp["stiffness_table"] = {"torque": [300.0, 700.0, 1130.0, 1500.0],
                             "mean": [f * k for f in factors],
                             "cos": [[f * c for c in cos] for f in factors],
                             "sin": [[f * s for s in sin] for f in factors]}
    if extrapolate is not None:
        sp["stiffness_table"]["extrapolate"] = extrapolate
    return data


def error_of(data: dict) -> str:
    with pytest.raises(CaseError) as info:
        loads_case(tomli_w.dumps(data))
    assert "\n" not in str(info.value)
    return str(info.value)


def test_case_file_table_round_trip_and_flat_values():
    case = loads_case(tomli_w.dumps(table_case_dict()))
    paper = load_case("masoumi2015-translational")
    # the flat values are those of the table at the case torque (here a node: the paper's)
    assert case.sun_planet.mean_stiffness == paper.sun_planet.mean_stiffness
    assert case.sun_planet.cos == paper.sun_planet.cos
    text = dumps_case(case)
    assert loads_case(text) == case and dumps_case(loads_case(text)) == text
    assert "mean_stiffness" not in tomllib.loads(text)["meshes"]["sun_planet"]
    assert case.sun_planet.stiffness_table.extrapolate is False
    # between nodes
    data = table_case_dict()
    data["load"]["sun_torque"] = 900.0
    case = loads_case(tomli_w.dumps(data))
    assert case.sun_planet.mean_stiffness == case.sun_planet.stiffness_table.at(900.0)[0]
    assert loads_case(dumps_case(case)) == case


def test_builtin_paper_cases_have_no_table():
    for name in ("masoumi2015-translational", "masoumi2015-rotational"):
        case = load_case(name)
        assert case.sun_planet.stiffness_table is None
        assert case.ring_planet.stiffness_table is None
        assert case_at_torque(case, 300.0) is case


@pytest.mark.parametrize("change, message", [
    (lambda t, m: m.update(mean_stiffness=6e8),
     "meshes.sun_planet.mean_stiffness: must be absent when stiffness_table is given"),
    (lambda t, m: t.update(torque=[300.0, 300.0, 1130.0, 1500.0]),
     "meshes.sun_planet.stiffness_table.torque: must be strictly ascending"),
    (lambda t, m: t.update(torque=[-1.0, 700.0, 1130.0, 1500.0]),
     "meshes.sun_planet.stiffness_table.torque[0]: must be a finite number >= 0, got -1.0"),
    (lambda t, m: t.update(mean=[6e8, 6e8]),
     "meshes.sun_planet.stiffness_table.mean: needs one value per torque (4), got 2"),
    (lambda t, m: t.update(mean=[6e8, 0.0, 6e8, 6e8]),
     "meshes.sun_planet.stiffness_table.mean[1]: must be a positive finite number, got 0.0"),
    (lambda t, m: t["cos"].pop(),
     "meshes.sun_planet.stiffness_table.cos: needs one row per torque (4), got 3"),
    (lambda t, m: t["cos"][2].pop(),
     "meshes.sun_planet.stiffness_table.cos[2]: length 4 differs from cos[0] (length 5)"),
    (lambda t, m: t.pop("sin"),
     "meshes.sun_planet.stiffness_table.sin: missing (cos has 5 harmonics)"),
    (lambda t, m: t.update(extrapolate=1),
     "meshes.sun_planet.stiffness_table.extrapolate: must be true or false, got 1"),
    (lambda t, m: t.update(torques=[1.0]),
     "meshes.sun_planet.stiffness_table.torques: unknown key (did you mean 'torque'?)"),
    (lambda t, m: t.pop("torque"),
     "meshes.sun_planet.stiffness_table.torque: missing (required)"),
])
def test_case_file_table_errors(change, message):
    data = table_case_dict()
    mesh = data["meshes"]["sun_planet"]
    change(mesh["stiffness_table"], mesh)
    assert error_of(data).startswith(message)


def test_case_torque_outside_the_table():
    data = table_case_dict()
    data["load"]["sun_torque"] = 2000.0
    assert error_of(data) == ("meshes.sun_planet.stiffness_table: torque 2000 N·m outside the "
                              "table range [300, 1500] (set extrapolate = true to allow)")
    data = table_case_dict(extrapolate=True)
    data["load"]["sun_torque"] = 2000.0
    case = loads_case(tomli_w.dumps(data))
    assert case.sun_planet.mean_stiffness > 0


# --------------------------------------------------------------------------- model at a torque
def test_model_at_a_torque_matches_a_model_built_there():
    """args(f, T): stiffness and modal damping at T, reference state of the case torque."""
    case = loads_case(tomli_w.dumps(table_case_dict()))
    model = build_model(case)
    for T in (300.0, 555.0, 1300.0):
        there = build_model(case.with_(sun_torque=T))
        arrays, par, _ = model.args(2000.0, T)
        assert par[1] == T
        for key in ("kbar", "kc", "ks", "c", "cswitch", "b", "w", "minv", "kb"):
            np.testing.assert_allclose(getattr(arrays, key), getattr(there.arrays, key),
                                       rtol=1e-12, atol=1e-12 * np.max(np.abs(there.arrays.c)))
        # same reference state as the model's own arrays
        np.testing.assert_array_equal(arrays.dref, model.arrays.dref)
        np.testing.assert_array_equal(arrays.f0, model.arrays.f0)
        assert arrays.t_ref[0] == model.torque_ref
        np.testing.assert_allclose(model.at_torque(T).modal.frequencies_hz,
                                   there.modal.frequencies_hz, rtol=1e-12)
        # the static equilibrium at T uses the stiffness at T
        y = model.equilibrium_state(T)
        np.testing.assert_allclose(y[:model.n] + model.equilibrium.q, there.equilibrium.q,
                                   rtol=1e-10, atol=1e-15)
        wrong = static_equilibrium(model.lin, T).q   # stiffness of the case torque
        elastic = model.lin.w @ there.equilibrium.q - 0.3e-3   # static mesh deflections D - b
        assert np.max(np.abs(model.lin.w @ wrong - 0.3e-3 - elastic)) > 1e-2 * np.max(elastic)
        assert model.args(2000.0, T)[0].arrays is arrays.arrays   # cached
    assert model.args(2000.0, 1130.0)[0].arrays is model.arrays
    lowest = model.at_torque(300.0).modal.frequencies_hz[0]
    assert lowest < model.modal.frequencies_hz[0]   # softer at low load


def test_no_table_no_change():
    model = build_model(load_case("masoumi2015-translational"))
    assert not model.torque_dependent
    for T in (0.0, 300.0, 5000.0):
        assert model.args(1000.0, T)[0].arrays is model.arrays
        assert model.at_torque(T).lin is model.lin
    assert not model._torque_cache
