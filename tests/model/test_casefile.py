"""TOML case files: round trips, strict validation, locked-DOF expansion, built-ins."""

from __future__ import annotations

import copy
import math
import tomllib

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gearbif.model.case import Body, Case, CaseError, Damping, Mesh
from gearbif.model.limits import RANGES
from gearbif.model.casefile import (
    builtin_case_names,
    builtin_case_path,
    case_from_dict,
    case_to_dict,
    dumps_case,
    expand_locked_dofs,
    load_case,
    loads_case,
    validate_case,
)

BUILTINS = ("masoumi2015-rotational", "masoumi2015-translational")


def base_dict() -> dict:
    """A valid case-file mapping (the translational built-in as parsed TOML)."""
    return tomllib.loads(builtin_case_path("masoumi2015-translational").read_text())


def error_of(data: dict) -> str:
    with pytest.raises(CaseError) as info:
        loads_case(tomli_w.dumps(data))
    message = str(info.value)
    assert "\n" not in message
    return message


# --------------------------------------------------------------------------- built-ins
def test_builtin_names_and_paths():
    assert set(BUILTINS) <= set(builtin_case_names())
    assert builtin_case_names() == sorted(builtin_case_names())
    for name in BUILTINS:
        assert builtin_case_path(name).is_file()
    with pytest.raises(CaseError, match="unknown built-in case 'nope'"):
        builtin_case_path("nope")


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_round_trip(name):
    case = load_case(name)
    text = dumps_case(case)
    assert loads_case(text) == case
    assert dumps_case(loads_case(text)) == text  # canonical text is a fixed point
    assert validate_case(case) == case
    assert case.name == name
    assert case.description.strip()


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_geometry_errata_item_8(name):
    """r_c cos(a_s) = r_bs + r_bp and r_c cos(a_r) = r_br - r_bp to 1e-4 relative."""
    c = load_case(name)
    r_c, r_s, r_p, r_r = c.carrier.radius, c.sun.radius, c.planet.radius, c.ring.radius
    a_s = math.radians(c.sun_planet.pressure_angle_deg)
    a_r = math.radians(c.ring_planet.pressure_angle_deg)
    assert r_c * math.cos(a_s) == pytest.approx(r_s + r_p, rel=1e-4)
    assert r_c * math.cos(a_r) == pytest.approx(r_r - r_p, rel=1e-4)


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_paper_data(name):
    """Values common to both built-ins, against Tables 1-3, 5, Section 5 and ERRATA."""
    c = load_case(name)
    assert c.planets == 3 and c.angles_deg() == (0.0, 120.0, 240.0)
    assert (c.sun_teeth, c.planet_teeth, c.ring_teeth) == (27, 35, 99)
    assert c.sun.radius == pytest.approx(70.40e-3 / 2)
    assert c.planet.radius == pytest.approx(91.26e-3 / 2)
    assert c.ring.radius == pytest.approx(258.130e-3 / 2)
    assert c.carrier.radius == pytest.approx(177.80e-3 / 2)
    assert c.sun_planet.pressure_angle_deg == 24.60
    assert c.ring_planet.pressure_angle_deg == 20.19
    assert c.sun_planet.mean_stiffness == 6.197e8
    assert c.ring_planet.mean_stiffness == 8.512e8  # ERRATA item 7
    assert c.sun_planet.cos[0] == -12.632e7 and c.sun_planet.sin[4] == 0.04e7
    assert c.ring_planet.cos[4] == 0.446e7 and c.ring_planet.sin[0] == 2.342e7
    for mesh in (c.sun_planet, c.ring_planet):
        assert mesh.harmonics == 5 and len(mesh.sin) == 5
        assert mesh.half_backlash == 0.3e-3
        assert mesh.phase == (0.0, 0.0, 0.0)
    assert c.damping == Damping(kind="modal", modal_ratios=(0.027, 0.011, 0.011, 0.0192))
    assert c.sun_torque == 1130.0
    assert c.carrier.inertia_over_r2 == 24.80
    assert c.planet.torsional_stiffness == 0.0 and c.sun.torsional_stiffness == 0.0


