"""Plots of sweeps: amplitude-frequency curves and brute-force bifurcation diagrams.

Up sweeps are drawn solid with filled markers, down sweeps dashed with hollow
markers, so that where the branches coincide both stay visible and where they
differ (hysteresis between jumps) the two curves separate.

Failed points (a simulation that did not finish: its status says why) carry
no number; they are drawn as red crosses along the bottom of the axes, with
their count in the legend. A sweep whose every point failed is refused with
:class:`~gearbif.integrate.result.FailedRunError`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..integrate.result import FailedRunError
from ..sweeps.result import PARAMETER_UNITS, SweepResult, coordinate_unit
from .simulation import _style, coordinate_label, si_scale

QUANTITY_NAMES = {"rms": "RMS (mean removed)", "peak_to_peak": "peak-to-peak", "mean": "mean"}
BRANCH_STYLE = {"up": {"ls": "-", "marker": "o", "mfc": None},
                "down": {"ls": "--", "marker": "s", "mfc": "none"}}
PARAMETER_LABELS = {"mesh_frequency_hz": "mesh frequency f_m", "torque": "sun torque T"}


def parameter_label(sweep: SweepResult) -> str:
    return f"{PARAMETER_LABELS[sweep.parameter]} [{PARAMETER_UNITS[sweep.parameter]}]"


def _axes(ax, figsize=(8.0, 4.8)):
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, dpi=110, layout="constrained")
    return fig, fig.add_subplot()


LABEL_GAP = 0.03
"""Natural-frequency lines closer than this fraction of the swept range share one label."""


def _mark_frequencies(ax, sweep, frequencies_hz) -> None:
    """Dotted lines at natural frequencies, labelled by mode number.

    ``frequencies_hz``: every mode's frequency in the order of the modal table
    (counting multiplicity), so that mode k is labelled ωk and a repeated
    frequency ω2,3; lines closer than :data:`LABEL_GAP` of the range share one
    label, so labels never print over each other.
    """
    if frequencies_hz is None or sweep.parameter != "mesh_frequency_hz":
        return
    lo, hi = float(np.min(sweep.values)), float(np.max(sweep.values))
    groups: list[list] = []
    for k, f in enumerate((float(x) for x in frequencies_hz), start=1):
        if groups and abs(f - groups[-1][1]) <= 1e-6 * f + 0.5:
            groups[-1][0].append(k)
        else:
            groups.append([[k], f])
    shown = [(ks, f) for ks, f in groups if lo <= f <= hi and f > 0]
    clusters: list[list] = []
    for ks, f in shown:
        if clusters and f - clusters[-1][-1][1] <= LABEL_GAP * (hi - lo):
            clusters[-1].append((ks, f))
        else:
            clusters.append([(ks, f)])
    for cluster in clusters:
        for _, f in cluster:
            ax.axvline(f, color="0.45", lw=0.8, ls=":")
        text = ", ".join(f"ω{','.join(map(str, ks))} = {f:.0f}" for ks, f in cluster) + " Hz"
        ax.annotate(text, (cluster[0][1], 1.0), xycoords=("data", "axes fraction"),
                    xytext=(2, -3), textcoords="offset points", rotation=90,
                    va="top", ha="left", fontsize=8, color="0.3")


def _refuse_all_failed(sweeps, what: str) -> None:
    if not any(np.any(b.ok()) for s in sweeps for b in s.branches):
        raise FailedRunError(f"{what}: every point of the sweep failed ({sweeps[0].status})")


def _mark_failed(ax, sweeps) -> None:
    """Red crosses at the parameter values of failed points, along the bottom of the axes."""
    xs = [b.parameter_values(s.parameter)[~b.ok()] for s in sweeps for b in s.branches]
    xs = np.concatenate(xs) if xs else np.empty(0)
    if xs.size:
        ax.plot(xs, np.full(xs.size, 0.02), "x", ms=6, mew=1.4, color="red", clip_on=False,
                transform=ax.get_xaxis_transform(), label=f"failed point ({xs.size})")


def plot_amplitude_frequency(sweeps, labels=None, quantity: str = "rms", ax=None, path=None,
                             natural_frequencies_hz=None):
    """Amplitude (RMS by default) of the sweep coordinate vs the swept parameter.

    Parameters
    ----------
    sweeps : SweepResult or list of them (same parameter and coordinate unit)
        Each gets one colour; its up and down branches are overlaid.
    labels : list of str, optional
        Legend names of the sweeps (default: case names).
    quantity : "rms", "peak_to_peak" or "mean"
    natural_frequencies_hz : optional linear natural frequencies to mark.
    path : save the figure there (PNG by extension).
    """
    sweeps = [sweeps] if isinstance(sweeps, SweepResult) else list(sweeps)
    if not sweeps:
        raise ValueError("sweeps: nothing to plot")
    if quantity not in QUANTITY_NAMES:
        raise ValueError(f"quantity: one of {', '.join(QUANTITY_NAMES)}, got {quantity!r}")
    _refuse_all_failed(sweeps, "amplitude plot")
    labels = [s.case_name for s in sweeps] if labels is None else list(labels)
    fig, ax = _axes(ax)
    unit = coordinate_unit(sweeps[0].coordinate)
    allv = np.concatenate([getattr(b, quantity) for s in sweeps for b in s.branches])
    fy, uy = si_scale(allv, unit)
    many = max(len(s.values) for s in sweeps)
    ms = 4.5 if many <= 60 else 3.0 if many <= 150 else 2.0
    for k, (s, lab) in enumerate(zip(sweeps, labels)):
        color = f"C{k}"
        for b in s.branches:
            st = BRANCH_STYLE[b.direction]
            x = b.parameter_values(s.parameter)
            order = np.argsort(x)
            arrow = "↑ up" if b.direction == "up" else "↓ down"
            ax.plot(x[order], getattr(b, quantity)[order] * fy, ls=st["ls"], marker=st["marker"],
                    ms=ms if b.direction == "up" else ms + 1, lw=1.2, color=color,
                    mfc=color if st["mfc"] is None else "none", mew=0.9,
                    label=f"{lab} ({arrow})" if len(sweeps) > 1 else f"{arrow} sweep")
    _mark_failed(ax, sweeps)
    s0 = sweeps[0]
    _mark_frequencies(ax, s0, natural_frequencies_hz)
    ax.set_xlabel(parameter_label(s0))
    ax.set_ylabel(f"{QUANTITY_NAMES[quantity]} of {coordinate_label(s0.coordinate)} [{uy}]")
    fixed = (f"T = {s0.branches[0].torque[0]:.6g} N m" if s0.parameter == "mesh_frequency_hz"
             else f"f_m = {s0.branches[0].mesh_frequency_hz[0]:.6g} Hz")
    title = f"{s0.case_name}: " if len(sweeps) == 1 else ""   # several: the legend names them
    ax.set_title(f"{title}{QUANTITY_NAMES[quantity]} of {s0.coordinate}, {fixed}")
    ax.legend(loc="best")
    ax.set_ylim(bottom=0 if quantity != "mean" else None)
    _style(ax)
    if path is not None:
        fig.savefig(path)
    return fig


def plot_bifurcation(sweep: SweepResult, ax=None, path=None, velocity: bool = False,
                     natural_frequencies_hz=None):
    """Brute-force bifurcation diagram: Poincaré samples vs the swept parameter.

    Up samples are small filled dots, down samples hollow circles in a second
    colour; a period-1 response shows one point per parameter value, period-k
    k points, quasiperiodic or chaotic responses a vertical smear.
    """
    _refuse_all_failed([sweep], "bifurcation diagram")
    fig, ax = _axes(ax)
    name = "poincare_velocity" if velocity else "poincare"
    unit = coordinate_unit(sweep.coordinate) + ("/s" if velocity else "")
    allv = np.concatenate([getattr(b, name).ravel() for b in sweep.branches])
    fy, uy = si_scale(allv, unit)
    for b in sweep.branches:
        p = getattr(b, name)
        x = np.repeat(b.parameter_values(sweep.parameter), p.shape[1])
        if b.direction == "up":
            ax.plot(x, p.ravel() * fy, ".", ms=2.5, color="C0", label="↑ up sweep")
        else:
            ax.plot(x, p.ravel() * fy, "o", ms=4.0, mfc="none", mew=0.6, color="C3",
                    alpha=0.7, label="↓ down sweep")
    _mark_failed(ax, [sweep])
    _mark_frequencies(ax, sweep, natural_frequencies_hz)
    what = coordinate_label(sweep.coordinate) + (" rate" if velocity else "")
    ax.set_xlabel(parameter_label(sweep))
    ax.set_ylabel(f"{what} at t = j/f_m [{uy}]")
    every = sweep.poincare_every
    ax.set_title(f"{sweep.case_name}: bifurcation diagram (stroboscopic samples, "
                 f"every {every} mesh period{'s' if every > 1 else ''})")
    ax.legend(loc="best", markerscale=2.0)
    _style(ax)
    if path is not None:
        fig.savefig(path)
    return fig


def plot_sweep_overview(sweep: SweepResult, path=None, natural_frequencies_hz=None):
    """RMS curve above the bifurcation diagram, sharing the parameter axis."""
    fig = Figure(figsize=(10.0, 8.5), dpi=110, layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    plot_amplitude_frequency(sweep, ax=top, natural_frequencies_hz=natural_frequencies_hz)
    plot_bifurcation(sweep, ax=bottom, natural_frequencies_hz=natural_frequencies_hz)
    top.set_xlabel("")
    if path is not None:
        fig.savefig(path)
    return fig
