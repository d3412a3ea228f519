"""Modal analysis: paper Tables 4 and 6, mass normalisation, Lin & Parker's mode classes.

Lin & Parker (1999, J. Vib. Acoust. 121) for N equally spaced identical planets
in the 3N+9 model (sun, ring, carrier and N planets, 3 DOFs each): every mode is

- rotational (multiplicity 1): central members only rotate;
- translational (multiplicity 2): central members only translate;
- planet (multiplicity N-3): central members do not move.

Counting: write the planet motions (each in its own radial/tangential frame) as
discrete Fourier harmonics j = 0..N-1 of the planet number. Harmonic 0 (all
planets alike) couples only to the 3 central rotations: 3 + 3 = 6 DOFs, 6
rotational modes. Harmonics 1 and N-1 (a cos/sin pair) couple only to the
central translations: 2 x 3 + 2 x 3 = 12 DOFs, 6 frequencies of multiplicity 2.
Harmonics 2..N-2 (N-3 of them) couple to no central member: each gives the 3
frequencies of the isolated planet (a planet on its meshes and bearing with the
sun, ring and carrier held), i.e. 3 frequencies of multiplicity N-3.
6 + 12 + 3(N-3) = 3N+9; for N = 3 there are no planet modes.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gearbif.model import reference as R
from gearbif.model.assembly import linear_model
from gearbif.model.case import CaseError
from gearbif.model.casefile import load_case, loads_case
from gearbif.model.gear_model import build_model
from gearbif.model.modal import modal_analysis

TABLE6 = (1758.0, 1758.0, 2100.0, 3352.0, 3352.0, 5253.0)   # Hz, translational model
TABLE4 = (1847.0, 2760.0, 2760.0, 4387.0)                   # Hz, pure rotational model
ERRATA9 = (1860.0, 2760.0, 2760.0, 4393.0)                  # Hz, ERRATA item 9 (rounded)


def user_case_toml(planets: int, ring_kt: float = 5e8, carrier_kt: float = 3e8,
                   angles: list[float] | None = None) -> str:
    """A hand-written case (not the paper's numbers), N planets equally spaced by default; its
    radii fit the pressure angles (r_c cos a_s = r_bs + r_bp, r_c cos a_r = r_br - r_bp)."""
    angle_line = f"planet_angles_deg = {angles!r}" if angles is not None else ""
    return f"""
name = "lin-parker-n{planets}"
description = "test case for the mode classes of Lin and Parker"
[gearbox]
planets = {planets}
{angle_line}
[bodies.sun]
mass = 2.1
inertia_over_r2 = 1.3
base_radius = 0.0404
bearing_stiffness = 1.1e9
torsional_stiffness = 0.0
[bodies.ring]
mass = 5.5
inertia_over_r2 = 4.2
base_radius = 0.1454
bearing_stiffness = 3.0e9
torsional_stiffness = {ring_kt!r}
[bodies.planet]
mass = 0.9
inertia_over_r2 = 0.7
base_radius = 0.052
bearing_stiffness = 1.6e9
[bodies.carrier]
mass = 7.5
inertia_over_r2 = 9.0
radius = 0.1
bearing_stiffness = 2.2e9
torsional_stiffness = {carrier_kt!r}
[meshes.sun_planet]
pressure_angle_deg = 22.5
mean_stiffness = 4.3e8
half_backlash = 1e-4
[meshes.ring_planet]
pressure_angle_deg = 21.0
mean_stiffness = 6.1e8
half_backlash = 1e-4
"""


# --------------------------------------------------------------------------- helpers
def modes_of(case):
    lin = linear_model(case)
    return lin, modal_analysis(lin)


def group_frequencies(freqs: np.ndarray, rtol: float = 1e-7) -> list[list[int]]:
    """Indices of (numerically) equal frequencies, from the raw eigenvalues."""
    groups, i = [], 0
    while i < freqs.size:
        j = i + 1
        while j < freqs.size and abs(freqs[j] - freqs[i]) <= rtol * max(freqs[i], 1.0):
            j += 1
        groups.append(list(range(i, j)))
        i = j
    return groups


def central_parts(case, shapes_full: np.ndarray) -> tuple[float, float, float]:
    """(central translations, central rotations, whole) norms of a set of full shapes."""
    idx = R.reference_dof_index(case.planets)
    trans = [idx[f"{b}.{a}"] for b in ("sun", "ring", "carrier") for a in ("x", "y")]
    rot = [idx[f"{b}.theta"] for b in ("sun", "ring", "carrier")]
    return (float(np.linalg.norm(shapes_full[trans])), float(np.linalg.norm(shapes_full[rot])),
            float(np.linalg.norm(shapes_full)))


def classify(case, shapes_full, freq, tol=1e-8) -> str:
    if freq == 0.0:
        return "rigid"
    t, r, total = central_parts(case, shapes_full)
    if t <= tol * total and r <= tol * total:
        return "planet"
    if t <= tol * total:
        return "rotational"
    if r <= tol * total:
        return "translational"
    return "mixed"


def isolated_planet(case, psi: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(K, M) of one planet (x, y, u) with sun, ring and carrier held fixed."""
    a_s, a_r = np.radians(case.sun_planet.pressure_angle_deg), np.radians(case.ring_planet.pressure_angle_deg)
    ws = np.array([np.sin(psi - a_s), -np.cos(psi - a_s), 1.0])
    wr = np.array([np.sin(psi + a_r), -np.cos(psi + a_r), -1.0])
    K = (case.sun_planet.mean_stiffness * np.outer(ws, ws)
         + case.ring_planet.mean_stiffness * np.outer(wr, wr)
         + case.planet.bearing_stiffness * np.diag([1.0, 1.0, 0.0]))
    p = case.planet
    return K, np.diag([p.mass, p.mass, p.inertia_over_r2])


def isolated_planet_frequencies(case) -> np.ndarray:
    K, M = isolated_planet(case)
    lam = np.linalg.eigvals(np.linalg.solve(M, K)).real
    return np.sort(np.sqrt(lam)) / (2 * np.pi)


def planet_local(case, shape_full: np.ndarray) -> np.ndarray:
    """Planet motions (radial, tangential, u) in each planet's own frame, (N, 3)."""
    psi = np.radians(np.asarray(case.angles_deg()))
    p = shape_full[6: 6 + 3 * case.planets].reshape(case.planets, 3)
    radial = p[:, 0] * np.cos(psi) + p[:, 1] * np.sin(psi)
    tangential = -p[:, 0] * np.sin(psi) + p[:, 1] * np.cos(psi)
    return np.column_stack([radial, tangential, p[:, 2]])


# --------------------------------------------------------------------------- paper tables
def test_table6_translational_model():
    _, modal = modes_of(load_case("masoumi2015-translational"))
    lowest = modal.frequencies_hz[:6]
    np.testing.assert_allclose(lowest, TABLE6, rtol=1e-3)
    kinds = [(g.multiplicity, g.kind) for g in modal.groups[:4]]
    assert kinds == [(2, "translational"), (1, "rotational"), (2, "translational"), (1, "rotational")]


def test_table4_rotational_model():
    case = load_case("masoumi2015-rotational")
    lin, modal = modes_of(case)
    assert lin.dof_names == ("sun.theta", "planet1.theta", "planet2.theta", "planet3.theta")
    np.testing.assert_allclose(modal.frequencies_hz, TABLE4, rtol=1e-2)
    assert np.all(np.abs(modal.frequencies_hz - ERRATA9) <= 0.5)   # ERRATA item 9, to the Hz
    assert [(g.multiplicity, g.kind) for g in modal.groups] == [
        (1, "rotational"), (2, "planet"), (1, "rotational")]


def test_rotational_model_by_hand():
    """The 4-DOF torsional model written out: u_s and u_n, Delta_sn = u_s + u_n, Delta_rn = -u_n."""
    case = load_case("masoumi2015-rotational")
    ks, kr = case.sun_planet.mean_stiffness, case.ring_planet.mean_stiffness
    N = case.planets
    K = np.zeros((N + 1, N + 1))
    K[0, 0] = N * ks
    for n in range(1, N + 1):
        K[0, n] = K[n, 0] = ks
        K[n, n] = ks + kr
    M = np.diag([case.sun.inertia_over_r2] + [case.planet.inertia_over_r2] * N)
    lam = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    _, modal = modes_of(case)
    np.testing.assert_allclose(modal.frequencies_hz, np.sqrt(lam) / (2 * np.pi), rtol=1e-10)


@pytest.mark.parametrize("name", ["masoumi2015-translational", "masoumi2015-rotational"])
def test_stiffness_matches_reference_jacobian(name):
    """k_mean of the assembly equals -M dq''/dq of the reference (all meshes in contact, mean k)."""
    case = load_case(name)
    no_harmonics = dict(cos=(), sin=(), error_cos=(), error_sin=())
    flat = case.with_(sun_planet=replace(case.sun_planet, **no_harmonics),
                      ring_planet=replace(case.ring_planet, **no_harmonics))
    lin = linear_model(case)
    z = np.zeros(3 * case.planets + 9)
    Jq, _ = R.reference_jacobian(flat, np.zeros((z.size, z.size)), 0.0, z, z, 1000.0, 0.0,
                                 contact=np.ones(2 * case.planets, dtype=int))
    K_ref = -(R.reference_mass_vector(case)[:, None] * Jq)[np.ix_(lin.free, lin.free)]
    assert np.max(np.abs(K_ref - lin.k_mean)) <= 1e-12 * np.max(np.abs(K_ref))


@pytest.mark.parametrize("name", ["masoumi2015-translational", "masoumi2015-rotational"])
def test_mass_normalised_shapes(name):
    case = load_case(name)
    lin, modal = modes_of(case)
    M = np.diag(lin.mass)
    Phi = modal.shapes
    np.testing.assert_allclose(Phi.T @ M @ Phi, np.eye(lin.n), atol=1e-10)
    KPhi = Phi.T @ lin.k_mean @ Phi
    scale = np.max(modal.omega**2)
    assert np.max(np.abs(KPhi - np.diag(modal.omega**2))) <= 1e-9 * scale
    locked = [i for i in range(3 * case.planets + 9) if i not in lin.free]
    assert np.all(modal.shapes_full[locked] == 0.0)
    np.testing.assert_array_equal(modal.shapes_full[lin.free], Phi)
    assert np.all(np.diff(modal.frequencies_hz) >= 0)


# --------------------------------------------------------------------------- Lin & Parker
@pytest.mark.parametrize("planets", [3, 4, 5])
def test_lin_parker_mode_classes(planets):
    case = loads_case(user_case_toml(planets))
    lin, modal = modes_of(case)
    assert lin.n == 3 * planets + 9
    freqs = modal.frequencies_hz
    groups = group_frequencies(freqs)
    counts = {"rotational": [], "translational": [], "planet": [], "mixed": [], "rigid": []}
    for g in groups:
        kind = classify(case, modal.shapes_full[:, g], float(freqs[g[0]]))
        counts[kind].append(len(g))
    assert counts["mixed"] == [] and counts["rigid"] == []
    assert counts["rotational"] == [1] * 6
    assert counts["translational"] == [2] * 6
    assert counts["planet"] == ([] if planets == 3 else [planets - 3] * 3)
    assert 6 + 12 + 3 * (planets - 3) == 3 * planets + 9
    # gearbif's own labels agree
    assert [(g.multiplicity, g.kind) for g in modal.groups] == [
        (len(g), classify(case, modal.shapes_full[:, g], float(freqs[g[0]]))) for g in groups]


@pytest.mark.parametrize("planets", [4, 5])
def test_planet_modes_are_the_isolated_planet(planets):
    case = loads_case(user_case_toml(planets))
    _, modal = modes_of(case)
    planet_groups = [g for g in modal.groups if g.kind == "planet"]
    got = np.array([g.frequency_hz for g in planet_groups])
    np.testing.assert_allclose(got, isolated_planet_frequencies(case), rtol=1e-9)
    psi = np.radians(np.asarray(case.angles_deg()))
    for g in planet_groups:
        omega2 = (2 * np.pi * g.frequency_hz) ** 2
        for i in g.indices:
            shape = modal.shapes_full[:, i]
            p = shape[6: 6 + 3 * planets].reshape(planets, 3)
            for n in range(planets):
                K, M = isolated_planet(case, psi[n])
                assert np.linalg.norm((K - omega2 * M) @ p[n]) <= 1e-8 * omega2 * np.linalg.norm(M) * np.linalg.norm(shape)


@pytest.mark.parametrize("planets", [3, 4, 5])
def test_rotational_modes_move_planets_alike(planets):
    """In a rotational mode every planet has the same motion in its own frame."""
    case = loads_case(user_case_toml(planets))
    _, modal = modes_of(case)
    for g in modal.groups:
        if g.kind == "rotational":
            local = planet_local(case, modal.shapes_full[:, g.indices[0]])
            assert np.max(np.abs(local - local[0])) <= 1e-8 * np.max(np.abs(local))


@pytest.mark.parametrize("ring_kt, carrier_kt, rigid", [
    (5e8, 0.0, 1),    # ring held, sun and carrier free: the gear set turns as in service
    (0.0, 3e8, 1),    # carrier held: sun and ring turn, the planets spin on their pins
    (0.0, 0.0, 2),    # sun, ring and carrier free: a differential, two rigid rotations
])
def test_rigid_body_rotation_when_nothing_holds_it(ring_kt, carrier_kt, rigid):
    """Unheld rotations give 0 Hz modes: rigid rotations that deflect no mesh and no bearing.

    With u_c the carrier rotation the pins move by u_c (-sin psi, cos psi), so
    Delta_sn = u_s + u_n - u_c cos(a_s) and Delta_rn = u_r - u_n - u_c cos(a_r):
    two constraints per planet on u_s, u_r, u_c and the u_n leave 3 - 1 - (held
    members) rigid rotations.
    """
    case = loads_case(user_case_toml(4, ring_kt=ring_kt, carrier_kt=carrier_kt))
    lin, modal = modes_of(case)
    assert np.all(modal.frequencies_hz[:rigid] == 0.0) and modal.frequencies_hz[rigid] > 100.0
    assert (modal.groups[0].multiplicity, modal.groups[0].kind) == (rigid, "rigid")
    kinds = [(g.kind, g.multiplicity) for g in modal.groups[1:]]
    assert sorted(kinds) == sorted([("rotational", 1)] * (6 - rigid) + [("translational", 2)] * 6
                                   + [("planet", 1)] * 3)
    for i in range(rigid):
        shape = modal.shapes_full[:, i]
        scale = np.max(np.abs(shape))
        assert np.max(np.abs(R.mesh_deflections(case, shape))) <= 1e-9 * scale
        dx, dy = R.planet_bearing_deflections(case, shape)
        assert max(np.max(np.abs(dx)), np.max(np.abs(dy))) <= 1e-9 * scale
        t, r, total = central_parts(case, shape[:, None])
        assert t <= 1e-9 * total and r > 0.1 * total
    # with a torque on the sun there is no static equilibrium
    build_model(case)   # T = 0: fine
    with pytest.raises(CaseError, match="rigid-body"):
        build_model(case.with_(sun_torque=100.0))


def test_unequal_spacing_splits_the_pairs():
    case = loads_case(user_case_toml(4, angles=[0.0, 80.0, 190.0, 275.0]))
    _, modal = modes_of(case)
    assert all(g.multiplicity == 1 for g in modal.groups)
    assert {g.kind for g in modal.groups} == {"mixed"}


# --------------------------------------------------------------------------- known defects
def cyclic_symmetry(case) -> np.ndarray:
    """Full-coordinate map of the gear set turned by 2 pi / N: planet n -> n+1, x-y rotated."""
    N = case.planets
    a = 2 * np.pi / N
    rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    P = np.zeros((3 * N + 9, 3 * N + 9))
    for body in (0, 1, N + 2):                      # sun, ring, carrier
        P[3 * body:3 * body + 3, 3 * body:3 * body + 3] = rot
    for n in range(N):
        src, dst = 2 + n, 2 + (n + 1) % N
        P[3 * dst:3 * dst + 3, 3 * src:3 * src + 3] = rot
    return P


@pytest.mark.parametrize("name", [
    "masoumi2015-rotational",
    "masoumi2015-translational",
])
def test_damping_keeps_the_cyclic_symmetry(name):
    """Equally spaced identical planets: K and C commute with turning the gear set by 2 pi / N."""
    case = load_case(name)
    model = build_model(case)
    P = cyclic_symmetry(case)[np.ix_(model.lin.free, model.lin.free)]
    K, C = model.lin.k_mean, model.damping
    assert np.max(np.abs(P @ K @ P.T - K)) <= 1e-12 * np.max(np.abs(K))
    assert np.max(np.abs(P @ C @ P.T - C)) <= 1e-9 * np.max(np.abs(C))


def test_soft_output_shaft_mode_is_not_rigid():
    """A carrier on a soft torsional shaft has a genuine low mode (here ~89 Hz), not 0 Hz."""
    case = load_case("masoumi2015-translational")
    soft = case.with_(carrier=replace(case.carrier, torsional_stiffness=1.0e5))
    lin, modal = modes_of(soft)
    lam = np.linalg.eigvals(np.linalg.solve(np.diag(lin.mass), lin.k_mean)).real
    lowest = np.sqrt(np.min(lam)) / (2 * np.pi)
    assert lowest > 50.0
    assert modal.frequencies_hz[0] == pytest.approx(lowest, rel=1e-6)
    assert modal.groups[0].kind == "rotational"
