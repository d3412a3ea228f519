"""The map in the report: regime and RMS figures of the stored verdicts, and its section.

Every cell of the regime map is the stored verdict of its point
(:mod:`gearbif.maps`), coloured by its regime key
(:func:`gearbif.plotting.report_regimes.regime_colour`); ``undetermined`` and
``not_settled`` cells are hatched as well, symmetry-broken responses carry a
marker, and the section lists every point without a decided regime with its
reason, and the coexisting attractors of the up and down sweeps.
"""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from .report_regimes import (REGIME_HATCHES, SYMMETRY_MARKERS, coexisting_blocks, counts_table,
                             regime_colour, regime_legend, sort_key, unresolved_blocks,
                             verdict_regime_key)
from .report_sections import Para, Section, _figure, figure_png
from .simulation import si_scale

MISSING = "#f0f0f0"


def _edges(values) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        h = max(abs(v[0]) * 0.05, 1.0)
        return np.array([v[0] - h, v[0] + h])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def map_point_key(p: dict) -> tuple:
    """Regime key of a map point: its stored verdict (``failed`` if the point failed)."""
    return verdict_regime_key(p.get("verdict"), p.get("status", "ok"))


def _map_pair(fe, te, grids, title, **mesh):
    """Up and down panels (frequency x torque) of one quantity."""
    fig = _figure((12.0, min(1.6 + 0.9 * max(len(te) - 1, 2), 7.0) + 1.0))
    axs = fig.subplots(1, 2, sharey=True)
    for ax, d in zip(axs, ("up", "down")):
        m = ax.pcolormesh(fe, te, grids[d], edgecolors="white", linewidth=0.4, **mesh)
        ax.set_title(f"{'↑ up' if d == 'up' else '↓ down'} sweeps")
        ax.set_xlabel("mesh frequency f_m [Hz]")
    axs[0].set_ylabel("sun torque T [N m]")
    fig.suptitle(title)
    return fig, axs, m


def overlay_curves(axs, curves) -> list:
    """Draw continuation boundaries (fold / grazing curves in f x T) on map panels; legend handles."""
    handles = []
    styles = {"fold": ("-", "black"), "grazing": ("--", "#b15928")}
    for c in curves or ():
        ls, col = styles.get(c.kind, (":", "0.2"))
        for ax in np.atleast_1d(axs):
            ax.plot(c.mesh_frequency_hz, c.torque, ls, color=col, lw=1.8)
        label = c.kind + (f" ({c.mesh}, {c.side})" if c.kind == "grazing" and c.mesh else "") + " curve"
        handles.append(Line2D([], [], ls=ls, color=col, lw=1.8, label=label))
    return handles


def _marks(axs, mr, fe, te) -> list:
    """Hatch the cells without a decided regime, mark symmetry breaking; legend handles."""
    seen = set()
    for p in mr.points:
        ax = axs[0 if p["direction"] == "up" else 1]
        ti, fi = p["torque_index"], p["frequency_index"]
        hatch = REGIME_HATCHES.get(map_point_key(p)[0])
        if hatch:
            ax.add_patch(Rectangle((fe[fi], te[ti]), fe[fi + 1] - fe[fi], te[ti + 1] - te[ti],
                                   fill=False, hatch=hatch, edgecolor="0.25", linewidth=0))
        sym = (p.get("verdict") or {}).get("symmetry") if p.get("status") == "ok" else None
        if sym in SYMMETRY_MARKERS:
            ax.plot([p["mesh_frequency_hz"]], [p["torque"]], SYMMETRY_MARKERS[sym][0], color="k",
                    ms=7, mew=1.4)
            seen.add(sym)
    return [Line2D([], [], ls="", marker=SYMMETRY_MARKERS[s][0], color="k", ms=7, mew=1.4,
                   label=SYMMETRY_MARKERS[s][1]) for s in SYMMETRY_MARKERS if s in seen]


