"""Building blocks of the analysis report: document model, figures and section builders.

A report is a list of :class:`Section` objects, each a list of blocks
(:class:`Para`, :class:`Table`, :class:`Fig`, :class:`Details`) holding *plain
text*; :mod:`gearbif.plotting.report` renders them as HTML or Markdown and does
all the escaping, so nothing here writes markup. Regimes (stored verdicts,
never classified here) are shown by :mod:`gearbif.plotting.report_regimes`,
the sweeps by :mod:`gearbif.plotting.report_sweeps` and the map by
:mod:`gearbif.plotting.report_maps`.
"""

from __future__ import annotations

import io
import itertools
import math
import re
from dataclasses import dataclass, field

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .report_files import figure_data
from .simulation import _style, coordinate_label, si_scale

PNG_DPI = 90
SPECIAL_MARKERS = {"fold": ("s", "black"), "period_doubling": ("D", "#6a3d9a"),
                   "neimark_sacker": ("^", "#33a02c"), "branch_point": ("X", "#e31a1c"),
                   "grazing": ("o", "#ff7f00")}


# --------------------------------------------------------------------------- document model
@dataclass
class Para:
    """Plain text; ``note`` marks a remark about a missing or failed piece."""
    text: str
    note: bool = False


@dataclass
class Table:
    """Cells are strings, or (text, colour) pairs shown with a colour swatch."""
    header: list
    rows: list
    caption: str = ""


@dataclass
class Fig:
    """A PNG figure (``name``: file stem; ``legend``: its legend's labels).

    ``data``: the data drawn, as arrays (:func:`figure_data`), written beside
    the PNG as NPZ when the report saves its figures as files.
    """
    name: str
    png: bytes
    caption: str
    width: int = 0
    height: int = 0
    legend: tuple = ()
    data: dict = field(default_factory=dict)


@dataclass
class Details:
    """Collapsible preformatted text (case TOML, classifier rules)."""
    summary: str
    text: str


@dataclass
class Section:
    title: str
    anchor: str
    blocks: list = field(default_factory=list)


# --------------------------------------------------------------------------- small helpers
def fmt(x, digits: int = 4) -> str:
    """A number for a table ("—" for None/NaN)."""
    if x is None:
        return "—"
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "—" if not math.isfinite(v) else f"{v:.{digits}g}"


def fmt_si(x, unit: str, digits: int = 4) -> str:
    """A number with an SI prefix ("12.3 µm")."""
    if x is None or not np.isfinite(x):
        return "—"
    f, u = si_scale([x], unit)
    return f"{x * f:.{digits}g} {u}"


def _lay_out_once(fig: Figure, dpi: int) -> None:
    """Replace a figure's constrained layout by one tight layout computed now, where it can.

    matplotlib's constrained layout runs during ``savefig`` as a full draw
    without output plus two passes over every axes' extent before the real
    draw. One tight layout (one pass over the extents, at the output's dpi) then
    no layout engine gives the same arrangement for a grid of axes with a
    suptitle. A figure legend below the axes (``loc="outside lower center"``)
    gets its height reserved at the bottom, through a ``rect``: matplotlib then
    passes over the extents a second time, fitting the axes into the rect the
    first pass found. Without one, no ``rect`` is passed: the second pass would
    leave every figure of the report where the first put it (pixel for pixel),
    at a tenth of the report's drawing time.
    Figures with other figure legends or with a colour bar keep the
    constrained layout (the tight one does not place them).
    """
    from matplotlib.layout_engine import ConstrainedLayoutEngine, TightLayoutEngine

    legends = fig.legends
    if not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine) or len(legends) > 1 \
            or any(getattr(lg, "_outside_loc", None) != "lower" for lg in legends) \
            or any(hasattr(ax, "_colorbar") for ax in fig.axes):
        return
    fig.set_layout_engine(None)
    saved = fig.dpi
    fig.dpi = dpi                       # the extents as the PNG will have them
    try:
        bottom = 0.0
        if legends:
            box = legends[0].get_window_extent(fig.canvas.get_renderer())
            bottom = min(0.3, box.height / fig.bbox.height + 0.01)
        # a rect makes matplotlib pass over every extent twice (the second fits the
        # axes into the rect the first found); the whole figure needs one pass
        TightLayoutEngine(rect=(0.0, bottom, 1.0, 1.0) if bottom > 0.0 else None).execute(fig)
    finally:
        fig.dpi = saved


