"""Contact behaviour in the report: time separated and in back-side contact per mesh.

Two figures, each with one panel per contact state that occurs:

- from every sweep, the fraction of the recorded samples each mesh spends with
  its teeth apart (``separated_fraction``: :math:`|D| < b`) and in back-side
  contact (``back_fraction``: :math:`D \\le -b`) against mesh frequency, up
  sweeps solid and down sweeps dashed;
- along every continuation branch, the same fractions of its periodic orbits
  (the *contact signature* of the branch; stable parts solid, unstable dashed):
  each orbit is integrated once over its k mesh periods from the state the
  branch stored (:func:`gearbif.integrate.simulate` with no transient), which
  keeps an unstable orbit too, for one period.

A contact state that no mesh reaches gets no panel, and the section says so
in words instead of drawing a zero line.
"""

from __future__ import annotations

import numpy as np

from .report_sections import Fig, Para, Section, _figure, figure_png
from .simulation import _style

STATES = (("separated", "teeth apart (contact loss)"), ("back", "back-side contact"))
ORBIT_SAMPLES = 200
"""Samples per mesh period of a branch orbit's contact fractions."""


def _positive(y) -> bool:
    y = np.asarray(y, float)
    return bool(np.any(y[np.isfinite(y)] > 0))


def _panels(fig, x_label, series, title):
    """series: {state: [(x, y, label, colour, linestyle)]}; one panel per state with y > 0."""
    shown = [s for s, _ in STATES if any(_positive(y) for _, y, *_ in series.get(s, []))]
    axs = fig.subplots(len(shown), 1, sharex=True, squeeze=False)[:, 0]
    for ax, state in zip(axs, shown):
        for x, y, label, colour, ls in series[state]:
            o = np.argsort(x)
            ax.plot(x[o], 100 * y[o], ls=ls, color=colour, lw=1.4, marker=".", ms=4, label=label)
        ax.set_ylabel(f"time {dict(STATES)[state].split(' (')[0]} [%]")
        ax.set_ylim(bottom=0)
        _style(ax)
    axs[-1].set_xlabel(x_label)
    axs[0].set_title(title, fontsize=10)
    axs[0].legend(loc="best", fontsize=7, ncol=2)
    return shown


def _absent_words(shown) -> str:
    missing = [dict(STATES)[s] for s, _ in STATES if s not in shown]
    return ("" if not missing else " No mesh reaches " + " or ".join(missing) + ".")


def sweep_contact_figure(sweep, name: str) -> Fig | Para:
    """Fraction of time separated / in back contact per mesh vs mesh frequency (up solid, down dashed)."""
    series = {}
    for k, m in enumerate(sweep.mesh_names):
        for b in sweep.branches:
            x = b.parameter_values(sweep.parameter)
            for state, arr in (("separated", b.separated_fraction), ("back", b.back_fraction)):
                series.setdefault(state, []).append(
                    (x, arr[:, k], f"{m} ({b.direction})", f"C{k % 10}",
                     "-" if b.direction == "up" else "--"))
    if not any(_positive(y) for s in series.values() for _, y, *_ in s):
        return Para(f"Sweep of {sweep.case_name}: every mesh stays in drive-side contact at every "
                    "point (no contact loss, no back-side contact).")
    from .sweep import parameter_label

    fig = _figure((10.0, 6.0))
    shown = _panels(fig, parameter_label(sweep), series,
                    f"Contact per mesh along the sweep of {sweep.case_name} (up solid, down dashed)")
    return figure_png(fig, name, "Fraction of the recorded time each mesh spends with its teeth "
                      "apart and in back-side contact, per sweep point." + _absent_words(shown))