def map_figures(mr, name: str, curves=()) -> list:
    """Regime map of the stored verdicts (up and down sweeps side by side) and RMS map.

    ``curves``: fold / grazing curves from two-parameter continuation
    (:func:`gearbif.bifurcation.fold_curve`) overlaid as boundaries. The
    regime figure's :attr:`Fig.legend` lists its legend entries.
    """
    from matplotlib.colors import ListedColormap, LogNorm

    nt, nf = len(mr.grid.torque), len(mr.grid.mesh_frequency_hz)
    fe, te = _edges(mr.grid.mesh_frequency_hz), _edges(mr.grid.torque)
    keys = {d: np.full((nt, nf), None, dtype=object) for d in ("up", "down")}
    rms = {d: np.full((nt, nf), np.nan) for d in ("up", "down")}
    for p in mr.points:
        keys[p["direction"]][p["torque_index"], p["frequency_index"]] = map_point_key(p)
        rms[p["direction"]][p["torque_index"], p["frequency_index"]] = \
            np.nan if p.get("rms") is None else float(p["rms"])
    present = sorted({k for g in keys.values() for k in g.ravel() if k is not None}, key=sort_key)
    cats = present + [("missing", None)]
    grids = {d: np.vectorize(lambda k: cats.index(k if k is not None else ("missing", None)),
                             otypes=[float])(g) for d, g in keys.items()}
    cmap = ListedColormap([regime_colour(k) for k in present] + [MISSING])
    fig, axs, _ = _map_pair(fe, te, grids, f"Regime map of {mr.case_name}: mesh frequency × torque",
                            cmap=cmap, vmin=-0.5, vmax=len(cats) - 0.5)
    handles = regime_legend(present) + _marks(axs, mr, fe, te) + overlay_curves(axs, curves)
    if any(k is None for g in keys.values() for k in g.ravel()):
        handles.append(Patch(facecolor=MISSING, edgecolor="0.3", linewidth=0.5, label="not computed"))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 7), fontsize=9,
               frameon=False)
    regimes = figure_png(fig, f"{name}_regimes", "Stored regime verdict of every map point "
                         "(periodic by a converged stable shooting orbit, chaotic by λ₁ > 0 beyond "
                         "its error, ...; hatched: no decided regime, see the list below); up and "
                         "down frequency sweeps per torque, each point continuing from the "
                         "previous one.")
    regimes.legend = tuple(h.get_label() for h in handles)
    out = [regimes]
    allr = np.concatenate([r.ravel() for r in rms.values()])
    good = allr[np.isfinite(allr) & (allr > 0)]
    if good.size:
        fac, unit = si_scale(good, "m")
        fig, axs, m = _map_pair(fe, te, {d: np.ma.masked_invalid(r * fac) for d, r in rms.items()},
                                f"RMS map of {mr.case_name}", cmap="viridis",
                                norm=LogNorm(good.min() * fac, max(good.max(), 1.01 * good.min()) * fac))
        fig.colorbar(m, ax=axs, label=f"RMS of sun u = r·θ [{unit}]")
        out.append(figure_png(fig, f"{name}_rms", "RMS (mean removed) of the sun rotation "
                              "(arc length u = r·θ) over the map, logarithmic colour scale."))
    return out


def maps_section(maps, doc: dict, curves=()) -> Section | None:
    """The map section: figures, verdict counts, unresolved points, coexisting attractors."""
    from ..maps.boundaries import torque_dependence

    if not maps:
        return None
    sec = Section("Speed × torque map", "map")
    doc["maps"] = []
    for k, (mr, src, _) in enumerate(maps, start=1):
        v = mr.options.verdict
        sec.blocks.append(Para(
            f"Map {k} ({src}): {len(mr.grid.mesh_frequency_hz)} mesh frequencies × "
            f"{len(mr.grid.torque)} torques ({', '.join(f'{t:.6g}' for t in mr.grid.torque)} N m), "
            f"an up and a down sweep per torque; every point the regime verdict from the previous "
            f"point's final state: {v.transient_periods} transient periods, evidence up to "
            f"{v.max_periods} periods (shooting for periods up to {v.thresholds.k_max}, λ₁ with "
            f"its error, section statistics), {v.record_periods} recorded periods; {mr.status}."))
        try:
            sec.blocks += map_figures(mr, f"map_{k}", curves)
        except Exception as exc:  # noqa: BLE001 - a broken figure must not sink the report
            sec.blocks.append(Para(f"Map figure left out ({type(exc).__name__}: {exc}).", note=True))
        sec.blocks.append(counts_table(mr.points, "Map points per verdict"))
        sec.blocks += unresolved_blocks(mr.points, "map")
        coexisting = mr.coexisting_attractors()
        sec.blocks += coexisting_blocks(coexisting, "map")
        dep = torque_dependence(mr.points)
        sec.blocks.append(Para(f"Torque dependence: {dep.summary}."))
        for n in sorted({n for p in mr.points for n in (p.get("notes") or [])}):
            sec.blocks.append(Para(f"Map note: {n}", note=True))
        doc["maps"].append({**mr.to_dict(), "source": src, "torque_dependence": dep.to_dict()})
    return sec
