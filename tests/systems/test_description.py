"""System descriptions: validation of bad input, the generated module, derivative defaults."""

import numpy as np
import pytest

from gearbif.model.case import CaseError
from gearbif.systems import FD_JVP_STEP, Event, System, compile_system

RHS = """
def rhs(t, y, p, out):
    out[0] = y[1]
    out[1] = -p[0] * y[1] - y[0] - p[1] * y[0] ** 3 + p[2] * cos(p[3] * t)
"""
JVP = """
def jvp(t, y, p, V, out):
    for j in range(V.shape[1]):
        out[0, j] = V[1, j]
        out[1, j] = -(1.0 + 3.0 * p[1] * y[0] ** 2) * V[0, j] - p[0] * V[1, j]
"""
PARAMS = {"c": 0.1, "k3": 1.0, "F": 0.2, "omega": 1.0}


def duffing(**kw):
    return System(**{"name": "duffing_t", "rhs": RHS, "parameters": PARAMS, "n": 2,
                     "forcing_frequency": "omega", **kw})


@pytest.mark.parametrize("kw, message", [
    ({"name": "not a name"}, "name: must be an identifier"),
    ({"parameters": {"c": float("nan")}}, "parameters.c: must be a finite number"),
    ({"parameters": {}}, "parameters: must be a non-empty dict"),
    ({"rhs": "def rhs(t, y, out):\n    pass\n"}, "rhs: 'rhs' takes 3 arguments"),
    ({"rhs": "x = 1\n"}, "rhs: the source must define exactly one function"),
    ({"rhs": "def rhs(t, y, p, out:\n"}, "rhs: not valid Python"),
    ({"rhs": 3}, "rhs: must be a function or its source text"),
    ({"n": 0}, "n: must be a positive integer"),
    ({"forcing_frequency": "w"}, "forcing_frequency: 'w' is not a parameter"),
    ({"units": {"w": "Hz"}}, "units.w: not a parameter"),
    ({"events": (Event("a", "def h(t, y, p):\n    return y[0]\n"),) * 2},
     "events: names must be unique"),
])
def test_bad_input_names_the_field(kw, message):
    with pytest.raises(CaseError, match=message.replace("(", r"\(")):
        duffing(**kw)


def test_bad_events_name_the_field():
    with pytest.raises(CaseError, match="events.stop.direction: a reset event needs"):
        Event("stop", "def h(t, y, p):\n    return y[0]\n",
              reset="def r(t, y, p, out):\n    out[:] = y\n")
    with pytest.raises(CaseError, match="events.e.direction: must be 0, 1 or -1"):
        Event("e", "def h(t, y, p):\n    return y[0]\n", direction=2)
    with pytest.raises(CaseError, match="parameter: .k9. is not a parameter"):
        duffing().params(k9=1.0)
    with pytest.raises(CaseError, match="parameter: 'q' is not a parameter"):
        duffing().index("q")


def test_parameters_in_user_units_and_period():
    s = duffing()
    p = s.params(omega=2.0)
    assert p.tolist() == [0.1, 1.0, 0.2, 2.0]
    assert s.period(p) == pytest.approx(np.pi)
    assert s.as_dict(p)["omega"] == 2.0 and not s.autonomous


def test_function_source_from_a_python_function():
    def rhs(t, y, p, out):
        out[0] = -p[0] * y[0]

    s = System(name="decay", rhs=rhs, parameters={"a": 2.0}, n=1)
    cs = compile_system(s)
    out = np.empty(1)
    cs.fields.rhs(0.0, np.array([3.0]), np.zeros(1, np.int64), s.params(), out)
    assert out[0] == -6.0


def test_same_source_same_module_new_source_new_module():
    a, b = compile_system(duffing()), compile_system(duffing())
    assert a.source_hash == b.source_hash and a.module_path == b.module_path
    c = compile_system(duffing(jvp=JVP))
    assert c.source_hash != a.source_hash
    assert (a.module_path / "fields.py").read_text().count("@njit(") >= 5


def test_finite_difference_jvp_accuracy():
    """The default J V against the analytic one: within the documented ~1e-10 (relative)."""
    fd, exact = compile_system(duffing()), compile_system(duffing(jvp=JVP))
    rng = np.random.default_rng(1)
    p = duffing().params()
    mode = np.zeros(1, np.int64)
    worst = 0.0
    for _ in range(20):
        y = rng.normal(size=2) * 2
        V = np.ascontiguousarray(rng.normal(size=(2, 3)))
        a, b = np.empty((2, 3)), np.empty((2, 3))
        fd.fields.jvp(0.3, y, mode, p, V, a)
        exact.fields.jvp(0.3, y, mode, p, V, b)
        worst = max(worst, np.abs(a - b).max() / (np.abs(b).max() * (1 + np.abs(y).max())))
    print("worst relative error of the FD jvp", worst, "eps", FD_JVP_STEP)
    assert worst < 1e-9


def test_event_gradient_and_reset_jacobian_defaults():
    ev = Event("stop", "def h(t, y, p):\n    return p[0] - y[0] + 0.5 * t * y[1]\n",
               direction=-1, reset="def r(t, y, p, out):\n    out[0] = y[0]\n"
                                   "    out[1] = -p[1] * y[1]\n")
    s = System(name="stopper", rhs="def rhs(t, y, p, out):\n    out[0] = y[1]\n"
                                   "    out[1] = -y[0]\n",
               parameters={"d": 1.0, "r": 0.7}, n=2, events=(ev,))
    cs = compile_system(s)
    p = s.params()
    y = np.array([0.3, -1.2])
    g = np.empty(3)
    cs.fields.event_grad(0, 2.0, y, np.ones(1, np.int64), p, g)
    np.testing.assert_allclose(g, [-1.0, 1.0, -0.6], atol=1e-10)
    R = np.empty((2, 2))
    cs.fields.reset_jacobian(0, 2.0, y, p, R)
    np.testing.assert_allclose(R, [[1.0, 0.0], [0.0, -0.7]], atol=1e-10)
    assert cs.initial_mode(0.0, y, p).tolist() == [1]