def branch_contact(branch, model) -> dict:
    """{state: (m, n_mesh) fractions} of the orbits of a branch (NaN where integration failed)."""
    from ..integrate import SimulationOptions, simulate

    n = len(branch)
    out = {s: np.full((n, model.n_mesh), np.nan) for s, _ in STATES}
    opts = SimulationOptions(transient_periods=0, periods=int(branch.period_k),
                             samples_per_period=ORBIT_SAMPLES)
    for i in range(n):
        f, T = float(branch.mesh_frequency_hz[i]), float(branch.torque[i])
        q, v = model.from_kernel_state(np.asarray(branch.states[i], float), f)
        sim = simulate(model, f, torque=T, options=opts, initial_state=(q, v))
        if not sim.success:
            continue
        fr = sim.contact_fractions()
        for j, mesh in enumerate(model.mesh_names):
            for s, _ in STATES:
                out[s][i, j] = fr[mesh][s]
    return out


def branch_contact_figure(branches, model, name: str) -> tuple[Fig | Para, list]:
    """The contact signature along continuation branches (stable solid, unstable dashed)."""
    series, data = {}, []
    branches = [b for b in branches if np.asarray(b.states).ndim == 2
                and np.asarray(b.states).shape[1] == 2 * model.n]
    if not branches:
        return Para("Contact signature of the branches left out: their files keep no orbit "
                    "states to integrate the orbits from (gearbif continue --out files and branch "
                    "files of older gearbif versions do not store them).",
                    note=True), data
    for k, b in enumerate(branches, start=1):
        fr = branch_contact(b, model)
        data.append(fr)
        x = np.asarray(b.parameter_values, float)
        st = np.asarray(b.stable, bool)
        for j, mesh in enumerate(model.mesh_names):
            for s, _ in STATES:
                for stable in (True, False):
                    y = np.where(st == stable, fr[s][:, j], np.nan)
                    if np.all(np.isnan(y)):
                        continue
                    series.setdefault(s, []).append(
                        (x, y, f"{mesh} (branch {k}, {'stable' if stable else 'unstable'})",
                         f"C{j % 10}", "-" if stable else "--"))
    if not any(_positive(y) for s in series.values() for _, y, *_ in s):
        return Para("Along the continuation branches every mesh stays in drive-side contact over "
                    "the whole orbit (contact signature: full contact)."), data
    param = branches[0].parameter
    fig = _figure((10.0, 6.0))
    shown = _panels(fig, "mesh frequency f_m [Hz]" if param == "mesh_frequency" else
                    "sun torque T [N m]", series,
                    f"Contact signature along the continuation branches of {branches[0].case_name}")
    return figure_png(fig, name, "Fraction of each periodic orbit's period that each mesh "
                      "spends with its teeth apart and in back-side contact, along the "
                      "continued branches (stable solid, unstable dashed); grazing points are "
                      "where a fraction leaves zero." + _absent_words(shown)), data


def contact_section(sweeps, branches, model, doc: dict) -> Section | None:
    """Contact behaviour: the sweeps' and the branches' figures (module docstring)."""
    if not sweeps and not branches:
        return None
    sec = Section("Contact behaviour", "contact")
    for k, (s, _) in enumerate(sweeps, start=1):
        if s.parameter == "mesh_frequency_hz":
            sec.blocks.append(sweep_contact_figure(s, f"contact_sweep_{k}"))
    if branches and model is not None:
        groups = {}
        for b, _ in branches:
            groups.setdefault(b.parameter, []).append(b)
        doc["branch_contact"] = []
        for param, bs in groups.items():
            try:
                block, data = branch_contact_figure(bs, model, f"contact_branches_{param}")
            except Exception as exc:  # noqa: BLE001 - the rest of the report stays
                block, data = Para(f"Contact signature left out ({type(exc).__name__}: {exc}).",
                                   note=True), []
            sec.blocks.append(block)
            doc["branch_contact"] += [{s: v.tolist() for s, v in d.items()} for d in data]
    elif branches:
        sec.blocks.append(Para("Contact signature of the branches left out: no case to "
                               "integrate the orbits with.", note=True))
    return sec if sec.blocks else None
