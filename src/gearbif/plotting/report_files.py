"""Figures of the report as files: the data each one draws, and writing PNG + NPZ pairs.

:func:`figure_data` reads back from a drawn matplotlib figure what it shows
(every line, scatter, pcolormesh and bar series per axes, with the axes'
labels, limits and which labels are cut off at the edge), so that the data
behind a figure is saved from the figure itself and cannot drift from it;
:func:`write_figures` writes each figure as ``NN_name.png`` with that data as
``NN_name.npz`` (``gearbif run``: ``figures/`` in the run folder).
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .._version import __version__


def _effective_label(ax, which: str) -> str:
    """The axis label of ``ax``, or of an axes sharing that axis (shared x: the bottom one)."""
    own = ax.get_xlabel() if which == "x" else ax.get_ylabel()
    if own:
        return own
    shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
    for other in shared.get_siblings(ax):
        lab = other.get_xlabel() if which == "x" else other.get_ylabel()
        if lab:
            return lab
    return ""


def _cut_off_texts(fig: Figure, ax) -> list[str]:
    """Which of the axes' title and axis labels reach beyond the figure's edge (as drawn)."""
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    out = []
    for name, text in (("title", ax.title), ("xlabel", ax.xaxis.label), ("ylabel", ax.yaxis.label)):
        if not text.get_text() or not text.get_visible():
            continue
        box = text.get_window_extent(renderer)
        if box.x0 < page.x0 - 1 or box.x1 > page.x1 + 1 or box.y0 < page.y0 - 1 \
                or box.y1 > page.y1 + 1:
            out.append(name)
    return out


def figure_data(fig: Figure) -> dict:
    """The data drawn in ``fig``, per axes, as arrays (the NPZ beside a figure's PNG).

    For axes ``i``: ``ax{i}_line{j}_x`` / ``_y`` (lines and markers),
    ``ax{i}_points{j}`` (scatter offsets, (n, 2)), ``ax{i}_mesh{j}_x`` / ``_y``
    / ``_c`` (pcolormesh cell centres and values), ``ax{i}_bars_x`` / ``_y``
    (bar centres and heights); ``axes`` is a JSON text listing every axes with
    its title, labels (an unlabelled axis shared with a labelled one takes that
    label), limits, whether it is a colour bar, which of title and axis labels
    are cut off at the figure's edge (``cut_off``), and its series with their
    labels and whether they are in data coordinates (reference lines such as
    ``axvline`` are not, in y).
    """
    from matplotlib.collections import QuadMesh
    from matplotlib.patches import Rectangle

    arrays, meta = {}, []
    for i, ax in enumerate(fig.axes):
        info = {"index": i, "title": ax.get_title() or ax.get_title("left"),
                "xlabel": _effective_label(ax, "x"), "ylabel": _effective_label(ax, "y"),
                "xlim": [float(v) for v in ax.get_xlim()], "ylim": [float(v) for v in ax.get_ylim()],
                "colorbar": hasattr(ax, "_colorbar"), "series": [],
                "cut_off": _cut_off_texts(fig, ax)}
        for j, line in enumerate(ax.get_lines()):
            key = f"ax{i}_line{j}"
            arrays[key + "_x"] = np.asarray(line.get_xdata(), dtype=float)
            arrays[key + "_y"] = np.asarray(line.get_ydata(), dtype=float)
            info["series"].append({"key": key, "kind": "line", "label": str(line.get_label()),
                                   "data_coordinates": bool(line.get_transform() == ax.transData)})
        for j, c in enumerate(ax.collections):
            if isinstance(c, QuadMesh):
                xy = np.asarray(c.get_coordinates(), dtype=float)
                centre = 0.25 * (xy[:-1, :-1] + xy[1:, :-1] + xy[:-1, 1:] + xy[1:, 1:])
                key = f"ax{i}_mesh{j}"
                arrays[key + "_x"], arrays[key + "_y"] = centre[..., 0], centre[..., 1]
                arrays[key + "_c"] = np.ma.filled(np.ma.asarray(c.get_array(), dtype=float),
                                                  np.nan).reshape(centre.shape[:2])
                info["series"].append({"key": key, "kind": "mesh", "data_coordinates": True})
            else:
                off = np.asarray(c.get_offsets(), dtype=float).reshape(-1, 2)
                if off.size:
                    key = f"ax{i}_points{j}"
                    arrays[key] = off
                    info["series"].append({"key": key, "kind": "points", "label": str(c.get_label()),
                                           "data_coordinates": bool(c.get_offset_transform() == ax.transData)})
        bars = [p for p in ax.patches if isinstance(p, Rectangle)]
        if bars:
            arrays[f"ax{i}_bars_x"] = np.array([p.get_x() + 0.5 * p.get_width() for p in bars])
            arrays[f"ax{i}_bars_y"] = np.array([p.get_y() + p.get_height() for p in bars])
            info["series"].append({"key": f"ax{i}_bars", "kind": "bars", "data_coordinates": True})
        meta.append(info)
    arrays["axes"] = np.array(json.dumps(meta))
    return arrays


def figure_stem(k: int, fig) -> str:
    """File stem of the k-th figure (1-based): ``03_sweep_1``."""
    return f"{k:02d}_{re.sub(r'[^A-Za-z0-9_.-]', '_', fig.name)}"


def write_figures(figures, folder) -> list[Path]:
    """Every figure as PNG and the data drawn as NPZ in ``folder``; the paths written."""
    from ..io import atomic_write

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for k, fig in enumerate(figures, start=1):
        stem = figure_stem(k, fig)
        atomic_write(folder / f"{stem}.png", fig.png)
        buf = io.BytesIO()
        np.savez_compressed(buf, **fig.data, caption=np.array(fig.caption),
                            gearbif_version=np.array(__version__))
        atomic_write(folder / f"{stem}.npz", buf.getvalue())
        written += [folder / f"{stem}.png", folder / f"{stem}.npz"]
    for old in folder.iterdir():    # figures of an earlier report there would mislead
        if re.fullmatch(r"\d{2,}_.*\.(png|npz)", old.name) and old not in written:
            old.unlink()
    return written
