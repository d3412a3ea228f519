"""Sweeps in the report: RMS curve, bifurcation diagram, regime strips of the stored verdicts.

A sweep computed with a verdict at every point (``SweepSpec.verdict``) shows a
strip per direction coloured by the stored verdicts, lists its points without
a decided regime (with their reasons) and its coexisting attractors; a plain
sweep carries no regime and the report does not invent one.
"""

from __future__ import annotations

import numpy as np

from ..sweeps.result import SweepResult
from .report_regimes import (coexisting_blocks, counts_table, regime_colour, regime_legend,
                             unresolved_blocks, verdict_regime_key)
from .report_sections import Fig, Para, Section, Table, _figure, figure_png, fmt


def sweep_figure(sweep: SweepResult, natural_hz, name: str) -> Fig:
    """RMS curve, brute-force bifurcation diagram and, with verdicts, a regime strip per direction."""
    from .sweep import parameter_label, plot_amplitude_frequency, plot_bifurcation

    strips = sweep.has_verdicts
    fig = _figure((10.0, 9.8 if strips else 8.5))
    ratios = [3, 3, 0.35 * len(sweep.branches) + 0.3] if strips else [1, 1]
    axs = fig.subplots(len(ratios), 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    plot_amplitude_frequency(sweep, ax=axs[0], natural_frequencies_hz=natural_hz)
    plot_bifurcation(sweep, ax=axs[1], natural_frequencies_hz=natural_hz)
    for ax in axs[:-1]:
        ax.set_xlabel("")
    labels = ()
    if strips:
        ax, keys = axs[2], []
        for row, b in enumerate(sweep.branches):
            ks = [verdict_regime_key(v, st) for v, st in zip(b.verdicts, b.status)]
            keys += ks
            ax.scatter(b.parameter_values(sweep.parameter), np.full(len(ks), row), marker="s", s=36,
                       c=[regime_colour(k) for k in ks], edgecolors="0.3", linewidths=0.4)
        ax.set_yticks(range(len(sweep.branches)), [b.direction for b in sweep.branches])
        ax.set_ylim(-0.6, len(sweep.branches) - 0.4)
        ax.set_xlabel(parameter_label(sweep))
        ax.set_title("regime verdict of each point (each continuing from the previous one)",
                     fontsize=9)
        handles = regime_legend(keys)
        labels = tuple(h.get_label() for h in handles)
        fig.legend(handles=handles, loc="outside lower center", ncol=6, fontsize=8, frameon=False)
    out = figure_png(fig, name, f"Sweep of {sweep.case_name}: RMS (mean removed) of "
                     f"{sweep.coordinate}, up and down; stroboscopic samples (brute-force "
                     "bifurcation diagram); natural frequencies dotted"
                     + ("; stored regime verdict per point." if strips else "."))
    out.legend = labels
    return out


def _hysteresis(s: SweepResult, k: int, special: list) -> list:
    bands = s.hysteresis_bands()
    b0 = s.branches[0]
    jump = lambda j: "—" if j is None else f"{j[0]:.6g} → {j[1]:.6g}"  # noqa: E731
    rows = [[fmt(b["lo"], 6), fmt(b["hi"], 6), str(b["points"]), b["upper"],
             jump(b["up_jump"]), jump(b["down_jump"])] for b in bands]
    for b in bands if s.parameter == "mesh_frequency_hz" else ():
        for kind, j in (("jump (up sweep)", b["up_jump"]), ("jump (down sweep)", b["down_jump"])):
            if j is not None:
                special.append({"source": f"sweep {k}", "kind": kind, "torque": b0.torque[0],
                                "mesh_frequency_hz": 0.5 * (j[0] + j[1]), "mesh": None,
                                "detail": f"between {j[0]:.6g} and {j[1]:.6g} Hz"})
    if not rows:
        return [Para("Up and down sweeps agree within 10 % everywhere.")]
    return [Table(["from", "to", "points", "upper branch", "up sweep jumps", "down sweep jumps"],
                  rows, "Hysteresis: where up and down RMS differ by more than 10 %")]


def sweeps_section(sweeps, model, doc: dict, special: list) -> Section | None:
    """Sweep figures, hysteresis bands and the stored verdicts; jumps go to ``special``."""
    if not sweeps:
        return None
    sec = Section("Frequency and torque sweeps", "sweeps")
    natural = None if model is None else [g.frequency_hz for g in model.modal.groups if g.frequency_hz > 0]
    doc["sweeps"] = []
    for k, (s, src) in enumerate(sweeps, start=1):
        o, b0 = s.options, s.branches[0]
        fixed = (f"sun torque {b0.torque[0]:.6g} N m" if s.parameter == "mesh_frequency_hz"
                 else f"mesh frequency {b0.mesh_frequency_hz[0]:.6g} Hz")
        v = s.verdict_options
        per_point = (f"{o.transient_periods} transient + {o.periods} recorded mesh periods per "
                     f"point (rtol {o.rtol:g})" if v is None else
                     f"a regime verdict per point ({v.transient_periods} transient periods, "
                     f"evidence up to {v.max_periods} periods, {v.record_periods} recorded)")
        sec.blocks.append(Para(
            f"Sweep {k} ({src}): {s.parameter.replace('_hz', '').replace('_', ' ')} from "
            f"{s.values[0]:.6g} to {s.values[-1]:.6g} in {len(s.values)} points, "
            f"{' and '.join(s.directions)}; {fixed}; {per_point}, each point starting from the end "
            f"state of the previous one; status {s.status}; gearbif {s.gearbif_version}."))
        sec.blocks.append(sweep_figure(s, natural, f"sweep_{k}"))
        if len(s.branches) == 2:
            sec.blocks += _hysteresis(s, k, special)
        if s.has_verdicts:
            points = s.points()
            sec.blocks.append(counts_table(points, "Sweep points per verdict",
                                           columns=s.directions))
            sec.blocks += unresolved_blocks(points, "sweep", s.unit)
            sec.blocks += coexisting_blocks(s.coexisting_attractors(), "sweep", s.unit)
        else:
            sec.blocks.append(Para("This sweep carries no regime verdicts (a plain sweep); its "
                                   "points are not classified here."))
        doc["sweeps"].append({**s.to_dict(), "source": src})
    return sec
