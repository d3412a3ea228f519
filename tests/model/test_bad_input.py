"""Bad input to the model layer: every refusal is one CaseError line naming the field.

Case files and Cases built in Python (``dataclasses.replace``) get the same
checks: nesting depth, physical ranges, a positive mesh stiffness over the whole
mesh cycle, the number of planets (refused with the memory the model would
need), printable names, small static displacements; the mesh frequency and the
initial states are checked against what the model can compute.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
import tracemalloc
import warnings

import numpy as np
import pytest
import tomli_w

from gearbif.model import limits
from gearbif.model.case import CaseError
from gearbif.model.casefile import builtin_case_path, load_case, loads_case, validate_case
from gearbif.model.gear_model import build_model
from gearbif.model.limits import RANGES, check_range, fourier_minimum, model_memory_bytes
from gearbif.model.mesh_stiffness import rectangular_wave_coefficients
from gearbif.model.stiffness_table import StiffnessTable

ROT = "masoumi2015-rotational"
TRANS = "masoumi2015-translational"


def paper_dict(name: str = ROT) -> dict:
    return tomllib.loads(builtin_case_path(name).read_text())


def with_key(data: dict, dotted: str, value) -> dict:
    out = copy.deepcopy(data)
    *path, last = dotted.split(".")
    table = out
    for key in path:
        table = table[key]
    table[last] = value
    return out


def refusal(call, *args) -> str:
    """The one-line CaseError message of ``call(*args)``; any warning fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(CaseError) as info:
            call(*args)
    message = str(info.value)
    assert "\n" not in message
    return message


def file_refusal(data: dict) -> str:
    return refusal(loads_case, tomli_w.dumps(data))


# --------------------------------------------------------------------------- nesting
@pytest.mark.parametrize("text", ["a = " + "[" * 5000 + "]" * 5000 + "\n",
                                  "a = " + "{b = " * 5000 + "1" + "}" * 5000 + "\n"])
def test_deep_nesting_is_refused_before_the_parser(text):
    assert refusal(loads_case, text) == ("case: arrays or inline tables nested too deeply, got "
                                         "5000 levels at line 1 (allowed at most 32)")


def test_nesting_at_the_limit_reaches_the_parser_and_strings_do_not_count():
    at_limit = "a = " + "[" * limits.MAX_NESTING + "]" * limits.MAX_NESTING + "\n"
    assert refusal(loads_case, at_limit) == "a: unknown key"
    text = tomli_w.dumps(with_key(paper_dict(), "name", "[" * 100 + "{" * 100))
    text = text.replace("[gearbox]", "# " + "[" * 100 + "\n[gearbox]")
    assert limits.toml_nesting_depth(text)[0] == 1
    assert loads_case(text).name == "[" * 100 + "{" * 100


