"""Mesh phasing: sign convention by brute-force tooth counting, in-phase conditions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gearbif.model.case import CaseError
from gearbif.model.casefile import load_case
from gearbif.model.phasing import (
    all_meshes_in_phase,
    case_mesh_phases,
    equally_spaced_in_phase_possible,
    mesh_phases,
    with_mesh_phases,
)


def circular_distance(a, b):
    """Distance between phases modulo one mesh period."""
    d = (np.asarray(a) - np.asarray(b)) % 1.0
    return np.minimum(d, 1.0 - d)


def first_arrival_in_mesh_periods(teeth: int, rate_teeth_per_period: float, angle: float,
                                  offset: float) -> float:
    """Earliest time >= 0 [mesh periods] at which some tooth of a gear reaches a mesh point.

    The gear turns at ``rate_teeth_per_period`` tooth pitches per mesh period
    (positive: counter-clockwise) in the carrier frame; tooth k sits at the
    material angle 2 pi k / teeth; the mesh point is at ``angle + offset``.
    Found by scanning every tooth, independently of the closed form.
    """
    pitch = 2.0 * math.pi / teeth
    omega = rate_teeth_per_period * pitch  # rad per mesh period
    best = math.inf
    for k in range(teeth):
        # tooth angle: k*pitch + omega*t == angle + offset (mod 2 pi), smallest t >= 0
        gap = (angle + offset - k * pitch) % (2.0 * math.pi)
        t = gap / omega if omega > 0 else (gap - 2.0 * math.pi) / omega
        best = min(best, t % 1.0)
    return best


@given(zs=st.integers(5, 80), zr=st.integers(30, 200),
       angles=st.lists(st.floats(0.0, 2 * math.pi), min_size=1, max_size=6),
       offset_s=st.floats(-1.0, 1.0), offset_r=st.floats(-1.0, 1.0))
def test_phases_match_tooth_counting(zs, zr, angles, offset_s, offset_r):
    """Sun CCW and ring CW relative to the carrier (ring fixed, carrier CCW).

    The mesh of planet n repeats that of planet 1 delayed by gamma_n mesh periods,
    so its tooth arrivals are gamma_n periods later (modulo 1).
    """
    psi = np.array([0.0] + angles)
    gamma_s, gamma_r = mesh_phases(zs, zr, psi)
    sun = [first_arrival_in_mesh_periods(zs, +1.0, p, offset_s) for p in psi]
    ring = [first_arrival_in_mesh_periods(zr, -1.0, p, offset_r) for p in psi]
    assert np.all(circular_distance(np.subtract(sun, sun[0]), gamma_s) < 1e-7)
    assert np.all(circular_distance(np.subtract(ring, ring[0]), gamma_r) < 1e-7)


@given(zs=st.integers(1, 300), zr=st.integers(1, 300), psi=st.lists(
    st.floats(-50.0, 50.0), min_size=1, max_size=8), gsr=st.floats(-3.0, 3.0))
def test_range_and_sun_ring_shift(zs, zr, psi, gsr):
    gamma_s, gamma_r = mesh_phases(zs, zr, psi)
    _, shifted = mesh_phases(zs, zr, psi, sun_ring_phase=gsr)
    for g in (gamma_s, gamma_r, shifted):
        assert g.shape == (len(psi),) and np.all((0.0 <= g) & (g < 1.0))
    assert np.all(circular_distance(shifted - gamma_r, gsr) < 1e-6)


@given(n=st.integers(1, 8), zs=st.integers(5, 120), zr=st.integers(20, 300))
def test_equal_spacing_condition(n, zs, zr):
    """gamma_sn = gamma_rn for all equally spaced planets iff (Z_s + Z_r) / N is integer;
    all phases vanish iff Z_s / N is integer as well."""
    psi = 2.0 * math.pi * np.arange(n) / n
    gamma_s, gamma_r = mesh_phases(zs, zr, psi)
    coincide = bool(np.all(circular_distance(gamma_s, gamma_r) < 1e-9))
    assert equally_spaced_in_phase_possible(zs, zr, n) == coincide
    all_zero = bool(np.all(gamma_s == 0.0) and np.all(gamma_r == 0.0))
    assert all_meshes_in_phase(zs, zr, n) == all_zero


def test_round_off_is_snapped_to_zero():
    gamma_s, gamma_r = mesh_phases(27, 99, np.radians([0.0, 120.0, 240.0]))
    assert gamma_s.tolist() == [0.0, 0.0, 0.0] and gamma_r.tolist() == [0.0, 0.0, 0.0]


def test_sequential_phasing_example():
    """Four planets, Z_s = 17, Z_r = 51 ((17 + 51) / 4 = 17): sequentially phased."""
    gamma_s, gamma_r = mesh_phases(17, 51, np.radians([0.0, 90.0, 180.0, 270.0]))
    assert np.allclose(gamma_s, [0.0, 0.25, 0.5, 0.75])
    assert np.allclose(gamma_r, gamma_s)


@pytest.mark.parametrize("name", ["masoumi2015-rotational", "masoumi2015-translational"])
def test_builtin_cases_are_in_phase_as_the_paper_says(name):
    case = load_case(name)
    assert equally_spaced_in_phase_possible(case.sun_teeth, case.ring_teeth, case.planets)
    gamma_s, gamma_r = case_mesh_phases(case)
    assert tuple(gamma_s) == case.sun_planet.phase
    assert tuple(gamma_r) == case.ring_planet.phase
    assert with_mesh_phases(case) == case


def test_with_mesh_phases_sets_phases():
    case = load_case("masoumi2015-translational").with_(sun_teeth=28, ring_teeth=98)
    phased = with_mesh_phases(case, sun_ring_phase=0.5)
    assert np.allclose(phased.sun_planet.phase, [0.0, 1 / 3, 2 / 3])
    assert np.allclose(phased.ring_planet.phase, [0.5, 0.5 + 1 / 3, 0.5 + 2 / 3 - 1])
    assert isinstance(phased.sun_planet.phase, tuple)


def test_bad_input():
    with pytest.raises(CaseError, match="sun_teeth: must be an integer >= 1"):
        mesh_phases(27.0, 99, [0.0])
    with pytest.raises(CaseError, match="ring_teeth: must be an integer >= 1"):
        mesh_phases(27, 0, [0.0])
    with pytest.raises(CaseError, match="planet_angles_rad"):
        mesh_phases(27, 99, [0.0, math.nan])
    with pytest.raises(CaseError, match="planets: must be an integer >= 1"):
        equally_spaced_in_phase_possible(27, 99, 0)
    with pytest.raises(CaseError, match="gearbox.sun_teeth: needed for mesh phasing"):
        case_mesh_phases(load_case("masoumi2015-translational").with_(sun_teeth=None))


# --------------------------------------------------------------------------- phase = "from_teeth"
def _case_text(zs: int, zr: int, angles, ring_phase: str = '"from_teeth"') -> str:
    """The translational built-in with other tooth counts/angles and phases from the teeth."""
    import tomllib

    import tomli_w

    from gearbif.model.casefile import builtin_case_path

    data = tomllib.loads(builtin_case_path("masoumi2015-translational").read_text())
    data["gearbox"].update(sun_teeth=zs, ring_teeth=zr, planets=len(angles),
                           planet_angles_deg=list(angles))
    data["meshes"]["sun_planet"]["phase"] = "from_teeth"
    del data["meshes"]["ring_planet"]["phase"]
    text = tomli_w.dumps(data)
    return text.replace("[meshes.ring_planet]\n", f"[meshes.ring_planet]\nphase = {ring_phase}\n")


@pytest.mark.parametrize("zs, zr, angles", [
    (17, 51, [0.0, 90.0, 180.0, 270.0]),          # sequentially phased
    (28, 98, [0.0, 120.0, 240.0]),                # (Zs + Zr) / 3 = 42, Zs / 3 not an integer
    (23, 61, [0.0, 87.0, 181.5, 266.0, 300.0]),   # unequal spacing
])
def test_phase_from_teeth_in_a_case_file_is_the_python_computation(zs, zr, angles):
    from gearbif.model.casefile import loads_case

    case = loads_case(_case_text(zs, zr, angles))
    expected = with_mesh_phases(case)       # the Python computation on the same case
    assert case.sun_planet.phase == expected.sun_planet.phase
    assert case.ring_planet.phase == expected.ring_planet.phase
    gamma_s, gamma_r = mesh_phases(zs, zr, np.radians(angles))
    assert case.sun_planet.phase == tuple(gamma_s) and case.ring_planet.phase == tuple(gamma_r)
    assert len(set(case.sun_planet.phase)) > 1     # not trivially in phase


def test_phase_from_teeth_round_trips_through_case_show(tmp_path, capsys):
    from gearbif.cli.main import main
    from gearbif.model.casefile import loads_case

    path = tmp_path / "phased.toml"
    path.write_text(_case_text(17, 51, [0.0, 90.0, 180.0, 270.0]))
    case = loads_case(path.read_text())
    assert main(["case", "show", str(path)]) == 0
    shown = capsys.readouterr().out
    assert loads_case(shown) == case
    assert shown.count('(= "from_teeth")') == 2      # the written values say where they come from


def test_phase_from_teeth_needs_the_tooth_counts_and_the_word():
    from gearbif.model.casefile import loads_case

    text = _case_text(17, 51, [0.0, 90.0, 180.0, 270.0]).replace("ring_teeth = 51\n", "")
    with pytest.raises(CaseError, match=r'meshes\.sun_planet\.phase: "from_teeth" needs '
                                        r'gearbox\.ring_teeth'):
        loads_case(text)
    text = _case_text(17, 51, [0.0, 90.0, 180.0, 270.0], ring_phase='"from_tooth"')
    with pytest.raises(CaseError, match=r"meshes\.ring_planet\.phase: must be an array or "
                                        r"'from_teeth', got 'from_tooth'"):
        loads_case(text)
