"""Mode-shape plots in the style of the paper's Fig. 6 (Masoumi et al. 2015).

Each eigenvector is shown over all 3N+9 coordinates of Table 7 (DOF numbers
1..3N+9: sun, ring, planet 1..N, carrier; each x, y, rotation), locked
coordinates at 0, normalised to unit maximum absolute value with the largest
entry positive. Rotations are the arc lengths u = r theta used by the model, so
all entries are displacements in the same unit.

Matplotlib is used through the Agg canvas only (no pyplot, no global backend
change), so this works headless and inside other programs.
"""

from __future__ import annotations

import math
import numbers
import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from gearbif.model.case import Case, CaseError

AXIS_COLOURS = {"x": "#1f77b4", "y": "#ff7f0e", "theta": "#2ca02c"}
AXIS_LABELS = {"x": "x", "y": "y", "theta": "rotation (r·θ)"}


def normalised_shapes(modal_result, case: Case) -> np.ndarray:
    """Full shapes (3N+9, n) scaled to unit max-abs, largest entry positive.

    Parameters
    ----------
    modal_result : ModalResult
        From :func:`gearbif.model.modal.modal_analysis`; its ``shapes_full``
        hold zeros at locked coordinates.
    case : Case
        The case the modes belong to.
    """
    shapes = np.asarray(modal_result.shapes_full, dtype=float)
    n_full = 3 * case.planets + 9
    if shapes.ndim != 2 or shapes.shape[0] != n_full:
        raise CaseError(f"modal_result: shapes have {shapes.shape[0]} coordinates, the case "
                        f"'{case.name}' has {n_full} (3N+9)")
    out = shapes.copy()
    for j in range(out.shape[1]):
        k = int(np.argmax(np.abs(out[:, j])))
        if out[k, j] != 0.0:
            out[:, j] /= out[k, j]
    return out


def _group_kind(modal_result, index: int) -> str:
    for g in getattr(modal_result, "groups", ()):
        if index in g.indices:
            return g.kind
    return ""


def _body_spans(planets: int) -> list[tuple[str, int]]:
    """(short label, first DOF number) per body in Table 7 order."""
    labels = ["sun", "ring"] + [f"P{n + 1}" for n in range(planets)] + ["carrier"]
    return [(label, 3 * i + 1) for i, label in enumerate(labels)]


def plot_mode_shapes(modal_result, case: Case, count: int = 6, path=None) -> Figure:
    """Bar plots of the first ``count`` mode shapes (paper Fig. 6 style).

    Parameters
    ----------
    modal_result : ModalResult
        Modes of ``case`` (frequencies ascending).
    case : Case
        The case (planet count, locked coordinates, names).
    count : int
        Number of modes, from the lowest (capped at the number of modes).
    path : str or os.PathLike, optional
        If given, the figure is written there (format from the suffix, e.g. PNG).

    Returns
    -------
    matplotlib.figure.Figure
        One panel per mode: normalised amplitude per DOF number 1..3N+9, title
        with the mode number, frequency [Hz] and class.
    """
    if not isinstance(count, numbers.Integral) or isinstance(count, bool) or count < 1:
        raise CaseError(f"count: must be a positive integer, got {count!r}")
    shapes = normalised_shapes(modal_result, case)
    freqs = np.asarray(modal_result.frequencies_hz, dtype=float)
    count = min(int(count), shapes.shape[1])
    n_full = shapes.shape[0]
    names = case.dof_names()
    axes_of = [name.split(".")[1] for name in names]
    locked = set(case.locked)
    dof = np.arange(1, n_full + 1)

    ncols = 1 if count <= 3 else 2
    nrows = math.ceil(count / ncols)
    width = max(7.0, 0.32 * n_full + 2.0) if ncols == 1 else max(12.0, 0.55 * n_full + 3.0)
    fig = Figure(figsize=(width, 2.5 * nrows + 0.9), layout="constrained")
    FigureCanvasAgg(fig)
    colours = [AXIS_COLOURS[a] for a in axes_of]
    for k in range(count):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        ax.bar(dof, shapes[:, k], color=colours, width=0.75, edgecolor="black", linewidth=0.4)
        lk = [i for i, name in enumerate(names) if name in locked]
        if lk:
            ax.plot(dof[lk], np.zeros(len(lk)), "x", color="0.45", markersize=5)
        ax.axhline(0.0, color="black", linewidth=0.6)
        for label, first in _body_spans(case.planets):
            if first > 1:
                ax.axvline(first - 0.5, color="0.75", linewidth=0.6, zorder=0)
            ax.text(first + 1.0, 1.12, label, ha="center", va="bottom", fontsize=7, color="0.3")
        ax.set_xlim(0.4, n_full + 0.6)
        ax.set_ylim(-1.15, 1.3)
        ax.set_yticks([-1.0, -0.5, 0.0, 0.5, 1.0])
        ax.set_xticks(dof)
        ax.tick_params(axis="x", labelsize=7 if n_full <= 30 else 5)
        ax.tick_params(axis="y", labelsize=8)
        kind = _group_kind(modal_result, k)
        title = f"Mode {k + 1}   Freq. = {freqs[k]:.0f} Hz" + (f"   ({kind})" if kind else "")
        ax.set_title(title, fontsize=10)
        ax.set_ylabel("amplitude", fontsize=8)
        ax.set_xlabel("DOF (paper Table 7)", fontsize=8)
    handles = [Patch(facecolor=c, edgecolor="black", linewidth=0.4, label=AXIS_LABELS[a])
               for a, c in AXIS_COLOURS.items()]
    if locked:
        handles.append(Line2D([], [], linestyle="none", marker="x", color="0.45", label="locked"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8,
               frameon=False)
    fig.suptitle(f"Mode shapes of '{case.name}' (normalised to unit maximum)", fontsize=11)
    if path is not None:
        fig.savefig(os.fspath(path), dpi=110)
    return fig