# --------------------------------------------------------------------------- ranges
RANGE_CASES = [
    ("bodies.sun.base_radius", 1e300,
     "bodies.sun.base_radius: out of range, got 1e+300 m (allowed 1e-05 to 100 m)"),
    ("bodies.carrier.radius", 1e-300,
     "bodies.carrier.radius: out of range, got 1e-300 m (allowed 1e-05 to 100 m)"),
    ("bodies.sun.mass", 1e300,
     "bodies.sun.mass: out of range, got 1e+300 kg (allowed 1e-06 to 1e+07 kg)"),
    ("bodies.planet.inertia_over_r2", 1e-300,
     "bodies.planet.inertia_over_r2: out of range, got 1e-300 kg (allowed 1e-06 to 1e+07 kg)"),
    ("bodies.ring.bearing_stiffness", 1e300,
     "bodies.ring.bearing_stiffness: out of range, got 1e+300 N/m (allowed 0 to 1e+14 N/m)"),
    ("bodies.carrier.torsional_stiffness", 1e300,
     "bodies.carrier.torsional_stiffness: out of range, got 1e+300 N m/rad "
     "(allowed 0 to 1e+14 N m/rad)"),
    ("bodies.sun.bearing_damping", 1e300,
     "bodies.sun.bearing_damping: out of range, got 1e+300 N s/m (allowed 0 to 1e+11 N s/m)"),
    ("meshes.sun_planet.mean_stiffness", 1e300,
     "meshes.sun_planet.mean_stiffness: out of range, got 1e+300 N/m "
     "(allowed 1000 to 1e+14 N/m)"),
    ("meshes.ring_planet.mean_stiffness", 1e-300,
     "meshes.ring_planet.mean_stiffness: out of range, got 1e-300 N/m "
     "(allowed 1000 to 1e+14 N/m)"),
    ("meshes.ring_planet.cos", [1e300, 0.0, 0.0, 0.0, 0.0],
     "meshes.ring_planet.cos[0]: out of range, got 1e+300 N/m (allowed -1e+14 to 1e+14 N/m)"),
    ("meshes.sun_planet.half_backlash", 1e300,
     "meshes.sun_planet.half_backlash: out of range, got 1e+300 m (allowed 0 to 0.01 m)"),
    ("meshes.sun_planet.error_mean", -1e300,
     "meshes.sun_planet.error_mean: out of range, got -1e+300 m (allowed -0.01 to 0.01 m)"),
    ("load.sun_torque", 1e300,
     "load.sun_torque: out of range, got 1e+300 N m (allowed 0 to 1e+09 N m)"),
    ("load.sun_torque", -1130.0,
     "load.sun_torque: must be a finite number >= 0 (reverse drive is not supported: the "
     "static equilibrium and the mesh-force measures assume loaded drive flanks), got -1130.0"),
    ("gearbox.planet_angles_deg", [0.0, 120.0, 1e300],
     "gearbox.planet_angles_deg[2]: out of range, got 1e+300 deg (allowed -720 to 720 deg)"),
    ("gearbox.sun_teeth", 10**12,
     "gearbox.sun_teeth: too many teeth, got 1000000000000 (allowed at most 100000)"),
    ("meshes.sun_planet.cos", [1.0] * 1001,
     "meshes.sun_planet.cos: too many harmonics, got 1001 (allowed at most 1000)"),
]


@pytest.mark.parametrize("key, value, message", RANGE_CASES, ids=[c[0] for c in RANGE_CASES])
def test_values_outside_their_physical_range_are_refused(key, value, message):
    assert file_refusal(with_key(paper_dict(), key, value)) == message


def test_rayleigh_coefficients_have_ranges():
    data = with_key(paper_dict(), "damping", {"rayleigh": {"alpha": 1e300, "beta": 0.0}})
    assert file_refusal(data) == ("damping.rayleigh.alpha: out of range, got 1e+300 1/s "
                                  "(allowed 0 to 1e+06 1/s)")


@pytest.mark.parametrize("kind", sorted(RANGES))
def test_every_range_includes_its_ends_and_nothing_beyond(kind):
    lo, hi, _ = RANGES[kind]
    assert check_range(lo, "x", kind) == lo and check_range(hi, "x", kind) == hi
    for outside in (np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)):
        with pytest.raises(CaseError, match=r"^x: out of range, got "):
            check_range(float(outside), "x", kind)
    if lo == 0.0:   # positive quantities refuse their zero lower end
        with pytest.raises(CaseError, match=r"\(allowed more than 0 to "):
            check_range(0.0, "x", kind, positive=True)


def test_the_ranges_keep_the_model_products_finite():
    """The largest product the assembly forms stays far below the overflow of doubles."""
    k_max = max(RANGES[k][1] for k in ("stiffness", "mesh_stiffness", "torsional_stiffness"))
    r_min = RANGES["length"][0]
    m_min = RANGES["mass"][0]
    worst = max(k_max / r_min**2 / m_min,                 # k_t / r^2 per unit mass
                RANGES["torque"][1] / r_min,               # T / r
                RANGES["mass"][1] * RANGES["length"][1] ** 2)   # m r^2
    assert worst < 1e40 < np.finfo(float).max


# --------------------------------------------------------------------------- stiffness sign
def test_fourier_minimum_of_one_harmonic_is_analytic():
    """k = kbar + a cos(2 pi tau) + b sin(2 pi tau) has min kbar - sqrt(a^2 + b^2)."""
    kbar, a, b = 6e8, -5e8, 3e8
    tau, k = fourier_minimum(kbar, [a], [b])
    assert k == pytest.approx(kbar - math.hypot(a, b), rel=1e-12)
    phase = (math.atan2(b, a) + math.pi) / (2 * math.pi) % 1.0
    assert tau == pytest.approx(phase, abs=1e-9)


