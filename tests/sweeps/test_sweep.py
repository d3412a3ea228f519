"""Frequency/torque sweeps: continuation, softening hysteresis, parallel and checkpointed runs.

Transients: 200 mesh periods per point (the paper uses 950) and 20 recorded.
This is converged for the points the assertions use: the slowest linear decay,
mode 2/3 (2760 Hz, zeta = 1.1 %), has a time constant of 1/(zeta w) = 5.2 ms,
i.e. < 10 mesh periods below 1900 Hz and < 21 at 3950 Hz, so 200 periods are
> 9 time constants even from the static equilibrium, and with continuation the
start is already near the attractor. Checked against full 950 + 50 sweeps
(50 Hz steps): inside the bands the RMS agrees to 4 digits (e.g. 1700 Hz down
18.98 um, 3000 Hz down 36.63 um). Only points within ~50 Hz of a fold are
transient-sensitive (slow passage near the fold), and no assertion relies on
which side of a fold such a point lands.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import gearbif.sweeps.sweep as sweep_mod
from gearbif import SimulationOptions, build_model, load_case, simulate
from gearbif.analysis.verdict import VerdictOptions, classify_operating_point
from gearbif.io.results import results_equal
from gearbif.model.case import CaseError
from gearbif.sweeps import (frequency_sweep, frequency_sweep_spec, parallel_sweeps,
                            torque_sweep)
from gearbif.sweeps.verdicts import verdict_record

CASE = "masoumi2015-rotational"
OPTS = SimulationOptions(transient_periods=200, periods=20)
F1, F4 = 1859.8, 4393.4  # linear natural frequencies of the rotational model (ERRATA 9)


@pytest.fixture(scope="module")
def model():
    return build_model(load_case(CASE))


@pytest.fixture(scope="module")
def band1():
    """Sweep across the first resonance, 1550-2200 Hz in 50 Hz steps, up and down.

    (Coarser steps let the down sweep fall off the upper branch near 1830 Hz,
    where the lower branch has a small peak of its own.)"""
    return frequency_sweep(CASE, 1550.0, 2200.0, 14, "both", options=OPTS, progress=False)


@pytest.fixture(scope="module")
def band4():
    """Sweep below the fourth resonance, 2550-3900 Hz, 10 points, up and down."""
    return frequency_sweep(CASE, 2550.0, 3900.0, 10, "both", options=OPTS, progress=False)


def branches(sweep):
    up, down = sweep.branch("up"), sweep.branch("down")
    return up.rms, down.rms[::-1]   # both in increasing frequency


def assert_softening_band(sweep, f_natural, lo_ratio, hi_ratio):
    """One hysteresis band, down branch above up branch, up jumps up, down jumps down."""
    bands = sweep.hysteresis_bands(rtol=0.2)
    assert len(bands) == 1, bands
    band = bands[0]
    assert band["upper"] == "down"                       # upper branch reached from above
    assert band["points"] >= 3
    assert band["up_jump"] is not None and band["down_jump"] is not None
    up, down = branches(sweep)
    f = sweep.values
    inside = (f >= band["lo"]) & (f <= band["hi"])
    assert np.all(down[inside] > up[inside])                # (by > 25 %: rtol above)
    # the up sweep jumps up just above the band, the down sweep jumps down just below it
    i_hi, i_lo = int(np.flatnonzero(inside)[-1]), int(np.flatnonzero(inside)[0])
    assert up[i_hi + 1] > 1.5 * up[i_hi] and band["up_jump"] == (f[i_hi], f[i_hi + 1])
    assert down[i_lo - 1] < 0.5 * down[i_lo] and band["down_jump"] == (f[i_lo], f[i_lo - 1])
    # softening: the upper branch grows towards lower frequency (the peak leans left)
    assert down[inside][0] > down[inside][-1]
    assert lo_ratio * f_natural <= band["lo"] < band["hi"] <= hi_ratio * f_natural
    # outside the band the two sweeps land on the same attractor
    assert np.allclose(up[~inside], down[~inside], rtol=1e-4)


@pytest.mark.slow
def test_first_resonance_softening_jumps(band1):
    assert band1.success
    assert_softening_band(band1, F1, 0.85, 1.2)


@pytest.mark.slow
def test_fourth_resonance_softening_jumps(band4):
    assert band4.success
    # the upper branch of the 4th mode leans far to the left: the whole band lies below w4
    assert_softening_band(band4, F4, 0.55, 1.0)


@pytest.mark.slow
def test_continuation_really_uses_previous_state(band4, model):
    down = band4.branch("down")
    assert down.start == ("equilibrium",) + ("previous",) * (len(down) - 1)
    i = int(np.argmax(down.rms / band4.branch("up").rms[::-1]))   # deepest in the band
    assert 0 < i < len(down) - 1
    f = down.mesh_frequency_hz[i]
    # from the previous point's final state: bit for bit the recorded point
    again = simulate(model, f, options=OPTS, initial_state=(down.final_q[i - 1], down.final_v[i - 1]))
    assert again.rms() == down.rms[i]
    assert np.array_equal(again.final_q, down.final_q[i])
    # from the static equilibrium: the lower branch instead
    fresh = simulate(model, f, options=OPTS)
    assert fresh.rms() < 0.5 * down.rms[i]
    # and the first point of each branch is a plain simulation from the equilibrium
    first = simulate(model, down.mesh_frequency_hz[0], options=OPTS)
    assert first.rms() == down.rms[0]


@pytest.mark.slow
def test_point_records_match_simulation(band4, model):
    up = band4.branch("up")
    prev = (up.final_q[2], up.final_v[2])
    r = simulate(model, up.mesh_frequency_hz[3], options=OPTS, initial_state=prev)
    x = r.coordinate("sun.u")
    assert up.rms[3] == pytest.approx(np.std(x), rel=1e-12)           # RMS = std (mean removed)
    assert up.peak_to_peak[3] == pytest.approx(np.ptp(x), rel=1e-12)
    assert np.array_equal(up.poincare[3], x[::OPTS.samples_per_period])
    assert np.array_equal(up.poincare_velocity[3], r.coordinate("sun.u_dot")[::OPTS.samples_per_period])
    frac = r.contact_fractions()
    for m, name in enumerate(band4.mesh_names):
        assert up.separated_fraction[3, m] == frac[name]["separated"]
        assert up.back_fraction[3, m] == frac[name]["back"]
    assert up.events[3] == len(r.events)
    # inside the band the lower branch keeps contact, the upper one separates
    down = band4.branch("down")
    assert down.separated_fraction[::-1][3].max() > up.separated_fraction[3].max()


def test_poincare_every_k_is_a_subsample(model):
    a = frequency_sweep(model, 3000.0, 3100.0, 2, options=SimulationOptions(transient_periods=20, periods=6),
                        progress=False)
    b = frequency_sweep(model, 3000.0, 3100.0, 2, options=SimulationOptions(transient_periods=20, periods=6),
                        poincare_every=3, progress=False)
    ua, ub = a.branch("up"), b.branch("up")
    assert ua.poincare.shape == (2, 6) and ub.poincare.shape == (2, 2)
    assert np.array_equal(ub.poincare, ua.poincare[:, ::3])
    assert np.array_equal(ub.rms, ua.rms)


def test_torque_sweep_points(model):
    opts = SimulationOptions(transient_periods=20, periods=4)
    r = torque_sweep(model, 3000.0, 500.0, 1500.0, 3, "down", options=opts, progress=False)
    b = r.branch("down")
    assert r.parameter == "torque"
    assert np.array_equal(b.torque, [1500.0, 1000.0, 500.0])
    assert np.all(b.mesh_frequency_hz == 3000.0)
    first = simulate(model, 3000.0, torque=1500.0, options=opts)
    assert first.rms() == b.rms[0] and first.torque == 1500.0
    second = simulate(model, 3000.0, torque=1000.0, options=opts,
                      initial_state=(first.final_q, first.final_v))
    assert second.rms() == b.rms[1]
    d = r.to_dict()
    assert d["parameter"] == "torque" and [p["torque"] for p in d["points"]] == [1500.0, 1000.0, 500.0]
    json.dumps(d, allow_nan=False)


def test_failed_points_restart_from_equilibrium(model):
    opts = SimulationOptions(transient_periods=5, periods=2, max_steps=50)   # too few steps
    r = frequency_sweep(model, 3000.0, 3100.0, 2, options=opts, progress=False)
    b = r.branch("up")
    assert all(s.startswith("maximum number of steps reached at t = ") and "in the transient" in s
               for s in b.status), b.status
    assert b.start == ("equilibrium", "equilibrium")
    assert np.all(np.isnan(b.rms)) and np.all(np.isnan(b.separated_fraction))
    # recorded as failed: no number at all, not the part computed nor a stale buffer
    assert np.all(np.isnan(b.poincare)) and np.all(np.isnan(b.poincare_velocity))
    assert np.all(np.isnan(b.final_q)) and np.all(np.isnan(b.final_v))
    assert r.status.startswith("2 of 2 points failed") and not r.success
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["points"][0]["rms"] is None


def test_a_failed_point_in_the_middle_is_recorded_and_plotted_as_failed(model, monkeypatch):
    """Point 1 of 3 fails in its recorded part; its neighbours are computed normally."""
    import dataclasses

    from gearbif.integrate.result import FailedRunError
    from gearbif.plotting.sweep import plot_amplitude_frequency, plot_bifurcation

    real = sweep_mod.simulate
    short = SimulationOptions(transient_periods=20, periods=5)

    def second_point_fails(model_, f, *, options, **kw):
        if f == 3100.0:
            full = real(model_, f, options=options, **kw)
            options = dataclasses.replace(options, max_steps=full.counters["steps"] - 20)
        return real(model_, f, options=options, **kw)

    monkeypatch.setattr(sweep_mod, "simulate", second_point_fails)
    r = frequency_sweep(model, 3000.0, 3200.0, 3, options=short, progress=False)
    b = r.branch("up")
    assert b.ok().tolist() == [True, False, True]
    assert "recorded period" in b.status[1] and r.status.startswith("1 of 3 points failed")
    assert np.isnan(b.rms[1]) and np.all(np.isnan(b.poincare[1])) and np.all(np.isnan(b.final_q[1]))
    assert np.all(np.isfinite(b.rms[[0, 2]])) and np.all(np.isfinite(b.poincare[[0, 2]]))
    assert b.start == ("equilibrium", "previous", "equilibrium")   # not from where it stopped
    for plot in (plot_amplitude_frequency, plot_bifurcation):
        fig = plot(r)
        marks = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("failed point")]
        assert len(marks) == 1 and marks[0].get_label() == "failed point (1)"
        assert marks[0].get_xdata().tolist() == [3100.0]
    monkeypatch.setattr(sweep_mod, "simulate", real)
    failed = frequency_sweep(model, 3000.0, 3100.0, 2, progress=False,
                             options=dataclasses.replace(short, max_steps=50))
    for plot in (plot_amplitude_frequency, plot_bifurcation):
        with pytest.raises(FailedRunError, match="every point of the sweep failed"):
            plot(failed)


@pytest.mark.parametrize("kwargs, match", [
    ({"f_from": -1.0}, "f_from"), ({"f_from": 3000.0, "f_to": 2000.0}, "f_from"),
    ({"points": 0}, "points"), ({"direction": "sideways"}, "direction"),
    ({"coordinate": "sun.x"}, "coordinate"), ({"coordinate": "mesh:nope"}, "coordinate"),
    ({"poincare_every": 60}, "poincare_every"), ({"torque": float("nan")}, "torque"),
])
def test_bad_input_names_the_parameter(model, kwargs, match):
    args = {"f_from": 2000.0, "f_to": 3000.0, "points": 3, **kwargs}
    with pytest.raises(CaseError, match=match):
        frequency_sweep_spec(model, args.pop("f_from"), args.pop("f_to"), args.pop("points"), **args)


def _strip_timing(sweep):
    """The sweep without wall-clock quantities (they differ run to run)."""
    from dataclasses import replace

    brs = tuple(replace(b, seconds=np.zeros_like(b.seconds)) for b in sweep.branches)
    return replace(sweep, branches=brs, counters={})


@pytest.mark.slow
def test_parallel_equals_serial(band4):
    spec = frequency_sweep_spec(CASE, 2550.0, 3900.0, 10, direction="both", options=OPTS)
    (par,) = parallel_sweeps([spec], workers=2, progress=False)
    assert par.counters["points_computed"] == 20
    assert results_equal(_strip_timing(par), _strip_timing(band4))


@pytest.mark.slow
def test_checkpoint_interrupted_sweep_resumes_identically(band4, tmp_path, monkeypatch):
    path = tmp_path / "band4.ckpt"
    calls = {"n": 0}
    real = sweep_mod.simulate

    def interrupted(*a, **k):
        calls["n"] += 1
        if calls["n"] > 13:          # the up branch (10) and 3 points of the down branch
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(sweep_mod, "simulate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        frequency_sweep(CASE, 2550.0, 3900.0, 10, "both", options=OPTS, progress=False,
                        checkpoint=path)
    lines = path.read_text().splitlines()
    assert len(lines) == 1 + 13
    with open(path, "ab") as fh:          # a torn write from a killed process
        fh.write(b'{"index": 3, "direction": "down", "rms": 0.0')

    counted = {"n": 0}

    def counting(*a, **k):
        counted["n"] += 1
        return real(*a, **k)

    monkeypatch.setattr(sweep_mod, "simulate", counting)
    resumed = frequency_sweep(CASE, 2550.0, 3900.0, 10, "both", options=OPTS, progress=False,
                              checkpoint=path)
    assert counted["n"] == 7
    assert resumed.counters["points_resumed"] == 13 and resumed.counters["points_computed"] == 7
    assert results_equal(_strip_timing(resumed), _strip_timing(band4))
    # finished: running again computes nothing and returns the same result
    again = frequency_sweep(CASE, 2550.0, 3900.0, 10, "both", options=OPTS, progress=False,
                            checkpoint=path)
    assert counted["n"] == 7
    assert results_equal(_strip_timing(again), _strip_timing(band4))


def test_checkpoint_of_another_sweep_is_refused(tmp_path):
    path = tmp_path / "c.ckpt"
    opts = SimulationOptions(transient_periods=5, periods=2)
    frequency_sweep(CASE, 3000.0, 3100.0, 2, options=opts, progress=False, checkpoint=path)
    with pytest.raises(CaseError, match=r"different sweep \(options.periods"):
        frequency_sweep(CASE, 3000.0, 3100.0, 2, options=SimulationOptions(transient_periods=5, periods=3),
                        progress=False, checkpoint=path)
    with pytest.raises(CaseError, match="different sweep"):
        frequency_sweep("masoumi2015-translational", 3000.0, 3100.0, 2, options=opts,
                        progress=False, checkpoint=path)
    with pytest.raises(CaseError, match="different sweep"):
        frequency_sweep(CASE, 3000.0, 3200.0, 2, options=opts, progress=False, checkpoint=path)
    (tmp_path / "junk.ckpt").write_text("hello\n")
    with pytest.raises(CaseError, match="not a gearbif sweep checkpoint"):
        frequency_sweep(CASE, 3000.0, 3100.0, 2, options=opts, progress=False,
                        checkpoint=tmp_path / "junk.ckpt")


# --------------------------------------------------------------------------- sweeps with verdicts
VERDICT = VerdictOptions(transient_periods=100, record_periods=20)


@pytest.fixture(scope="module")
def verdict_band():
    """Up and down across the first resonance with a verdict at every point: 1650-1900 Hz."""
    return frequency_sweep(CASE, 1650.0, 1900.0, 3, "both", verdict=VERDICT, progress=False)


def test_a_one_point_sweep_with_a_verdict_is_classify_operating_point(model):
    s = frequency_sweep(model, 1800.0, 1900.0, 1, verdict=VERDICT, progress=False)
    b = s.branch("up")
    v = classify_operating_point(model, 1800.0, options=VERDICT)
    assert b.verdicts == (verdict_record(v)[0],)
    rec = v.record
    assert b.rms[0] == rec.rms("sun.u") and b.peak_to_peak[0] == rec.peak_to_peak("sun.u")
    assert np.array_equal(b.poincare[0], rec.coordinate("sun.u")[::rec.samples_per_period])
    assert np.array_equal(b.final_q[0], rec.final_q) and b.status == ("ok",)
    assert s.options.periods == VERDICT.record_periods and s.verdict_options == VERDICT
    assert s.to_dict()["points"][0]["verdict"] == b.verdicts[0]


def test_verdict_sweep_points_chain_along_the_branch(verdict_band, model):
    """Every point is the verdict from the previous point's final state (the first from the
    equilibrium); the down branch lands on the upper attractor of the softening resonance."""
    for b in verdict_band.branches:
        start = None
        for i in range(len(b)):
            v = classify_operating_point(model, b.mesh_frequency_hz[i], options=VERDICT,
                                         initial_state=start)
            assert b.verdicts[i] == verdict_record(v)[0], (b.direction, i)
            assert b.start[i] == ("equilibrium" if i == 0 else "previous")
            start = (b.final_q[i], b.final_v[i])
    assert all(v["regime"] == "periodic" and v["rule"] == "P"
               for b in verdict_band.branches for v in b.verdicts)


def test_coexisting_attractors_of_a_verdict_sweep(verdict_band):
    """At 1775 Hz (inside the hysteresis band) up and down reach two period-1 orbits whose
    RMS differ by more than 5 %: two attractors, each with its own evidence."""
    up, down = verdict_band.branch("up"), verdict_band.branch("down")
    merged = verdict_band.coexisting_attractors()
    assert merged, "the sweep crosses the hysteresis band"
    for c in merged:
        i = list(up.mesh_frequency_hz).index(c["mesh_frequency_hz"])
        j = list(down.mesh_frequency_hz).index(c["mesh_frequency_hz"])
        assert abs(up.rms[i] - down.rms[j]) > 0.05 * max(up.rms[i], down.rms[j])
        assert c["coexisting"] and [a["directions"] for a in c["attractors"]] == [["up"], ["down"]]
        assert [a["rms"] for a in c["attractors"]] == [up.rms[i], down.rms[j]]
        assert all(a["max_multiplier"] < 1 and a["rule"] == "P" for a in c["attractors"])
    # where the two branches agree within 5 % nothing is listed
    agree = [f for f, a, b in zip(up.mesh_frequency_hz, up.rms, down.rms[::-1])
             if abs(a - b) <= 0.05 * max(a, b)]
    assert not {c["mesh_frequency_hz"] for c in merged} & set(agree)
    assert verdict_band.to_dict()["coexisting_attractors"] == merged


def test_a_verdict_sweep_saves_and_loads_with_its_verdicts(verdict_band, tmp_path):
    from gearbif.io import load_result, save_result

    save_result(verdict_band, tmp_path / "s.npz")
    back = load_result(tmp_path / "s.npz")
    assert results_equal(back, verdict_band) and back.verdict_options == VERDICT


def test_a_plain_sweep_carries_no_regime_and_a_verdict_sweep_takes_no_options(model):
    plain = frequency_sweep(model, 3000.0, 3100.0, 2, options=SimulationOptions(transient_periods=5,
                                                                                periods=3),
                            progress=False)
    assert plain.branch("up").verdicts is None and plain.verdict_options is None
    assert "verdict" not in plain.to_dict()["points"][0] and plain.coexisting_attractors() == []
    with pytest.raises(CaseError, match="give verdict options only"):
        frequency_sweep_spec(model, 3000.0, 3100.0, 2, options=OPTS, verdict=VERDICT)
    with pytest.raises(CaseError, match="verdict: expected VerdictOptions"):
        frequency_sweep_spec(model, 3000.0, 3100.0, 2, verdict={"max_periods": 10})


def test_verdict_sweep_checkpoint_resumes_identically_and_refuses_damage(verdict_band, tmp_path,
                                                                         monkeypatch):
    path = tmp_path / "v.ckpt"
    real = sweep_mod.classify_operating_point
    calls = {"n": 0}

    def interrupted(*a, **k):
        calls["n"] += 1
        if calls["n"] > 4:           # the up branch (3) and one point of the down branch
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(sweep_mod, "classify_operating_point", interrupted)
    with pytest.raises(KeyboardInterrupt):
        frequency_sweep(CASE, 1650.0, 1900.0, 3, "both", verdict=VERDICT, progress=False,
                        checkpoint=path)
    monkeypatch.setattr(sweep_mod, "classify_operating_point", real)
    lines = path.read_text().splitlines()
    assert len(lines) == 1 + 4 and json.loads(lines[0])["sweep"]["verdict"] == VERDICT.to_dict()
    resumed = frequency_sweep(CASE, 1650.0, 1900.0, 3, "both", verdict=VERDICT, progress=False,
                              checkpoint=path)
    assert resumed.counters["points_resumed"] == 4 and resumed.counters["points_computed"] == 2
    assert results_equal(_strip_timing(resumed), _strip_timing(verdict_band))
    # another budget is another sweep
    with pytest.raises(CaseError, match="different sweep"):
        frequency_sweep(CASE, 1650.0, 1900.0, 3, "both", progress=False, checkpoint=path,
                        verdict=VerdictOptions(transient_periods=100, record_periods=20,
                                               max_periods=100))
    # a damaged stored verdict is refused in one line naming the point and the field
    recs = [json.loads(x) for x in lines[1:]]
    recs[1]["verdict"]["regime"] = "chaos"
    path.write_text("\n".join([lines[0]] + [json.dumps(r) for r in recs]) + "\n")
    with pytest.raises(CaseError) as err:
        frequency_sweep(CASE, 1650.0, 1900.0, 3, "both", verdict=VERDICT, progress=False,
                        checkpoint=path)
    msg = str(err.value)
    assert "\n" not in msg and "field 'verdict.regime' must be one of" in msg and "point 1" in msg


@pytest.mark.slow
def test_parallel_verdict_sweep_equals_serial(verdict_band):
    spec = frequency_sweep_spec(CASE, 1650.0, 1900.0, 3, direction="both", verdict=VERDICT)
    (par,) = parallel_sweeps([spec], workers=2, progress=False)
    assert results_equal(_strip_timing(par), _strip_timing(verdict_band))