def figure_png(fig: Figure, name: str, caption: str, dpi: int = PNG_DPI) -> Fig:
    """Render a matplotlib figure to a :class:`Fig` (PNG bytes, pixel size, data drawn)."""
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    _lay_out_once(fig, dpi)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    data = buf.getvalue()
    width = int.from_bytes(data[16:20], "big")
    height = int.from_bytes(data[20:24], "big")
    return Fig(name, data, caption, width, height, data=figure_data(fig))


def _figure(figsize):
    fig = Figure(figsize=figsize, dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def mesh_names(meshes) -> str:
    """Mesh names grouped by kind: "sun-planet1–3", "ring-planet1, ring-planet3"."""
    kinds = {}
    for mesh in meshes:
        m = re.fullmatch(r"(.*?)(\d+)", mesh)
        kinds.setdefault(m.group(1) if m else mesh, []).append(int(m.group(2)) if m else None)
    parts = []
    for base, nums in sorted(kinds.items()):
        nums = sorted(n for n in nums if n is not None)
        if not nums:
            parts.append(base)
        elif len(nums) > 2 and nums == list(range(nums[0], nums[-1] + 1)):
            parts.append(f"{base}{nums[0]}–{nums[-1]}")
        else:
            parts += [f"{base}{n}" for n in nums]
    return ", ".join(parts)


# --------------------------------------------------------------------------- case and modes
def case_tables(case) -> list:
    """Tables of the case parameters (bodies, meshes, general)."""
    bodies = [("sun", case.sun), ("ring", case.ring), (f"planet (× {case.planets})", case.planet),
              ("carrier", case.carrier)]
    rows = [[name, fmt(b.mass), fmt(b.inertia_over_r2), fmt(b.radius), fmt(b.bearing_stiffness),
             fmt(b.torsional_stiffness), fmt(b.bearing_damping), fmt(b.torsional_damping)]
            for name, b in bodies]
    t_bodies = Table(["body", "mass [kg]", "I/r² [kg]", "radius [m]", "bearing k [N/m]",
                      "torsional k [N m/rad]", "bearing c [N s/m]", "torsional c [N m s/rad]"],
                     rows, "Bodies (radius: base radius; carrier: centre distance)")
    mrows = []
    for name, m in (("sun-planet", case.sun_planet), ("ring-planet", case.ring_planet)):
        phase = "in phase" if m.phase is None else ", ".join(fmt(p, 3) for p in m.phase)
        mrows.append([name, fmt(m.pressure_angle_deg), fmt(m.mean_stiffness), str(m.harmonics),
                      fmt(m.half_backlash), phase, fmt(m.damping),
                      "yes" if m.has_transmission_error else "no",
                      "yes" if m.stiffness_table is not None else "no"])
    t_mesh = Table(["mesh", "pressure angle [deg]", "mean k [N/m]", "harmonics",
                    "half backlash [m]", "phase γ", "damping [N s/m]", "transmission error",
                    "load-dependent"], mrows, "Meshes")
    d = case.damping
    damping = {"modal": "modal, ratios " + ", ".join(fmt(r, 3) for r in d.modal_ratios),
               "rayleigh": f"Rayleigh, α = {fmt(d.rayleigh_alpha)} 1/s, β = {fmt(d.rayleigh_beta)} s",
               }.get(d.kind, d.kind)
    teeth = "/".join(fmt(z) for z in (case.sun_teeth, case.planet_teeth, case.ring_teeth))
    general = [["case", case.name], ["planets", str(case.planets)],
               ["planet angles [deg]", ", ".join(fmt(a) for a in case.angles_deg())],
               ["teeth sun/planet/ring", teeth], ["sun torque [N m]", fmt(case.sun_torque)],
               ["damping", f"{damping}; mesh damping {d.mesh_damping}"],
               ["locked coordinates", ", ".join(case.locked) or "none"],
               ["degrees of freedom", f"{3 * case.planets + 9} ({3 * case.planets + 9 - len(case.locked)} free)"]]
    return [Table(["parameter", "value"], general, "General"), t_bodies, t_mesh]


def modes_table(modal) -> Table:
    rows = []
    for g in modal.groups:
        first = g.indices[0] + 1
        label = str(first) if g.multiplicity == 1 else f"{first}–{g.indices[-1] + 1}"
        rows.append([label, f"{g.frequency_hz:.2f}", str(g.multiplicity), g.kind])
    return Table(["mode", "frequency [Hz]", "multiplicity", "kind"], rows,
                 "Natural frequencies of the linearised model (mean mesh stiffness, all teeth in contact)")


def modes_figure(modal, case) -> Fig:
    from .modes import plot_mode_shapes

    count = min(6, modal.shapes_full.shape[1])
    fig = plot_mode_shapes(modal, case, count=count)
    return figure_png(fig, "mode_shapes", f"The {count} lowest mode shapes (paper Fig. 6 style), "
                      "normalised to unit maximum; DOF numbers as in the paper's Table 7.")


# --------------------------------------------------------------------------- branches
def _runs(flags):
    """(start, stop, value) of the runs of equal values."""
    out, i = [], 0
    for value, grp in itertools.groupby(flags):
        n = len(list(grp))
        out.append((i, i + n, bool(value)))
        i += n
    return out


SPECIAL_SHORT = {"fold": "fold", "period_doubling": "PD", "neimark_sacker": "NS",
                 "branch_point": "BP", "grazing": "grazing"}


def _label_special_points(ax, points, param) -> None:
    """Text labels of special points that do not print over each other.

    Points are sorted along x; neighbours of one kind closer than 6 % of the
    x-range share one label ("NS 5099.66, 5100.53 Hz"), and a label whose
    point is that close to the previous label's is moved one line further
    down (up to four levels).
    """
    if not points:
        return
    points = sorted(points, key=lambda t: t[0])
    lo, hi = ax.get_xlim()
    near = 0.06 * max(np.ptp([p[0] for p in points]), hi - lo, 1e-12)
    groups: list[list] = []
    for pt in points:
        g = groups[-1] if groups else None
        if g and g[0][2].kind == pt[2].kind and pt[0] - g[-1][0] < near \
                and sorted(filter(None, g[0][3])) == sorted(filter(None, pt[3])):
            g.append(pt)
        else:
            groups.append([pt])
    unit = "Hz" if param == "mesh_frequency" else "N m"
    level, last = 0, None
    for g in groups:
        px, py, sp, meshes = g[0]
        level = (level + 1) % 4 if last is not None and px - last < near else 0
        last = g[-1][0]
        named = mesh_names([m for m in meshes if m])
        text = (SPECIAL_SHORT.get(sp.kind, sp.kind) + (f" {named}" if named else "") + " "
                + ", ".join(f"{p[0]:.6g}" for p in g) + f" {unit}")
        ax.annotate(text, (px, py), xytext=(8, -10 - 11 * level), textcoords="offset points",
                    fontsize=7.5, color="0.15", ha="left", va="top",
                    arrowprops=dict(arrowstyle="-", color="0.5", lw=0.6, relpos=(0.0, 1.0)))


def _fit_y_to_visible(ax, pad: float = 0.1) -> None:
    """y limits from the data-coordinate lines inside the current x limits (10 % margins)."""
    x0, x1 = sorted(ax.get_xlim())
    ys = []
    for line in ax.get_lines():
        if line.get_transform() != ax.transData:
            continue
        x = np.asarray(line.get_xdata(), float)
        y = np.asarray(line.get_ydata(), float)
        ys.append(y[(x >= x0) & (x <= x1) & np.isfinite(y)])
    y = np.concatenate(ys) if ys else np.empty(0)
    if y.size:
        lo, hi = float(y.min()), float(y.max())
        d = max(hi - lo, 1e-3 * max(abs(hi), 1e-30))
        ax.set_ylim(max(lo - pad * d, 0.0) if lo >= 0 else lo - pad * d, hi + pad * d)


def branch_figure(branches, sweeps, name: str, title: str) -> Fig:
    """Continuation branches (RMS of sun.u; stable solid, unstable dashed) with special points."""
    fig = _figure((10.0, 5.6))
    ax = fig.add_subplot()
    allr = np.concatenate([np.asarray(b.rms, float) for b in branches] + [np.zeros(1)])
    for s in sweeps:
        allr = np.concatenate([allr] + [br.rms for br in s.branches])
    fy, uy = si_scale(allr[np.isfinite(allr)], "m")
    param = branches[0].parameter
    for s in sweeps:
        sweep_param = "mesh_frequency" if s.parameter == "mesh_frequency_hz" else "torque"
        if sweep_param != param or s.coordinate != "sun.u":
            continue
        for br in s.branches:
            x = br.parameter_values(s.parameter)
            o = np.argsort(x)
            ax.plot(x[o], br.rms[o] * fy, ls=":" if br.direction == "down" else "-", lw=0.9,
                    color="0.65", marker="." if br.direction == "up" else "o", ms=3, mfc="none",
                    label=f"sweep {br.direction}")
    seen, labels = set(), {}
    for k, b in enumerate(branches):
        x, r, st = np.asarray(b.parameter_values, float), np.asarray(b.rms, float), np.asarray(b.stable)
        colour = f"C{k % 10}"
        for i, j, stable in _runs(st):
            lab = f"period-{b.period_k} branch {k + 1}, {'stable' if stable else 'unstable'}"
            jj = min(j + 1, len(x))
            ax.plot(x[i:jj], r[i:jj] * fy, ls="-" if stable else (0, (4, 2)), lw=2.0,
                    color=colour, alpha=1.0 if stable else 0.9,
                    label=lab if lab not in seen else None, zorder=3 if stable else 4)
            seen.add(lab)
        for sp in b.special_points:
            mk, c = SPECIAL_MARKERS.get(sp.kind, ("*", "k"))
            px = sp.mesh_frequency_hz if param == "mesh_frequency" else sp.torque
            lab = sp.kind.replace("_", "-")
            ax.plot([px], [sp.rms * fy], mk, color=c, mfc="none" if sp.kind == "grazing" else c,
                    ms=7, mew=1.2, label=lab if lab not in seen else None, zorder=5)
            seen.add(lab)
            # one label per place (the planets graze together, by symmetry)
            labels.setdefault((sp.kind, round(px, 2)), (px, sp.rms * fy, sp, []))[3].append(sp.mesh)
    _label_special_points(ax, list(labels.values()), param)
    xs = np.concatenate([np.asarray(b.parameter_values, float) for b in branches])
    xs = xs[np.isfinite(xs)]
    if xs.size:     # the branch fills the axes; the sweeps beyond it are context only
        pad = 0.12 * max(np.ptp(xs), 1e-3 * max(abs(xs.max()), 1.0))
        ax.set_xlim(xs.min() - pad, xs.max() + pad)
        _fit_y_to_visible(ax)
    ax.set_xlabel("mesh frequency f_m [Hz]" if param == "mesh_frequency" else "sun torque T [N m]")
    ax.set_ylabel(f"RMS of {coordinate_label('sun.u')} [{uy}]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    _style(ax)
    return figure_png(fig, name, "Continuation of periodic orbits (pseudo-arclength, shooting "
                      "with Floquet multipliers): stable solid, unstable dashed; special points "
                      "marked; brute-force sweeps in grey for comparison.")


# --------------------------------------------------------------------------- examples
def example_figure(sim, name: str, label: str) -> Fig:
    from .simulation import plot_simulation_overview

    fig = plot_simulation_overview(sim)
    return figure_png(fig, name, f"{label}: time history, phase portrait, amplitude spectrum and "
                      "stroboscopic Poincaré section of the sun rotation u = r·θ at "
                      f"f_m = {sim.mesh_frequency_hz:.6g} Hz, T = {sim.torque:.6g} N m.")


SYMMETRIC_NOISE = 1e-6
"""Bearing force RMS / F_nom below which a response is symmetric (the verdict's threshold)."""


def imbalance_figure(imb, sim, name: str, label: str) -> Fig | Para:
    """Bearing force orbits F_x-F_y / F_nom of the central bodies with an imbalance above noise.

    A body whose bearing force RMS is below :data:`SYMMETRIC_NOISE` F_nom is not
    drawn (its orbit would be solver noise); when no body has one, the result
    is a sentence "symmetric (imbalance at solver noise)" with the values.
    """
    bodies = [b for b in ("sun", "ring", "carrier") if b in imb.bearings]
    if not imb.nominal_mesh_force > 0:
        return Para(f"{label}: no bearing force orbits (no nominal mesh force at torque "
                    f"{sim.torque:.6g} N m to compare them with).")
    noise = [b for b in bodies if imb.bearings[b].rms_relative < SYMMETRIC_NOISE]
    drawn = [b for b in bodies if b not in noise]
    at_noise = ", ".join(f"{b} {imb.bearings[b].rms_relative:.1g}" for b in noise)
    where = f"f_m = {sim.mesh_frequency_hz:.6g} Hz, T = {sim.torque:.6g} N m"
    if not drawn:
        return Para(f"{label}: bearing forces at {where} are symmetric (imbalance at solver "
                    f"noise: RMS {at_noise} F_nom, F_nom = {imb.nominal_mesh_force:.4g} N the "
                    "nominal mesh force); no orbit is drawn.")
    fig = _figure((4.2 * len(drawn), 5.0))   # square panels with titles and labels
    s = sim.samples_per_period
    for k, body in enumerate(drawn):
        bf = imb.bearings[body]
        ax = fig.add_subplot(1, len(drawn), k + 1)
        fx, fy = bf.force[:, 0] / bf.nominal, bf.force[:, 1] / bf.nominal
        lim = 1.1 * float(np.max(np.abs(np.concatenate([fx, fy]))))
        ax.plot(fx, fy, lw=0.7, color="C0")
        ax.plot(fx[::s], fy[::s], "o", ms=2.5, color="C3")
        ax.plot([0], [0], "+", color="k", ms=10)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_box_aspect(1)        # square, equal scales; leaves room for the labels
        ax.set_xlabel(r"$F_x\,/\,F_{nom}$")
        ax.set_ylabel(r"$F_y\,/\,F_{nom}$")
        ax.set_title(f"{body} bearing: RMS {bf.rms_relative:.3g} F_nom", fontsize=10)
        _style(ax)
    fig.suptitle(f"Bearing force orbits at {where} (cyclic-symmetry index "
                 f"{imb.symmetry_index:.3g})", fontsize=11)
    return figure_png(fig, name, f"{label}: bearing force orbits F_x–F_y of the central bodies "
                      "relative to the nominal mesh force F_nom = "
                      f"{imb.nominal_mesh_force:.4g} N (red: once per mesh period; + the bearing "
                      "centre). A cyclically symmetric response is balanced; symmetry breaking "
                      "shows as a dynamic imbalance."
                      + (f" Symmetric (imbalance at solver noise, RMS in F_nom): {at_noise}."
                         if noise else ""))


# --------------------------------------------------------------------------- result sections
def branches_section(branches, sweeps, doc: dict, special: list) -> Section | None:
    if not branches:
        return None
    sec = Section("Continuation and bifurcations", "continuation")
    doc["branches"], rows, groups = [], [], {}
    for k, (b, src) in enumerate(branches, start=1):
        x = np.asarray(b.parameter_values, float)
        rows.append([str(k), src, b.parameter.replace("_", " "), str(b.period_k), str(x.size),
                     f"{np.nanmin(x):.6g} … {np.nanmax(x):.6g}" if x.size else "—",
                     str(int(np.sum(b.stable))), str(len(b.special_points)), b.status, b.stop_reason])
        doc["branches"].append({**b.to_dict(), "source": src})
        groups.setdefault(b.parameter, []).append(b)
        for sp in b.special_points:
            detail = [sp.side.replace("_", " ")] if sp.side else []
            if sp.multiplier is not None:
                mu = complex(sp.multiplier)
                detail.append(f"μ = {mu.real:.4f} {'+-'[mu.imag < 0]} {abs(mu.imag):.4f}i "
                              f"(|μ| = {abs(mu):.4f}, arg μ = "
                              f"{math.degrees(math.atan2(mu.imag, mu.real)):.1f}°)")
            if sp.unstable_before is not None and sp.unstable_after is not None:
                # a crossing changes the number of multipliers outside the unit circle
                before, after = sp.unstable_before, sp.unstable_after
                change = ("loss of stability" if before == 0 else "stability regained"
                          if after == 0 else "the orbit stays unstable")
                detail.append(f"multipliers outside the unit circle {before} → {after} ({change})")
            detail.append(f"RMS {fmt_si(sp.rms, 'm')}")
            special.append({"source": f"branch {k}", "kind": sp.kind, "torque": sp.torque,
                            "mesh_frequency_hz": sp.mesh_frequency_hz, "mesh": sp.mesh,
                            "detail": "; ".join(detail)})
    sec.blocks.append(Table(["branch", "source", "parameter", "period", "points", "range",
                             "stable points", "special points", "status", "stop reason"], rows,
                            "Continued branches"))
    for param, bs in groups.items():
        try:
            sec.blocks.append(branch_figure(bs, [s for s, _ in sweeps], f"branches_{param}",
                                            f"{bs[0].case_name}: continuation in {param.replace('_', ' ')}"))
        except Exception as exc:  # noqa: BLE001
            sec.blocks.append(Para(f"Branch figure left out ({type(exc).__name__}: {exc}).", note=True))
    return sec


def special_section(special: list) -> Section | None:
    if not special:
        return None
    rows = [[p["kind"].replace("_", " "), fmt(p["mesh_frequency_hz"], 6), fmt(p["torque"], 6),
             p["mesh"] or "—", p["source"], p["detail"]] for p in special]
    return Section("Special points", "special", [Table(
        ["kind", "mesh frequency [Hz]", "torque [N m]", "mesh", "source", "detail"], rows,
        "Bifurcations and grazing located on the continuation branches; jumps of the sweeps")])