def test_fourier_minimum_matches_dense_sampling():
    rng = np.random.default_rng(7)
    tau = np.linspace(0.0, 1.0, 200_001)
    for _ in range(40):
        H = int(rng.integers(1, 25))
        a = rng.normal(size=H) / np.arange(1, H + 1)
        b = rng.normal(size=H) / np.arange(1, H + 1)
        w = 2 * np.pi * np.arange(1, H + 1)
        dense = 1.0 + np.cos(np.outer(tau, w)) @ a + np.sin(np.outer(tau, w)) @ b
        # grid error of the dense minimum: (spacing / 2)^2 / 2 * max |k''|
        slack = (0.5 / 200_000) ** 2 / 2 * float(np.sum(w**2 * np.hypot(a, b)))
        t_min, k_min = fourier_minimum(1.0, a, b)
        assert dense.min() - slack - 1e-12 <= k_min <= dense.min() + 1e-12


def test_fourier_minimum_finds_the_gibbs_undershoot_of_the_rectangular_wave():
    """A truncated step series undershoots by the Wilbraham-Gibbs constant, 8.949 % of the jump."""
    ks, kd = 5e8, 8e8
    mean, a, b = rectangular_wave_coefficients(1.6, ks, kd, 400)
    gibbs = 1.0 / math.pi * 1.851937051982466 - 0.5    # Si(pi) / pi - 1/2
    _, k_min = fourier_minimum(mean, a, b)
    assert (ks - k_min) / (kd - ks) == pytest.approx(gibbs, rel=2e-3)


def test_a_mesh_stiffness_going_negative_is_refused_with_its_minimum():
    data = with_key(paper_dict(), "meshes.ring_planet.cos", [-9e8, 0.0, 0.0, 0.0, 0.0])
    data = with_key(data, "meshes.ring_planet.sin", [0.0] * 5)
    message = file_refusal(data)
    assert message == ("meshes.ring_planet: the mesh stiffness must stay positive over the mesh "
                       "cycle, got a minimum of -4.88e+07 N/m at tau = 0.0000 "
                       "(mean 8.512e+08 N/m; lower the harmonics)")
    # the same series 1 % smaller stays positive and loads
    data = with_key(data, "meshes.ring_planet.cos", [-0.99 * 8.512e8, 0.0, 0.0, 0.0, 0.0])
    assert loads_case(tomli_w.dumps(data)).ring_planet.cos[0] == -0.99 * 8.512e8


def test_a_stiffness_table_row_going_negative_is_refused():
    data = paper_dict()
    mesh = data["meshes"]["sun_planet"]
    for key in ("mean_stiffness", "cos", "sin"):
        del mesh[key]
    mesh["stiffness_table"] = {"torque": [300.0, 1130.0], "mean": [6e8, 6e8],
                               "cos": [[-1e8], [-7e8]], "sin": [[0.0], [0.0]]}
    assert file_refusal(data) == (
        "meshes.sun_planet.stiffness_table: the mesh stiffness must stay positive over the mesh "
        "cycle, got a minimum of -1e+08 N/m at tau = 0.0000 of the row for 1130 N m "
        "(mean 6e+08 N/m; lower the harmonics)")


def test_an_interpolated_stiffness_going_negative_is_refused_at_the_run_torque():
    case = load_case(ROT)
    table = StiffnessTable(torques=(0.0, 1130.0), mean=(6e8, 6e8), cos=((-5e8,), (-5.5e8,)),
                           sin=((0.0,), (0.0,)), extrapolate=True)
    model = build_model(case.with_(sun_planet=dataclasses.replace(case.sun_planet,
                                                                  stiffness_table=table)))
    model.args(1800.0, 2000.0)    # cos = -5.885e8 there: positive
    message = refusal(model.args, 1800.0, 3000.0)   # cos = -6.327e8: negative
    assert message.startswith("meshes.sun_planet.stiffness_table: the mesh stiffness must stay "
                              "positive over the mesh cycle, got a minimum of -3.274e+07 N/m")
    assert "of the stiffness interpolated at 3000 N m" in message


# --------------------------------------------------------------------------- planets, memory
def _with_planets(case, n):
    return case.with_(planets=n, planet_angles_deg=None,
                      sun_planet=dataclasses.replace(case.sun_planet, phase=None),
                      ring_planet=dataclasses.replace(case.ring_planet, phase=None), locked=())