def test_builtin_rotational_specifics():
    c = load_case("masoumi2015-rotational")
    assert (c.sun.inertia_over_r2, c.planet.inertia_over_r2) == (3.11, 4.89)
    assert c.planet.mass == 2.64
    free = [d for d in c.dof_names() if d not in c.locked]
    assert free == ["sun.theta", "planet1.theta", "planet2.theta", "planet3.theta"]
    assert c.carrier.torsional_stiffness == 2.19e10


def test_builtin_translational_specifics():
    c = load_case("masoumi2015-translational")
    assert c.locked == ()
    assert (c.sun.mass, c.planet.mass, c.carrier.mass, c.ring.mass) == (1.64, 1.33, 21.82, 1.0)
    assert (c.sun.inertia_over_r2, c.planet.inertia_over_r2, c.ring.inertia_over_r2) == \
        (1.56, 2.46, 1.0)
    assert c.carrier.bearing_stiffness == 2.19e9  # ERRATA item 1
    assert (c.sun.bearing_stiffness, c.planet.bearing_stiffness, c.ring.bearing_stiffness) == \
        (2.19e9, 2.19e9, 2.19e10)
    assert c.ring.torsional_stiffness == c.carrier.torsional_stiffness == 2.19e10  # ERRATA 3


# --------------------------------------------------------------------------- loading
def test_load_from_path_and_missing_file(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(dumps_case(load_case("masoumi2015-rotational")))
    assert load_case(path) == load_case("masoumi2015-rotational")
    assert load_case(str(path)) == load_case(path)
    with pytest.raises(CaseError, match=r"^case file 'x\.toml': not found$"):
        load_case("x.toml")
    with pytest.raises(CaseError, match="is a directory"):
        load_case(tmp_path)


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "x.toml"
    path.write_text("name = \n")
    with pytest.raises(CaseError) as info:
        load_case(path)
    assert str(info.value).startswith(f"{path}: invalid TOML: ")
    assert "line 1" in str(info.value)


def test_errors_from_a_file_start_with_its_name(tmp_path):
    data = base_dict()
    data["bodies"]["sun"]["mass"] = -1.0
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(CaseError) as info:
        load_case(path)
    assert str(info.value) == f"{path}: bodies.sun.mass: must be a positive finite number, got -1.0"


def test_integers_become_floats_and_optional_defaults():
    data = base_dict()
    data["bodies"]["sun"]["mass"] = 2
    del data["bodies"]["sun"]["torsional_stiffness"]
    del data["damping"], data["load"]
    case = loads_case(tomli_w.dumps(data))
    assert case.sun.mass == 2.0 and isinstance(case.sun.mass, float)
    assert case.sun.torsional_stiffness == 0.0
    assert case.damping == Damping(kind="none") and case.sun_torque == 0.0


def test_damping_forms():
    data = base_dict()
    data["damping"] = {"rayleigh": {"alpha": 2, "beta": 1e-6}, "mesh_damping": "contact"}
    assert loads_case(tomli_w.dumps(data)).damping == Damping(
        kind="rayleigh", rayleigh_alpha=2.0, rayleigh_beta=1e-6, mesh_damping="contact")
    data["damping"] = {"kind": "none"}
    assert loads_case(tomli_w.dumps(data)).damping == Damping(kind="none")
    data["damping"] = {"kind": "modal", "modal_ratios": [0.05]}
    assert loads_case(tomli_w.dumps(data)).damping.modal_ratios == (0.05,)


def test_brief_example_is_accepted():
    """The file format as written in the public interface specification."""
    text = """
name = "example"
[gearbox]
planets = 3
planet_angles_deg = [0, 120, 240]
[bodies.sun]
mass = 1.64
inertia_over_r2 = 1.56
base_radius = 0.0352
bearing_stiffness = 2.19e9
torsional_stiffness = 0.0
[bodies.ring]
mass = 1
inertia_over_r2 = 1
base_radius = 0.129065
bearing_stiffness = 2.19e10
torsional_stiffness = 2.19e10
[bodies.planet]
mass = 1.33
inertia_over_r2 = 2.46
base_radius = 0.04563
bearing_stiffness = 2.19e9
[bodies.carrier]
mass = 21.82
inertia_over_r2 = 24.80
radius = 0.0889
bearing_stiffness = 2.19e9
torsional_stiffness = 2.19e10
[meshes.sun_planet]
pressure_angle_deg = 24.6
mean_stiffness = 6.197e8
cos = [-12.632e7, -0.634e7]
sin = [8.462e7, 2.634e7]
half_backlash = 0.3e-3
phase = [0.0, 0.0, 0.0]
[meshes.ring_planet]
pressure_angle_deg = 20.19
mean_stiffness = 8.512e8
cos = [-0.192e7, 0.15e7]
sin = [2.342e7, 0.022e7]
half_backlash = 0.3e-3
[damping]
modal_ratios = [0.027, 0.011, 0.011, 0.0192]
[load]
sun_torque = 1130.0
[constraints]
locked = ["ring.theta", "carrier.theta"]
"""
    case = loads_case(text)
    assert case.planet_angles_deg == (0.0, 120.0, 240.0)
    assert case.ring_planet.phase is None
    assert case.locked == ("ring.theta", "carrier.theta")
    assert loads_case(dumps_case(case)) == case


# --------------------------------------------------------------------------- errors
def _set(path: str, value):
    """Mutation setting a dotted key path of the base mapping."""
    def mutate(d):
        *parents, last = path.split(".")
        for p in parents:
            d = d.setdefault(p, {})
        d[last] = value
    return mutate


def _delete(path: str):
    def mutate(d):
        *parents, last = path.split(".")
        for p in parents:
            d = d[p]
        del d[last]
    return mutate


ERRORS = [
    (_set("bodies.sun.mass", -1.0), "bodies.sun.mass: must be a positive finite number, got -1.0"),
    (_set("bodies.sun.mass", math.nan), "bodies.sun.mass: must be a positive finite number, got nan"),
    (_set("bodies.ring.inertia_over_r2", math.inf),
     "bodies.ring.inertia_over_r2: must be a positive finite number, got inf"),
    (_set("bodies.sun.mass", True),
     "bodies.sun.mass: must be a positive finite number, got true (a boolean)"),
    (_set("bodies.sun.mass", "1.6"),
     "bodies.sun.mass: must be a positive finite number, got '1.6' (a string)"),
    (_set("bodies.sun.mas", 1.0), "bodies.sun.mas: unknown key (did you mean 'mass'?)"),
    (_set("bodies.sun.radius", 1.0), "bodies.sun.radius: unknown key (the sun has 'base_radius'"),
    (_set("bodies.carrier.base_radius", 1.0), "bodies.carrier.base_radius: unknown key"),
    (_set("bodies.moon", {}), "bodies.moon: unknown key"),
    (_set("colour", "red"), "colour: unknown key"),
    (_delete("bodies.sun.mass"), "bodies.sun.mass: missing (required)"),
    (_delete("bodies.ring"), "bodies.ring: missing (required table)"),
    (_delete("name"), "name: missing (required)"),
    (_set("bodies.sun", 3), "bodies.sun: must be a table, got 3"),
    (_set("bodies.planet.bearing_stiffness", -2.0),
     "bodies.planet.bearing_stiffness: must be a finite number >= 0, got -2.0"),
    (_set("bodies.planet.torsional_stiffness", 1e6),
     "bodies.planet.torsional_stiffness: must be 0 or absent (planets have no torsional"),
    (_set("meshes.sun_planet.sin", [1.0, 2.0]),
     "meshes.sun_planet.sin: length 2 differs from cos (length 5)"),
    (_delete("meshes.sun_planet.sin"), "meshes.sun_planet.sin: missing (cos has length 5)"),
    (_set("meshes.sun_planet.cos", [1.0, False, 3.0, 4.0, 5.0]),
     "meshes.sun_planet.cos[1]: must be a finite number, got false (a boolean)"),
    (_set("meshes.sun_planet.phase", [0.0, 0.5]),
     "meshes.sun_planet.phase: needs one value per planet (3), got 2"),
    (_set("meshes.ring_planet.phase", [0.0, 0.5, 1.0]),
     "meshes.ring_planet.phase[2]: must be a number in [0, 1), got 1.0"),
    (_set("meshes.sun_planet.mean_stiffness", 0.0),
     "meshes.sun_planet.mean_stiffness: must be a positive finite number, got 0.0"),
    (_set("meshes.sun_planet.half_backlash", -1e-4),
     "meshes.sun_planet.half_backlash: must be a finite number >= 0, got -0.0001"),
    (_set("meshes.ring_planet.pressure_angle_deg", 95.0),
     "meshes.ring_planet.pressure_angle_deg: must be a number of degrees in (0, 90), got 95.0"),
    (_set("meshes.ring_planet.error_cos", [1e-6]),
     "meshes.ring_planet.error_sin: missing (error_cos has length 1)"),
    (_set("constraints.locked", ["planet7.x"]),
     "constraints.locked: unknown DOF 'planet7.x' (the case has 3 planets)"),
    (_set("constraints.locked", ["sun.z"]), "constraints.locked: unknown DOF 'sun.z'"),
    (_set("constraints.locked", ["ring2.x"]), "constraints.locked: unknown DOF 'ring2.x'"),
    (_set("constraints.locked", "sun.x"),
     "constraints.locked: must be an array of strings, got 'sun.x' (a string)"),
    (_set("constraints.locked", ["sun.x", 4]), "constraints.locked[1]: must be a string, got 4"),
    (_set("gearbox.planets", 0), "gearbox.planets: must be an integer >= 1, got 0"),
    (_set("gearbox.planets", 3.0), "gearbox.planets: must be an integer >= 1, got 3.0"),
    (_set("gearbox.planets", True), "gearbox.planets: must be an integer >= 1, got true"),
    (_set("gearbox.planet_angles_deg", [0.0, 180.0]),
     "gearbox.planet_angles_deg: needs one angle per planet (3), got 2"),
    (_set("gearbox.planet_angles_deg", [0.0, 120.0, 360.0]),
     "gearbox.planet_angles_deg: two planets at the same angle"),
    (_set("gearbox.sun_teeth", 27.5), "gearbox.sun_teeth: must be an integer >= 1, got 27.5"),
    (_set("damping.modal_ratios", [0.02, 1.0]),
     "damping.modal_ratios[1]: must be a number in [0, 1), got 1.0"),
    (_set("damping.modal_ratios", []), "damping.modal_ratios: must hold at least one ratio"),
    (_set("damping.rayleigh", {"alpha": 1.0, "beta": 0.0}),
     "damping: give either modal_ratios or rayleigh, not both"),
    (_set("damping.kind", "none"), "damping.kind: 'none' conflicts with damping.modal_ratios"),
    (_set("damping.kind", "rayleigh"), "damping.kind: 'rayleigh' needs damping.rayleigh"),
    (_set("damping.mesh_damping", "sometimes"),
     "damping.mesh_damping: must be one of 'always', 'contact', got 'sometimes' (a string)"),
    (_set("load.sun_torque", math.inf), "load.sun_torque: must be a finite number >= 0, got inf"),
    (_set("name", ""), "name: must be a non-empty single-line string"),
]


@pytest.mark.parametrize("mutate, expected", ERRORS, ids=[e[1][:48] for e in ERRORS])
def test_validation_errors(mutate, expected):
    data = base_dict()
    mutate(data)
    assert error_of(data).startswith(expected)


def test_rayleigh_needs_alpha_and_beta():
    data = base_dict()
    data["damping"] = {"rayleigh": {"alpha": 1.0}}
    assert error_of(data) == "damping.rayleigh.beta: missing (required)"
    data["damping"] = {"rayleigh": {"alpha": 1.0, "beta": 0.0, "gamma": 1.0}}
    assert error_of(data).startswith("damping.rayleigh.gamma: unknown key")


def test_odd_keys_stay_on_one_line():
    data = base_dict()
    data["bodies"]["sun"]["ma\nss"] = 1.0
    assert error_of(data).startswith('bodies.sun."ma\\nss": unknown key')


def test_dumps_refuses_invalid_case():
    case = load_case("masoumi2015-translational")
    bad = case.with_(sun=Body(mass=-1.0, inertia_over_r2=1.0, radius=0.03))
    with pytest.raises(CaseError, match=r"bodies\.sun\.mass: must be a positive finite number"):
        dumps_case(bad)
    with pytest.raises(CaseError, match=r"bodies\.planet\.torsional_stiffness: must be 0"):
        validate_case(case.with_(planet=Body(1.0, 1.0, 0.04, torsional_stiffness=5.0)))
    with pytest.raises(CaseError, match=r"damping\.kind: must be one of"):
        dumps_case(case.with_(damping=Damping(kind="viscous")))


# --------------------------------------------------------------------------- writing
def test_dump_is_canonical():
    case = load_case("masoumi2015-translational")
    case = case.with_(sun=Body(mass=2, inertia_over_r2=1, radius=0.0352),
                      sun_planet=Mesh(pressure_angle_deg=24.6, mean_stiffness=6e8, phase=None))
    data = tomllib.loads(dumps_case(case))
    sun = data["bodies"]["sun"]
    assert isinstance(sun["mass"], float) and isinstance(sun["inertia_over_r2"], float)
    assert "base_radius" in sun and "radius" not in sun
    assert "radius" in data["bodies"]["carrier"] and "base_radius" not in data["bodies"]["carrier"]
    assert "torsional_stiffness" not in data["bodies"]["planet"]
    assert "phase" not in data["meshes"]["sun_planet"]
    assert "planet_angles_deg" in data["gearbox"]
    assert "planet_angles_deg" not in tomllib.loads(
        dumps_case(case.with_(planet_angles_deg=None)))["gearbox"]
    assert "constraints" not in data
    assert loads_case(dumps_case(case)) == case


def test_dump_writes_expanded_locked():
    case = load_case("masoumi2015-translational")
    canonical = validate_case(case.with_(locked=("carrier.*", "planet.theta")))
    data = tomllib.loads(dumps_case(canonical))
    assert data["constraints"]["locked"] == [
        "planet1.theta", "planet2.theta", "planet3.theta",
        "carrier.x", "carrier.y", "carrier.theta"]


# --------------------------------------------------------------------------- locked DOFs
def test_expand_locked_patterns():
    assert expand_locked_dofs(["planet.x"], 4) == tuple(f"planet{n}.x" for n in range(1, 5))
    assert expand_locked_dofs(["sun.*"], 2) == ("sun.x", "sun.y", "sun.theta")
    assert expand_locked_dofs(["planet2.theta", "planet.theta", "ring.y"], 3) == (
        "ring.y", "planet1.theta", "planet2.theta", "planet3.theta")
    assert expand_locked_dofs([], 3) == ()
    with pytest.raises(CaseError, match=r"unknown DOF 'planet0\.x' \(the case has 1 planet\)"):
        expand_locked_dofs(["planet0.x"], 1)
    with pytest.raises(CaseError, match=r"unknown DOF 'planet01\.x'"):
        expand_locked_dofs(["planet01.x"], 3)


@given(planets=st.integers(1, 6), data=st.data())
def test_expand_locked_is_table7_order_and_union(planets, data):
    bodies = ["sun", "ring", "carrier", "planet"] + [f"planet{k}" for k in range(1, planets + 1)]
    patterns = data.draw(st.lists(st.builds("{}.{}".format, st.sampled_from(bodies),
                                            st.sampled_from(["x", "y", "theta", "*"]))))
    names = expand_locked_dofs(patterns, planets)
    order = _case_with(planets).dof_names()
    assert list(names) == [n for n in order if n in set(names)]  # Table-7 order, no duplicates
    for pattern in patterns:  # each pattern's DOFs are all there ...
        body, axis = pattern.split(".")
        for name in order:
            b, a = name.split(".")
            if (b == body or (body == "planet" and b.startswith("planet"))) and axis in ("*", a):
                assert name in names
    assert expand_locked_dofs(list(names), planets) == names  # ... and the result is a fixed point


def _case_with(planets: int) -> Case:
    return load_case("masoumi2015-translational").with_(
        planets=planets, planet_angles_deg=None,
        sun_planet=Mesh(24.6, 6e8), ring_planet=Mesh(20.19, 8e8))


# --------------------------------------------------------------------------- hypothesis
fraction = st.floats(min_value=0.0, max_value=1.0, exclude_max=True)
teeth = st.none() | st.integers(1, 500)


def in_range(kind: str, positive: bool = False):
    """Floats anywhere in the allowed range of ``limits.RANGES[kind]``."""
    lo, hi, _ = RANGES[kind]
    return st.floats(min_value=lo, max_value=hi, exclude_min=positive and lo == 0.0)


def bodies(planet: bool = False):
    return st.builds(Body, mass=in_range("mass"), inertia_over_r2=in_range("mass"),
                     radius=in_range("length"), bearing_stiffness=in_range("stiffness"),
                     torsional_stiffness=st.just(0.0) if planet else in_range("torsional_stiffness"),
                     bearing_damping=in_range("damping"),
                     torsional_damping=st.just(0.0) if planet else in_range("torsional_damping"))


@st.composite
def meshes(draw, planets: int):
    h = draw(st.integers(0, 6))
    e = draw(st.integers(0, 3))
    mean = draw(in_range("mesh_stiffness"))
    # |a_h| + |b_h| < mean / H keeps k(t) > 0 (sufficient, not necessary)
    harmonic = st.floats(-0.499, 0.499).map(lambda x: x * mean / max(h, 1))
    vec = lambda n, item: st.lists(item, min_size=n, max_size=n).map(tuple)  # noqa: E731
    phase = draw(st.none() | st.lists(fraction, min_size=planets, max_size=planets).map(tuple))
    return Mesh(pressure_angle_deg=draw(st.floats(0.0, 90.0, exclude_min=True, exclude_max=True)),
                mean_stiffness=mean, cos=draw(vec(h, harmonic)), sin=draw(vec(h, harmonic)),
                half_backlash=draw(in_range("backlash")), phase=phase,
                damping=draw(in_range("damping")), error_mean=draw(in_range("error")),
                error_cos=draw(vec(e, in_range("error"))), error_sin=draw(vec(e, in_range("error"))))


dampings = st.one_of(
    st.builds(Damping, kind=st.just("none"), mesh_damping=st.sampled_from(["always", "contact"])),
    st.builds(Damping, kind=st.just("modal"),
              modal_ratios=st.lists(fraction, min_size=1, max_size=8).map(tuple),
              mesh_damping=st.sampled_from(["always", "contact"])),
    st.builds(Damping, kind=st.just("rayleigh"), rayleigh_alpha=in_range("rayleigh_alpha"),
              rayleigh_beta=in_range("rayleigh_beta"),
              mesh_damping=st.sampled_from(["always", "contact"])),
)


def _printable_description(text: str) -> bool:
    return not any(ord(c) < 32 and c not in "\t\n\r" or 0x7f <= ord(c) <= 0x9f for c in text)


@st.composite
def cases(draw):
    n = draw(st.integers(1, 7))
    angles = draw(st.none() | st.lists(st.integers(-360_000, 719_999), min_size=n, max_size=n,
                                       unique_by=lambda k: k % 360_000)
                  .map(lambda ks: tuple(k / 1000.0 for k in ks)))
    dofs = _case_with(n).dof_names()
    locked = draw(st.sets(st.sampled_from(dofs)))
    return Case(
        name=draw(st.text(min_size=1).filter(lambda s: s.strip() and s.isprintable())),
        planets=n, sun=draw(bodies()), ring=draw(bodies()), carrier=draw(bodies()),
        planet=draw(bodies(planet=True)), sun_planet=draw(meshes(n)),
        ring_planet=draw(meshes(n)), damping=draw(dampings), sun_torque=draw(in_range("torque")),
        planet_angles_deg=angles, locked=tuple(d for d in dofs if d in locked),
        description=draw(st.text().filter(_printable_description)), sun_teeth=draw(teeth), planet_teeth=draw(teeth),
        ring_teeth=draw(teeth))


@pytest.mark.filterwarnings("ignore::gearbif.model.case.CaseWarning")   # random geometry
@settings(max_examples=200, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases())
def test_round_trip_of_generated_cases(case):
    text = dumps_case(case)
    assert loads_case(text) == case
    assert validate_case(case) == case
    assert case_from_dict(copy.deepcopy(case_to_dict(case))) == case


# --------------------------------------------------------------------------- geometry warning
@pytest.mark.parametrize("name", builtin_case_names())
def test_builtin_cases_fit_their_radii_to_their_pressure_angles(name):
    """r_c cos a_s = r_bs + r_bp and r_c cos a_r = r_br - r_bp to 3e-5: no warning."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        case = load_case(name)
    r_c, r_s, r_p, r_r = case.carrier.radius, case.sun.radius, case.planet.radius, case.ring.radius
    for alpha, rhs in ((case.sun_planet.pressure_angle_deg, r_s + r_p),
                       (case.ring_planet.pressure_angle_deg, r_r - r_p)):
        lhs = r_c * math.cos(math.radians(alpha))
        assert abs(lhs - rhs) / lhs < 3e-5      # the paper's 5-digit data; tolerance is 1e-3


@pytest.mark.parametrize("key, value, relation", [
    ("bodies.carrier.radius", 0.0895, "r_c cos(alpha_s)"),          # 0.7 % longer
    ("meshes.ring_planet.pressure_angle_deg", 20.5, "r_c cos(alpha_r)"),
    ("bodies.ring.base_radius", 0.1293, "r_br - r_bp"),             # 0.28 % on that side
])
def test_radii_that_do_not_fit_the_pressure_angles_give_one_warning(key, value, relation):
    from gearbif.model.case import CaseWarning

    data = base_dict()
    table, name = key.rsplit(".", 1)
    _at(data, table)[name] = value
    with pytest.warns(CaseWarning) as caught:
        case = loads_case(tomli_w.dumps(data))
    assert case is not None and len(caught) >= 1
    text = str(caught[0].message)
    assert "\n" not in text and relation in text and key in text and "> 0.001" in text


def test_a_mismatch_within_the_tolerance_is_not_warned():
    """0.05 % on the carrier radius (rounding of printed data) is accepted silently."""
    import warnings

    data = base_dict()
    data["bodies"]["carrier"]["radius"] = 0.0889 * 1.0005
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loads_case(tomli_w.dumps(data))


def _at(data: dict, path: str) -> dict:
    for part in path.split("."):
        data = data[part]
    return data
