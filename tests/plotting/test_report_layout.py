"""The report's figures laid out once (a tight layout in place of the constrained one).

:func:`gearbif.plotting.report_sections.figure_png` replaces the constrained
layout of a plain grid of axes by one tight layout computed before the PNG is
drawn (the constrained one costs a whole extra draw). What must hold of the
drawn figure: nothing reaches beyond its edge, the suptitle overlaps no
axes, no two axes overlap, a figure legend below the axes has its room; and
figures the tight layout cannot place (other figure legends, a colour bar)
keep the constrained layout.
"""

from __future__ import annotations

import json

import numpy as np
from matplotlib.figure import Figure

from gearbif.plotting.report_sections import PNG_DPI, figure_png


def _grid(suptitle=True):
    fig = Figure(figsize=(12.0, 8.5), dpi=110, layout="constrained")
    axs = fig.subplots(2, 2)
    x = np.linspace(0.0, 1.0, 200)
    for k, ax in enumerate(axs.flat):
        ax.plot(x * 10.0 ** (k - 2), np.sin(7 * x) * 10.0 ** (3 - k), label="series")
        ax.set_title(f"panel {k}: a title of some length")
        ax.set_xlabel("time from start of shown record [ms]")
        ax.set_ylabel("amplitude of sun u = r·θ [µm]")
        ax.legend()
    axs[1, 0].set_yscale("log")
    axs[1, 0].secondary_xaxis("top", functions=(lambda h: h / 2.0, lambda o: o * 2.0)) \
        .set_xlabel("mesh order (multiples of f_m)")
    if suptitle:
        fig.suptitle("masoumi2015-translational: f_m = 5000 Hz, T = 1130 N m, RMS 21.04 µm")
    return fig


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_a_grid_with_a_suptitle_is_laid_out_once_and_nothing_collides():
    fig = _grid()
    out = figure_png(fig, "grid", "caption")
    assert fig.get_layout_engine() is None             # laid out once, not at every draw
    meta = json.loads(str(out.data["axes"]))
    assert all(not m["cut_off"] for m in meta)
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    sup = fig._suptitle.get_window_extent(renderer)
    main = [ax for ax in fig.axes if ax.get_subplotspec() is not None]
    boxes = [ax.get_tightbbox(renderer) for ax in main]
    assert len(boxes) == 4
    for box in boxes:
        assert box.x0 >= page.x0 - 1 and box.x1 <= page.x1 + 1
        assert box.y0 >= page.y0 - 1 and box.y1 <= page.y1 + 1
        assert not _overlap(sup, box)
    for i in range(4):
        for j in range(i + 1, 4):
            assert not _overlap(boxes[i], boxes[j]), (i, j)


def test_a_legend_below_the_axes_gets_its_room():
    """``fig.legend(loc="outside lower center")`` (mode shapes, regime maps, sweeps): the
    legend lies inside the figure, below every axes, overlapping none."""
    fig = _grid()
    legend = fig.legend(handles=fig.axes[0].get_lines(), labels=["a long legend entry"],
                        loc="outside lower center", ncol=3)
    figure_png(fig, "legend below", "caption")
    assert fig.get_layout_engine() is None
    renderer = fig.canvas.get_renderer()
    box = legend.get_window_extent(renderer)
    assert box.y0 >= fig.bbox.y0 - 1 and box.x0 >= fig.bbox.x0 - 1 and box.x1 <= fig.bbox.x1 + 1
    for ax in fig.axes:
        tight = ax.get_tightbbox(renderer)
        assert not _overlap(box, tight)
        assert tight.y0 >= box.y1 - 1


def test_other_figure_legends_and_colour_bars_keep_the_constrained_layout():
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    fig = _grid(suptitle=False)
    fig.legend(handles=fig.axes[0].get_lines(), loc="outside right upper")
    figure_png(fig, "legend", "caption")
    assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)

    fig = Figure(figsize=(6.0, 4.0), dpi=110, layout="constrained")
    ax = fig.subplots()
    mesh = ax.pcolormesh(np.arange(12.0).reshape(3, 4))
    fig.colorbar(mesh, ax=ax, label="RMS")
    figure_png(fig, "colour bar", "caption")
    assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)


def test_a_figure_without_a_legend_below_is_laid_out_in_one_pass(monkeypatch):
    """matplotlib's tight layout with a ``rect`` passes over every extent twice; the whole
    figure needs one, and that one pass is already where a second would leave the axes."""
    import matplotlib._tight_layout as tl
    from matplotlib.layout_engine import TightLayoutEngine

    passes = []
    adjust = tl._auto_adjust_subplotpars
    monkeypatch.setattr(tl, "_auto_adjust_subplotpars",
                        lambda *a, **k: passes.append(k.get("rect")) or adjust(*a, **k))
    fig = _grid()
    figure_png(fig, "grid", "caption")
    assert passes == [None]
    once = fig.subplotpars
    params = [once.left, once.right, once.bottom, once.top, once.wspace, once.hspace]
    saved = fig.dpi
    fig.dpi = PNG_DPI                      # as figure_png lays it out
    TightLayoutEngine().execute(fig)       # the two-pass layout
    fig.dpi = saved
    again = fig.subplotpars
    assert np.allclose(params, [again.left, again.right, again.bottom, again.top,
                                again.wspace, again.hspace], rtol=0.0, atol=1e-9)  # 1e-12 seen