def test_too_many_planets_is_refused_with_the_memory_estimate_before_allocating():
    need = limits.describe_bytes(model_memory_bytes(100_000))
    assert need == "11.5 TB"
    data = paper_dict(TRANS)
    data["gearbox"] = {"planets": 100_000}
    for mesh in data["meshes"].values():
        del mesh["phase"]
    expected = (f"gearbox.planets: too many planets, got 100000 (allowed at most 100; the "
                f"model's matrices alone would need about {need})")
    assert file_refusal(data) == expected
    tracemalloc.start()
    try:
        message = refusal(build_model, _with_planets(load_case(TRANS), 100_000))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert message == f"case '{TRANS}': {expected}"
    assert peak < 50e6        # refused before the 11.5 TB were asked for
    data["gearbox"] = {"planets": 101}
    assert "too many planets, got 101 (allowed at most 100" in file_refusal(data)


@pytest.mark.parametrize("planets", [30, 60])
def test_model_memory_estimate_bounds_the_measured_peak(planets):
    case = _with_planets(load_case(TRANS), planets)
    tracemalloc.start()
    try:
        build_model(case)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = model_memory_bytes(planets)
    assert peak <= estimate <= 2.0 * peak


# --------------------------------------------------------------------------- names
@pytest.mark.parametrize("name, shown", [("bad\x1b[31mred\x07", "'\\x1b'"),
                                         ("spoof\u202etxt.toml", "'\\u202e'"),
                                         ("tab\there", "'\\t'")])
def test_names_must_be_printable(name, shown):
    message = file_refusal(with_key(paper_dict(), "name", name))
    assert message.startswith("name: must hold printable characters only, got ")
    assert message.endswith(f"is {shown})")
    assert not any(ord(c) < 32 or 0x7f <= ord(c) <= 0x9f for c in message)   # escaped
    case = load_case(ROT)
    assert "printable" in refusal(build_model, case.with_(name=name))


def test_descriptions_may_hold_line_ends_and_tabs_but_no_other_control_character():
    ok = loads_case(tomli_w.dumps(with_key(paper_dict(), "description", "a\tb\nc\r\nd")))
    assert ok.description == "a\tb\nc\r\nd"
    message = file_refusal(with_key(paper_dict(), "description", "first\n\x1b]0;title\x07"))
    assert message.startswith("description: must hold printable characters only")
    assert message.endswith("(character 7 is '\\x1b')")


# --------------------------------------------------------------------------- build_model
@pytest.mark.parametrize("change, message", [
    (lambda c: c.with_(sun=dataclasses.replace(c.sun, mass=-1.0)),
     "bodies.sun.mass: must be a positive finite number, got -1.0"),
    (lambda c: c.with_(sun=dataclasses.replace(c.sun, radius=1e300)),
     "bodies.sun.base_radius: out of range, got 1e+300 m (allowed 1e-05 to 100 m)"),
    (lambda c: c.with_(sun_planet=dataclasses.replace(c.sun_planet, mean_stiffness=1e300)),
     "meshes.sun_planet.mean_stiffness: out of range, got 1e+300 N/m (allowed 1000 to 1e+14 N/m)"),
    (lambda c: c.with_(sun_torque=1e300),
     "load.sun_torque: out of range, got 1e+300 N m (allowed 0 to 1e+09 N m)"),
    (lambda c: c.with_(sun_torque=-500.0),
     "load.sun_torque: must be a finite number >= 0 (reverse drive is not supported: the "
     "static equilibrium and the mesh-force measures assume loaded drive flanks), got -500.0"),
    (lambda c: c.with_(sun_planet=dataclasses.replace(c.sun_planet, cos=(-7e8,), sin=(0.0,))),
     "meshes.sun_planet: the mesh stiffness must stay positive over the mesh cycle, got a "
     "minimum of -8.03e+07 N/m at tau = 0.0000 (mean 6.197e+08 N/m; lower the harmonics)"),
])
def test_build_model_validates_a_case_built_in_python(change, message):
    assert refusal(build_model, change(load_case(ROT))) == f"case '{ROT}': {message}"


def test_build_model_holds_the_canonical_case():
    case = load_case(ROT)
    patterned = case.with_(locked=("carrier.*", "ring.*", "planet.x", "planet.y", "sun.x",
                                   "sun.y"))
    model = build_model(patterned)
    assert model.case == validate_case(patterned) == case
    assert refusal(build_model, "masoumi2015-rotational") == "case: expected a Case, got str"


