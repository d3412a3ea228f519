"""Bearing force orbit: the dynamic imbalance of a (nominally balanced) gear set."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure


SYMMETRIC_NOISE = 1e-6
"""Bearing force RMS / F_nom below which the response is symmetric (the verdict's threshold)."""


def plot_bearing_orbit(imbalance_result, body: str = "sun", ax=None):
    """F_y against F_x of the force a central body puts on its bearing, over F_nom.

    Forces relative to the nominal mesh force F_nom. A balanced, symmetric
    response (RMS below :data:`SYMMETRIC_NOISE` F_nom) is not drawn as an
    orbit of solver noise: the axes say "symmetric (imbalance at solver
    noise)" with the value; chaos-induced symmetry breaking draws an orbit.
    """
    from .simulation import set_wrapped_title

    if ax is None:
        fig = Figure(figsize=(5.2, 5.0), dpi=110, layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    bf = imbalance_result.bearings[body]
    nominal = float(imbalance_result.nominal_mesh_force)
    F = np.asarray(bf.force) / (nominal if nominal > 0 else 1.0)
    unit = "F_{nom}" if nominal > 0 else "\\mathrm{N}"
    ax.set_xlabel(f"{body} bearing force $F_x$ / ${unit}$")
    ax.set_ylabel(f"{body} bearing force $F_y$ / ${unit}$")
    ax.grid(True, alpha=0.3, linewidth=0.6)
    if nominal > 0 and bf.rms_relative < SYMMETRIC_NOISE:
        ax.text(0.5, 0.5, f"symmetric (imbalance at solver noise:\nRMS {bf.rms_relative:.1g} F_nom, "
                f"F_nom = {nominal:.4g} N)", transform=ax.transAxes, ha="center", va="center")
        ax.set_xlim(-1, 1)
        ax.set_ylim(-1, 1)
        set_wrapped_title(ax, f"{body} bearing force: symmetric", fontsize=10)
        return fig
    ax.plot(F[:, 0], F[:, 1], lw=0.8, color="C0")
    ax.plot([0.0], [0.0], "+", color="k", ms=10)
    lim = max(float(np.max(np.abs(F))) if F.size else 0.0, 1e-12) * 1.1
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    set_wrapped_title(ax, f"{body} bearing force orbit: RMS {bf.rms:.3g} N "
                      f"({bf.rms_relative:.3g} of the nominal mesh force {nominal:.4g} N)",
                      fontsize=10)
    return fig
