"""The report's first screen and the figure helpers it relies on (no simulation needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gearbif.plotting.report_summary import _intervals, band_words, regime_rows, special_rows


def test_intervals_are_runs_of_neighbouring_grid_values():
    grid = [1000.0, 1500.0, 2000.0, 2500.0, 3000.0]
    assert _intervals([1000.0, 1500.0, 2500.0], grid) == [(1000.0, 1500.0), (2500.0, 2500.0)]
    assert _intervals(grid, grid) == [(1000.0, 3000.0)]


def test_a_one_point_hysteresis_band_has_distinct_jump_frequencies():
    """Up and down differ only at 2000 Hz: the up sweep jumps between 2000 and 2500 Hz, the
    down sweep between 1500 and 2000 Hz, so two responses coexist over about 1750-2250 Hz
    (never "2000 to 2000")."""
    band = {"lo": 2000.0, "hi": 2000.0, "points": 1, "up_jump": (2000.0, 2500.0),
            "down_jump": (2000.0, 1500.0), "upper": "down"}
    up, down, both, differ, upper = band_words(band)
    assert up == "≈ 2250 Hz (between 2000 and 2500)"
    assert down == "≈ 1750 Hz (between 1500 and 2000)"
    assert both == "≈ 1750–2250 Hz"
    assert differ == "2000 Hz (1 point(s))" and upper == "down sweep"
    end = band_words({**band, "up_jump": None})
    assert end[0].startswith("—") and end[2] == "—"


def _point(f, regime, period=None, symmetry="symmetric", lam=None, imb=1e-14, sep=0.0):
    contact = {f"sun-planet{n}": {"drive": 1 - sep, "separated": sep, "back": 0.0}
               for n in (1, 2, 3)}
    v = {"regime": regime, "period": period, "symmetry": symmetry, "reasons": ["r"],
         "lyapunov": None if lam is None else {"exponent": lam, "error": 2.0},
         "orbit": {"max_multiplier": 0.9} if regime == "periodic" else None,
         "measures": {"contact": contact, "imbalance_relative": imb, "nominal_mesh_force": 1e4}}
    return {"mesh_frequency_hz": f, "torque": 1130.0, "direction": "up", "status": "ok",
            "verdict": v}


def test_regime_rows_say_where_and_why():
    pts = [_point(1000.0, "periodic", 1), _point(1500.0, "periodic", 1),
           _point(2000.0, "chaotic", symmetry="symmetry broken", lam=80.0, imb=1.9, sep=0.4),
           _point(2500.0, "chaotic", symmetry="symmetry broken", lam=95.0, imb=1.8, sep=0.3),
           _point(3000.0, "periodic", 1)]
    rows = {r["label"]: r for r in regime_rows([("sweep", pts)], to_rpm=lambda f: 2 * f)}
    assert set(rows) == {"period 1, symmetric", "chaotic, symmetry broken"}
    p1, ch = rows["period 1, symmetric"], rows["chaotic, symmetry broken"]
    assert p1["mesh_frequency_hz"] == "1000–1500, 3000" and p1["rpm"] == "2000–3000, 6000"
    assert p1["points"] == "3 sweep" and p1["torque"] == "1130"
    assert "at solver noise" in p1["evidence"] and "drive-side contact throughout" in p1["evidence"]
    assert ch["mesh_frequency_hz"] == "2000–2500"
    assert "λ₁ = 80 … 95 1/s" in ch["evidence"]
    assert "imbalance 1.8 … 1.9 F_nom" in ch["evidence"]
    assert "contact loss on sun-planet1–3 (≤ 40 % of the time)" in ch["evidence"]


def test_grazing_of_every_planet_at_one_place_is_one_row():
    sp = [{"kind": "grazing", "mesh_frequency_hz": 5396.62, "torque": 1130.0, "mesh": m,
           "source": "branch 1", "detail": "contact loss"} for m in
          ("sun-planet1", "sun-planet2", "sun-planet3")]
    sp.append({"kind": "jump (up sweep)", "mesh_frequency_hz": 8250.0, "torque": 1130.0,
               "mesh": None, "source": "sweep 1", "detail": ""})
    assert special_rows(sp) == [["grazing", "5396.62", "1130", "sun-planet1–3", "branch 1",
                                 "contact loss"]]


def test_phase_portrait_resampling_follows_the_highest_harmonic():
    """cos(2π·3τ) + 0.5 sin(2π τ) sampled 20 times per period: the polygon through the samples
    is off by up to 1 - cos(27°) ≈ 0.11 of the amplitude between samples; the spline through
    them, drawn at 24 points per cycle of harmonic 3, by less than 0.01."""
    from gearbif.plotting.simulation import dense_trajectory, highest_harmonic

    spp, periods = 20, 6
    tau = np.arange(spp * periods) / spp

    def x(t):
        return np.cos(2 * np.pi * 3 * t) + 0.5 * np.sin(2 * np.pi * t)

    def v(t):
        return -6 * np.pi * np.sin(2 * np.pi * 3 * t) + np.pi * np.cos(2 * np.pi * t)

    assert highest_harmonic(x(tau), spp) == pytest.approx(3.0)
    xd, vd = dense_trajectory(x(tau), v(tau), spp)
    factor = math.ceil(24 * 3 / spp)
    assert xd.size == (tau.size - 1) * factor + 1
    td = np.linspace(0.0, tau[-1], xd.size)
    inner = (td > 1.0) & (td < tau[-1] - 1.0)            # away from the spline's free ends
    assert np.max(np.abs(xd - x(td))[inner]) < 0.01
    linear = np.interp(td, tau, x(tau))
    assert np.max(np.abs(linear - x(td))[inner]) > 0.08
    t40 = np.arange(40 * periods) / 40
    same = dense_trajectory(np.cos(2 * np.pi * t40), np.sin(2 * np.pi * t40), 40)
    assert same[0].size == t40.size           # harmonic 1 at 40 samples per period: unchanged


def test_long_titles_are_wrapped_inside_the_figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from gearbif.plotting.simulation import set_wrapped_title

    fig = Figure(figsize=(6.4, 4.0), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1])
    text = "Time history, last 5 mesh periods: masoumi2015-translational, f_m = 4776.3 Hz " * 2
    set_wrapped_title(ax, text)
    fig.canvas.draw()
    box, page = ax.title.get_window_extent(), fig.bbox
    assert "\n" in ax.get_title()
    assert page.x0 <= box.x0 and box.x1 <= page.x1 and box.y1 <= page.y1