# --------------------------------------------------------------------------- static state
def test_static_displacement_beyond_the_small_displacement_model_is_refused():
    """In drive-side contact q(T) is affine in T: the refusal sits where max|q| = 10% r_min."""
    case = load_case(ROT)
    q1 = build_model(case.with_(sun_torque=500.0)).equilibrium.q
    q2 = build_model(case.with_(sun_torque=1000.0)).equilibrium.q
    slope = (q2 - q1) / 500.0
    limit = 0.1 * case.sun.radius           # the sun has the smallest radius
    i = int(np.argmax(np.abs(slope)))
    T_star = (limit * np.sign(slope[i]) - (q1[i] - 500.0 * slope[i])) / slope[i]
    build_model(case.with_(sun_torque=0.999 * T_star))
    message = refusal(build_model, case.with_(sun_torque=1.001 * T_star))
    assert message.startswith("load.sun_torque: the static displacement of sun.theta under ")
    assert f"(allowed at most {limit:.4g} m, 10% of the smallest radius" in message
    model = build_model(case)
    assert refusal(model.equilibrium_state, 1.001 * T_star).startswith(
        "torque: the static displacement of ")


# --------------------------------------------------------------------------- run-time limits
def test_fastest_rate_is_the_highest_mode_or_the_damping_rate():
    model = build_model(load_case(ROT))     # light modal damping: the highest mode
    assert model.fastest_rate_hz == pytest.approx(model.modal.frequencies_hz.max(), rel=1e-12)
    alpha = RANGES["rayleigh_alpha"][1]     # C = alpha M: M^-1 C = alpha I
    heavy = build_model(load_case(ROT).with_(
        damping=dataclasses.replace(load_case(ROT).damping, kind="rayleigh", modal_ratios=(),
                                    rayleigh_alpha=alpha)))
    assert heavy.fastest_rate_hz == pytest.approx(alpha / (2 * np.pi), rel=1e-9)


def test_mesh_frequency_outside_the_computable_window_is_refused():
    model = build_model(load_case(ROT))
    rate = model.fastest_rate_hz
    lo, hi = rate / 1e4, rate * 1e4
    assert model.par(lo)[0] == lo and model.par(hi)[0] == hi
    window = f"(allowed {lo:.4g} to {hi:.4g} Hz, within a factor 10000 of its fastest rate " \
             f"{rate:.4g} Hz; "
    for f in (1e-300, 1e-3, 0.999 * lo):
        message = refusal(model.par, f)
        assert message.startswith(f"mesh_frequency_hz: too low for this model, got {f:.4g} Hz "
                                  + window)
    for f in (1.001 * hi, 1e300):
        assert refusal(model.par, f).startswith(
            f"mesh_frequency_hz: too high for this model, got {f:.4g} Hz " + window)
    assert refusal(model.par, 1800.0, 1e300) == (
        "torque: out of range, got 1e+300 N m (allowed 0 to 1e+09 N m)")


def test_initial_states_beyond_the_model_are_refused():
    model = build_model(load_case(ROT))
    length, speed = model.state_limits()
    assert length == pytest.approx(0.1 * 0.0352)
    assert speed == pytest.approx(2 * np.pi * model.fastest_rate_hz * length)
    q0, v0 = model.equilibrium.q, np.zeros(model.n)
    model.to_kernel_state(np.full(model.n, 0.99 * length), np.full(model.n, 0.99 * speed), 1800.0)
    big = q0.copy()
    big[2] = 1e300
    assert refusal(model.to_kernel_state, big, v0, 1800.0) == (
        f"initial_state.q[planet2.theta]: too large, got 1e+300 m (allowed |q| <= "
        f"{length:.4g} m, 10% of the smallest radius: the model is linearised about the "
        f"nominal geometry)")
    fast = v0.copy()
    fast[0] = -1e300
    assert refusal(model.check_state, q0, fast, "initial").startswith(
        f"initial.v[sun.theta]: too large, got -1e+300 m/s (allowed |v| <= {speed:.4g} m/s")
    assert refusal(model.check_state, q0, v0[:2]) == (
        "initial_state: expected (q, v) with 4 free coordinates each, got shapes (4,) and (2,)")
