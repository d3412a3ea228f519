"""Contents of a failed simulation: the computed part, NaN after it, refusals with one line.

A run that stops early (here: a step limit) must keep what it computed before
the failure, exactly what an uninterrupted run computes there (same steps),
mark every later sample as not computed (NaN, contact code 2) instead of
handing out the kernel's uninitialised output buffers (which held the
previous run's numbers), and say what failed and where. Measures, files and
plots refuse it, or use the computed part when asked to.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import re

import numpy as np
import pytest

from gearbif import build_model, load_case, simulate
from gearbif.integrate import flow, partial
from gearbif.integrate.result import CONTACT_UNKNOWN, FailedRunError, SimulationOptions
from gearbif.io import load_result, results_equal, save_result, simulation_summary
from gearbif.kernels import rk
from gearbif.plotting import (plot_phase_portrait, plot_poincare, plot_simulation_overview,
                              plot_spectrum, plot_time_history)

simulate_mod = importlib.import_module("gearbif.integrate.simulate")   # the package exports the function

CASE = "masoumi2015-rotational"
F = 1800.0               # period-one response with contact loss on the ring meshes
OPTS = SimulationOptions(transient_periods=20, periods=5)


@pytest.fixture(scope="module")
def model():
    return build_model(load_case(CASE))


@pytest.fixture(scope="module")
def full(model):
    """The uninterrupted run (also fills memory that a later failed run could reuse)."""
    r = simulate(model, F, options=OPTS)
    assert r.success and r.computed_samples == r.t.size
    return r


def _one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


@pytest.fixture(scope="module")
def transient_steps(model):
    """Steps of the 20-period transient alone (the same integration simulate starts with)."""
    args = model.args(F, model.case.sun_torque)
    fr = flow.gear_flow(model, args, model.equilibrium_state(), 0.0, 20.0, rtol=OPTS.rtol,
                        atol=flow.default_atol(model, OPTS.rtol, factor=1.0), max_events=0)
    assert fr.ok
    return int(fr.counters[rk.C_NSTEP])


@pytest.fixture(scope="module")
def failed_recorded(model, full, transient_steps):
    """The same run with a step limit that ends it in the middle of the recorded part."""
    recorded = full.counters["steps"] - transient_steps
    assert recorded > 20
    limit = transient_steps + recorded // 2
    simulate(model, F, options=OPTS)                 # a successful run right before
    return simulate(model, F, options=dataclasses.replace(OPTS, max_steps=limit))


def test_recorded_failure_keeps_the_computed_part_and_marks_the_rest(full, failed_recorded):
    r = failed_recorded
    assert not r.success
    m = re.fullmatch(r"maximum number of steps reached at t = (\S+) s "
                     r"\(mesh period (\d+) of 25, recorded period (\d+) of 5\)", r.status)
    assert m, r.status
    t_stop, period, rec_period = float(m.group(1)), int(m.group(2)), int(m.group(3))
    assert period == rec_period + 20 and 21 <= period <= 25
    assert math.floor(t_stop * F) + 1 == period
    k = r.computed_samples
    assert 0 < k < r.t.size
    # the computed prefix is exactly the samples up to where the run stopped
    assert r.t[k - 1] <= t_stop * (1 + 1e-6) and r.t[k] > t_stop * (1 - 1e-6)
    for a in (r.q, r.v, r.mesh_deflection, r.mesh_force):
        assert np.all(np.isnan(a[k:])) and np.all(np.isfinite(a[:k]))
    assert np.all(r.contact[k:] == CONTACT_UNKNOWN)
    assert np.all(np.isin(r.contact[:k], (-1, 0, 1)))
    # the same steps up to the failure: the computed part agrees with the full run
    scale = np.max(np.abs(full.q))
    np.testing.assert_allclose(r.q[:k], full.q[:k], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(r.mesh_force[:k], full.mesh_force[:k], rtol=0,
                               atol=1e-12 * np.max(np.abs(full.mesh_force)))
    assert np.array_equal(r.contact[:k], full.contact[:k])
    n_ev = len(r.events)
    assert 0 < n_ev < len(full.events)
    assert [e.time for e in r.events] == pytest.approx([e.time for e in full.events[:n_ev]],
                                                        rel=1e-12)


def test_measures_of_a_failed_run_refuse_with_one_line(failed_recorded):
    r = failed_recorded
    for call in (lambda: r.rms(), lambda: r.peak_to_peak("planet1.u"),
                 lambda: r.contact_fractions(), lambda: r.stroboscopic()):
        with pytest.raises(FailedRunError) as exc:
            call()
        text = _one_line(exc)
        assert r.status in text and f"{r.computed_samples} of {r.t.size} samples" in text


def test_computed_only_measures_the_computed_part(full, failed_recorded):
    r, k = failed_recorded, failed_recorded.computed_samples
    x = full.coordinate("sun.u")[:k]
    assert r.rms(computed_only=True) == pytest.approx(np.std(x), rel=1e-9)
    assert r.peak_to_peak(computed_only=True) == pytest.approx(np.ptp(x), rel=1e-9)
    fr = r.contact_fractions(computed_only=True)
    for mesh, d in fr.items():
        assert sum(d.values()) == pytest.approx(1.0, abs=1e-12)
        j = r.mesh_names.index(mesh)
        assert d["separated"] == pytest.approx(np.mean(full.contact[:k, j] == 0), abs=1e-12)
    strobe = r.stroboscopic(computed_only=True)
    spp = r.samples_per_period
    assert strobe.shape == (len(range(0, k, spp)), 2 * len(r.dof_names))
    assert np.all(np.isfinite(strobe))
    np.testing.assert_allclose(strobe, full.stroboscopic()[:strobe.shape[0]], rtol=1e-9, atol=0)
    # a successful run: computed_only changes nothing
    assert full.rms(computed_only=True) == full.rms()


def test_transient_failure_computes_no_sample(model, full):
    simulate(model, F, options=OPTS)                 # memory the failed run could reuse
    r = simulate(model, F, options=dataclasses.replace(OPTS, max_steps=100))
    assert re.fullmatch(r"maximum number of steps reached at t = \S+ s "
                        r"\(mesh period \d+ of 25, in the transient\)", r.status), r.status
    assert r.computed_samples == 0 and r.computed == slice(0, 0)
    assert np.all(np.isnan(r.q)) and np.all(np.isnan(r.v)) and np.all(np.isnan(r.mesh_force))
    assert np.all(r.contact == CONTACT_UNKNOWN) and r.events == ()
    with pytest.raises(FailedRunError, match="failed before its first sample"):
        r.rms(computed_only=True)
    s = simulation_summary(r)
    assert s["status"] == r.status and s["rms"] is None and s["contact_fractions"] is None
    assert s["computed_samples"] == 0 and s["samples"] == r.t.size


def test_saving_a_failed_run_is_refused_unless_asked(failed_recorded, tmp_path):
    path = tmp_path / "failed.npz"
    with pytest.raises(FailedRunError) as exc:
        save_result(failed_recorded, path, case=CASE)
    assert failed_recorded.status in _one_line(exc) and not path.exists()
    save_result(failed_recorded, path, case=CASE, allow_failed=True)
    back = load_result(path)
    assert results_equal(back, failed_recorded)
    assert back.computed_samples == failed_recorded.computed_samples and not back.success


@pytest.mark.parametrize("plot", [plot_time_history, plot_spectrum, plot_phase_portrait,
                                  plot_poincare, plot_simulation_overview])
def test_plots_refuse_a_failed_run_or_show_its_computed_part(failed_recorded, plot):
    with pytest.raises(FailedRunError) as exc:
        plot(failed_recorded)
    assert failed_recorded.status in _one_line(exc)
    fig = plot(failed_recorded, computed_only=True)
    titles = [a.get_title() for a in fig.axes] + [fig.get_suptitle()]
    assert any("computed part of a failed run" in t for t in titles)
    drawn = np.concatenate([ln.get_xdata() for a in fig.axes for ln in a.get_lines()])
    assert drawn.size and np.all(np.isfinite(drawn))


# every failing kernel status, including ones added later (e.g. "diverged"), reaches the
# user with the samples after the stop marked: a recorded run cut short at tau = 22.5
@pytest.mark.parametrize("code", sorted(c for c in flow.STATUS_TEXT if c < 0))
def test_any_failing_kernel_status_is_reported_with_where(model, full, monkeypatch, code):
    real = simulate_mod.gear_flow

    def stops_early(model_, args, y, tau0, tau1, **kw):
        if tau0 == 0.0:
            return real(model_, args, y, tau0, tau1, **kw)
        fr = real(model_, args, y, tau0, 22.5, **kw)       # samples after 22.5 never written
        assert fr.ok
        return dataclasses.replace(fr, status=code)

    monkeypatch.setattr(simulate_mod, "gear_flow", stops_early)
    r = simulate(model, F, options=OPTS)
    assert r.status == f"{flow.STATUS_TEXT[code]} at t = {22.5 / F:.6g} s (mesh period 23 of 25, " \
                       f"recorded period 3 of 5)"
    k = r.computed_samples
    assert k == 251                                  # tau_j = 20 + j / 100 <= 22.5
    assert np.all(np.isnan(r.q[k:])) and np.all(r.contact[k:] == CONTACT_UNKNOWN)
    # another last step (to 22.5): equal within ten times the tolerance (measured: 1e-11 of the swing)
    np.testing.assert_allclose(r.q[:k], full.q[:k], rtol=0, atol=10 * OPTS.rtol * np.ptp(full.q[:, 0]))
    with pytest.raises(FailedRunError, match=re.escape(flow.STATUS_TEXT[code])):
        r.rms()


def test_the_diverged_status_reaches_the_user_when_the_kernel_has_it(model, monkeypatch):
    code = getattr(rk, "STATUS_DIVERGED", -5)
    text = flow.STATUS_TEXT.get(code, "diverged: the state grew beyond the model's bound")
    monkeypatch.setitem(flow.STATUS_TEXT, code, text)
    real = simulate_mod.gear_flow

    def diverges(model_, args, y, tau0, tau1, **kw):
        fr = real(model_, args, y, tau0, min(tau1, 3.25), **kw)
        return dataclasses.replace(fr, status=code)

    monkeypatch.setattr(simulate_mod, "gear_flow", diverges)
    r = simulate(model, F, options=OPTS)
    assert r.status.startswith("diverged") and "in the transient" in r.status
    assert r.computed_samples == 0


def test_where_a_run_stopped_is_counted_from_the_start():
    assert partial.stopped_at("x", 0.0, 1000.0, 10, 4) == "x at t = 0 s (mesh period 1 of 10, in the transient)"
    assert partial.stopped_at("x", 3.999, 1000.0, 10, 4).endswith("(mesh period 4 of 10, in the transient)")
    assert partial.stopped_at("x", 4.0, 1000.0, 10, 4).endswith(
        "(mesh period 5 of 10, recorded period 1 of 6)")
    assert partial.stopped_at("x", 1.5, 2000.0, 2) == "x at t = 0.00075 s (mesh period 2 of 2)"
    tau = np.arange(10) / 4.0
    assert partial.computed_count(tau, True, 0.0) == 10
    assert partial.computed_count(tau, False, 1.0) == 5      # 0, .25, .5, .75, 1.0
    assert partial.computed_count(tau, False, -1.0) == 0
    assert partial.computed_count(tau, False, math.nan) == 0
