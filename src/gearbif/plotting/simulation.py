"""Plots of one simulation: time history, phase portrait, spectrum, Poincare map.

Every function returns a :class:`matplotlib.figure.Figure` (built without
pyplot, rendered by the Agg canvas, so nothing here needs a display or
touches global backend state) and accepts ``ax=`` to draw into an existing
axes instead. Quantities are in SI units with an SI prefix chosen for
readability (e.g. micrometres for gear rotations carried as arc length).

A failed simulation is refused with
:class:`~gearbif.integrate.result.FailedRunError` (one line naming its
status); with ``computed_only=True`` the plots show the part it computed
before it stopped, and say so in the title.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ..sweeps.result import coordinate_unit, si_scale, velocity_coordinate  # noqa: F401

FONT = {"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9}
def coordinate_label(name: str) -> str:
    """Readable axis label of a coordinate name (without unit)."""
    if name.startswith("mesh:"):
        return f"mesh deflection Δ {name[5:]}"
    if name.startswith("force:"):
        return f"mesh force {name[6:]}"
    body, _, axis = name.rpartition(".")
    rate = axis.endswith("_dot")
    axis = axis[:-4] if rate else axis
    sym = {"u": "u = r·θ", "theta": "θ", "x": "x", "y": "y"}.get(axis, axis)
    if rate:
        sym = {"u": "du/dt", "theta": "dθ/dt"}.get(axis, f"d{axis}/dt")
    return f"{body} {sym}"


def axis_label(name: str, unit: str) -> str:
    return f"{coordinate_label(name)} [{unit}]"


def _axes(ax, figsize=(6.4, 4.0)):
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, dpi=110, layout="constrained")
    return fig, fig.add_subplot()


def set_wrapped_title(ax, text: str, **kw) -> None:
    """``ax.set_title`` with the text broken into lines that fit the axes' width.

    Width in characters from the axes' share of the figure width at about
    0.55 em per character of the title font; the title is never cut off at
    the figure's edge.
    """
    import textwrap

    from matplotlib.font_manager import FontProperties

    size = FontProperties(size=kw.get("fontsize", FONT["axes.titlesize"])).get_size_in_points()
    width_in = ax.figure.get_figwidth() * ax.get_position().width
    chars = max(int(width_in * 72.0 / (0.55 * size)), 20)
    ax.set_title("\n".join(textwrap.wrap(text, chars)) or text, **kw)


def _style(ax) -> None:
    ax.grid(True, alpha=0.3, linewidth=0.6)
    ax.tick_params(labelsize=FONT["font.size"] - 1)


def _title(result, what: str) -> str:
    return f"{what}: {result.case_name}, f_m = {result.mesh_frequency_hz:.6g} Hz"


def _record(result, what: str, computed_only: bool, *names: str):
    """(t, columns of ``names``) a plot may show: see the module docstring."""
    rows = result.valid_samples(what, computed_only)
    return (result.t[rows],) + tuple(result.coordinate(n)[rows] for n in names)


def _partial_note(result) -> str:
    return "" if result.success else " (computed part of a failed run)"


def plot_time_history(result, coordinate: str = "sun.u", periods: int | None = None, ax=None,
                      computed_only: bool = False):
    """The last ``periods`` recorded mesh periods (default: up to 5) of ``coordinate``."""
    t, x = _record(result, "time history plot", computed_only, coordinate)
    fig, ax = _axes(ax)
    spp = result.samples_per_period
    n = max(1, min(5 if periods is None else int(periods), result.options.periods))
    x, t = x[-n * spp:], t[-n * spp:]
    fx, ux = si_scale(x, coordinate_unit(coordinate))
    t_ms = (t - t[0]) * 1e3
    ax.plot(t_ms, x * fx, lw=1.3, color="C0")
    strobe = slice(0, None, spp)
    ax.plot(t_ms[strobe], x[strobe] * fx, "o", ms=4, color="C3", label="stroboscopic samples")
    ax.ticklabel_format(useOffset=False)
    ax.set_xlabel("time from start of shown record [ms]")
    ax.set_ylabel(axis_label(coordinate, ux))
    set_wrapped_title(ax, _title(result, f"Time history, last {n} mesh periods") + _partial_note(result))
    ax.legend(loc="best")
    _style(ax)
    return fig


POINTS_PER_HARMONIC = 24
"""Drawn points per cycle of the highest significant harmonic in a phase portrait."""


def highest_harmonic(x: np.ndarray, samples_per_period: int, rel: float = 1e-3) -> float:
    """Highest frequency [cycles per mesh period] whose amplitude exceeds ``rel`` of the largest."""
    x = np.asarray(x, dtype=float)
    if x.size < 4:
        return 0.0
    a = np.abs(np.fft.rfft(x - x.mean()))
    f = np.fft.rfftfreq(x.size, d=1.0 / samples_per_period)
    big = a[1:].max() if a.size > 1 else 0.0
    if big == 0.0:
        return 0.0
    return float(f[1:][a[1:] > rel * big].max())


def dense_trajectory(x, v, samples_per_period: int, max_factor: int = 16):
    """(x, v) resampled by cubic splines in time so that the highest significant harmonic
    (:func:`highest_harmonic`) gets :data:`POINTS_PER_HARMONIC` points per cycle.

    The samples themselves are kept (the spline passes through them); a
    response whose harmonics the record resolves already densely enough is
    returned unchanged.
    """
    x, v = np.asarray(x, dtype=float), np.asarray(v, dtype=float)
    h = max(highest_harmonic(x, samples_per_period), highest_harmonic(v, samples_per_period))
    factor = int(min(max(math.ceil(POINTS_PER_HARMONIC * h / samples_per_period), 1), max_factor))
    if factor == 1 or x.size < 4:
        return x, v
    from scipy.interpolate import CubicSpline

    t = np.arange(x.size, dtype=float)
    td = np.linspace(0.0, x.size - 1.0, (x.size - 1) * factor + 1)
    return CubicSpline(t, x)(td), CubicSpline(t, v)(td)


def plot_phase_portrait(result, coordinate: str = "sun.u", ax=None, computed_only: bool = False):
    """Trajectory in the (coordinate, rate) plane over the recorded periods."""
    rate = velocity_coordinate(coordinate)
    if rate is None:
        raise ValueError(f"coordinate: '{coordinate}' has no recorded rate for a phase portrait")
    _, x, v = _record(result, "phase portrait", computed_only, coordinate, rate)
    fig, ax = _axes(ax)
    fx, ux = si_scale(x, coordinate_unit(coordinate))
    fv, uv = si_scale(v, coordinate_unit(rate))
    xd, vd = dense_trajectory(x, v, result.samples_per_period)
    ax.plot(xd * fx, vd * fv, lw=0.7, color="C0", alpha=0.8)
    s = result.samples_per_period
    ax.plot(x[::s] * fx, v[::s] * fv, "o", ms=4, color="C3", label="Poincaré (stroboscopic)")
    ax.set_xlabel(axis_label(coordinate, ux))
    ax.set_ylabel(axis_label(rate, uv))
    set_wrapped_title(ax, _title(result, "Phase portrait") + _partial_note(result))
    ax.ticklabel_format(useOffset=False)
    ax.legend(loc="best")
    _style(ax)
    return fig


def amplitude_spectrum(x: np.ndarray, sample_rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(f [Hz], one-sided amplitude) of the mean-removed record, rectangular window.

    With an integer number of mesh periods on record the mesh harmonics fall
    on bins exactly: a component A cos(2 pi k f_m t) shows amplitude A.
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    spec = np.abs(np.fft.rfft(x - x.mean())) * 2.0 / n
    if n % 2 == 0:
        spec[-1] /= 2.0
    return np.fft.rfftfreq(n, d=1.0 / sample_rate_hz), spec


def plot_spectrum(result, coordinate: str = "sun.u", max_order: float = 6.0, ax=None,
                  computed_only: bool = False):
    """Amplitude spectrum (log scale) vs frequency [Hz], mesh orders on the top axis."""
    _, x = _record(result, "spectrum plot", computed_only, coordinate)
    fig, ax = _axes(ax)
    fm = result.mesh_frequency_hz
    f, a = amplitude_spectrum(x, fm * result.samples_per_period)
    keep = (f > 0) & (f <= (max_order + 0.3) * fm)
    fa, ua = si_scale(a[keep], coordinate_unit(coordinate))
    floor = max(float(np.max(a[keep])) * 1e-7, 1e-300) if np.any(keep) else 1e-300
    ax.semilogy(f[keep], np.maximum(a[keep], floor) * fa, lw=1.0, color="C0")
    ax.set_ylim(bottom=floor * fa)
    ax.set_xlim(0, (max_order + 0.3) * fm)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"amplitude of {coordinate_label(coordinate)} [{ua}]")
    top = ax.secondary_xaxis("top", functions=(lambda h: h / fm, lambda o: o * fm))
    top.set_xticks(np.arange(0, math.floor(max_order) + 1))
    top.set_xticklabels([f"{k}×" for k in range(0, math.floor(max_order) + 1)])
    top.set_xlabel("mesh order (multiples of f_m)")
    for k in range(1, math.floor(max_order) + 1):
        ax.axvline(k * fm, color="0.6", lw=0.6, ls=":")
    set_wrapped_title(ax, _title(result, "Amplitude spectrum") + _partial_note(result), pad=4)
    _style(ax)
    return fig


def plot_poincare(result, coordinate: str = "sun.u", every: int = 1, ax=None,
                  computed_only: bool = False):
    """Stroboscopic Poincaré map: (coordinate, rate) once per ``every`` mesh periods.

    The trajectory is drawn faintly behind the samples and sets the axis
    limits, so that a period-1 orbit shows as one dot (not as round-off
    scatter blown up to the full axes), period k as k dots.
    """
    rate = velocity_coordinate(coordinate)
    if rate is None:
        raise ValueError(f"coordinate: '{coordinate}' has no recorded rate for a Poincaré map")
    _, xa, va = _record(result, "Poincaré plot", computed_only, coordinate, rate)
    fig, ax = _axes(ax)
    s = result.samples_per_period * every
    x, v = xa[::s], va[::s]
    fx, ux = si_scale(xa, coordinate_unit(coordinate))
    fv, uv = si_scale(va, coordinate_unit(rate))
    ax.plot(xa * fx, va * fv, lw=0.5, color="0.75", label="trajectory")
    ax.plot(x * fx, v * fv, "o", ms=5, color="C3", alpha=0.85, label=f"{x.size} samples")
    ax.ticklabel_format(useOffset=False)
    ax.set_xlabel(axis_label(coordinate, ux))
    ax.set_ylabel(axis_label(rate, uv))
    set_wrapped_title(ax, _title(result, f"Poincaré map (every {every} mesh period"
                                        f"{'s' if every > 1 else ''})") + _partial_note(result))
    ax.legend(loc="upper right")
    _style(ax)
    return fig


def plot_simulation_overview(result, path=None, coordinate: str = "sun.u",
                             computed_only: bool = False):
    """2x2 panel: time history, phase portrait, spectrum, Poincaré map; saved to ``path``."""
    result.valid_samples("simulation overview plot", computed_only)   # refuses a failed run
    rms = result.rms(coordinate, computed_only=computed_only)
    fig = Figure(figsize=(12.0, 8.5), dpi=110, layout="constrained")
    axs = fig.subplots(2, 2)
    plot_time_history(result, coordinate, ax=axs[0, 0], computed_only=computed_only)
    has_rate = velocity_coordinate(coordinate) is not None
    if has_rate:
        plot_phase_portrait(result, coordinate, ax=axs[0, 1], computed_only=computed_only)
        plot_poincare(result, coordinate, ax=axs[1, 1], computed_only=computed_only)
    else:
        for a in (axs[0, 1], axs[1, 1]):
            a.text(0.5, 0.5, f"no recorded rate of {coordinate}", ha="center", va="center")
            a.set_axis_off()
    plot_spectrum(result, coordinate, ax=axs[1, 0], computed_only=computed_only)
    for a in axs.flat:  # the suptitle carries case and frequency
        a.set_title(a.get_title().replace("\n", " ").split(":")[0])
    fig.suptitle(f"{result.case_name}: f_m = {result.mesh_frequency_hz:.6g} Hz, "
                 f"T = {result.torque:.6g} N m, RMS {coordinate_label(coordinate)} = "
                 f"{_fmt(rms, coordinate_unit(coordinate))}{_partial_note(result)}, "
                 f"status {result.status}")
    if path is not None:
        fig.savefig(path)
    return fig


def _fmt(x: float, unit: str) -> str:
    f, u = si_scale([x], unit)
    return f"{x * f:.4g} {u}"
