"""Two-parameter curves of every kind are drawn on the map panels with their own style."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gearbif.plotting.report_maps import (CURVE_STYLES, overlay_curves,  # noqa: E402
                                          register_curve_style)


def _curve(kind, f0):
    return SimpleNamespace(kind=kind, mesh=None, side=None,
                           mesh_frequency_hz=np.array([f0, f0 + 1.0, f0 + 3.0]),
                           torque=np.array([1000.0, 1100.0, 1200.0]))


def test_pd_and_ns_curves_are_drawn_with_their_styles():
    fig, axs = plt.subplots(1, 2)
    kinds = ["fold", "grazing", "period_doubling", "neimark_sacker"]
    handles = overlay_curves(axs, [_curve(k, 1500.0 + 10 * i) for i, k in enumerate(kinds)])
    labels = [h.get_label() for h in handles]
    assert labels == ["fold curve", "grazing curve", "period-doubling curve",
                      "Neimark–Sacker curve"]
    for ax in axs:
        lines = ax.get_lines()
        assert len(lines) == 4
        for line, kind, i in zip(lines, kinds, range(4)):
            ls, colour = CURVE_STYLES[kind]
            assert line.get_linestyle() == ls and line.get_color() == colour
            np.testing.assert_array_equal(line.get_xdata(), [1500.0 + 10 * i,
                                                             1501.0 + 10 * i,
                                                             1503.0 + 10 * i])
    assert len({CURVE_STYLES[k] for k in kinds}) == 4            # four distinct styles
    plt.close(fig)


def test_register_curve_style_hook():
    register_curve_style("torus_fold", "--", "#33a02c", name="torus fold")
    try:
        fig, ax = plt.subplots()
        (h,) = overlay_curves(ax, [_curve("torus_fold", 1600.0)])
        assert h.get_label() == "torus fold curve"
        assert ax.get_lines()[0].get_color() == "#33a02c"
        plt.close(fig)
    finally:
        CURVE_STYLES.pop("torus_fold")
        from gearbif.plotting import report_maps
        report_maps.CURVE_NAMES.pop("torus_fold")
