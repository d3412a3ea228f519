"""Load-dependent mesh stiffness: Fourier coefficients tabulated over the sun torque.

A finite-element or loaded-tooth-contact analysis gives the mesh stiffness of a
gear pair at a few transmitted torques. :class:`StiffnessTable` holds, per
tabulated torque T_j, the Fourier coefficients of one mesh period (the same
convention as :class:`gearbif.model.case.Mesh`, ERRATA item 5)

.. math::
    k(t; T_j) = \\bar k_j + \\sum_{h=1}^{H} a_{jh} \\cos(h\\theta) + b_{jh} \\sin(h\\theta),
    \\qquad \\theta = \\omega_m t - 2\\pi\\gamma_n,

and interpolates every coefficient separately in T (the series is linear in its
coefficients, so this interpolates the stiffness function itself):

* 4 or more nodes: the C2 cubic spline with not-a-knot end conditions
  (``scipy.interpolate.CubicSpline``);
* 3 nodes: the quadratic through the three nodes (what the not-a-knot spline
  becomes for three points; C-infinity);
* 2 nodes: the straight line; 1 node: a constant.

The interpolant is exact at the nodes (a node torque returns the tabulated
values themselves, bit for bit). Torques outside ``[T_1, T_n]`` raise
:class:`CaseError` unless ``extrapolate`` is set, in which case the end
polynomials are continued (a 1-node table is then torque-independent).

The torque is the sun torque of the case (``load.sun_torque`` [N m]), the same
number for every mesh; each mesh family carries its own table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from .case import Case, CaseError, Mesh
from .limits import check_stiffness_positive

__all__ = ["StiffnessTable", "mesh_at_torque", "case_at_torque", "has_torque_dependent_stiffness",
           "MESH_FAMILIES"]

MESH_FAMILIES = ("sun_planet", "ring_planet")


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class StiffnessTable:
    """Mesh stiffness Fourier coefficients at tabulated sun torques.

    Parameters
    ----------
    torques : tuple of float
        Node torques T_j [N m], strictly ascending, finite, >= 0.
    mean : tuple of float
        Mean stiffness k-bar_j at each node [N/m], > 0.
    cos, sin : tuple of tuple of float
        ``cos[j][h-1]``, ``sin[j][h-1]``: harmonic coefficients a_jh, b_jh
        [N/m] at node j (every row of both the same length H, possibly 0).
    extrapolate : bool
        Allow torques outside the node range (the end polynomials are continued).
    """

    torques: tuple[float, ...]
    mean: tuple[float, ...]
    cos: tuple[tuple[float, ...], ...] = ()
    sin: tuple[tuple[float, ...], ...] = ()
    extrapolate: bool = False

    def __post_init__(self):
        n = len(self.torques)
        if n < 1:
            raise CaseError("stiffness_table.torque: needs at least one torque")
        t = np.asarray(self.torques, dtype=float)
        if not np.all(np.isfinite(t)) or np.any(t < 0):
            raise CaseError("stiffness_table.torque: torques must be finite numbers >= 0")
        if np.any(np.diff(t) <= 0):
            raise CaseError("stiffness_table.torque: torques must be strictly ascending")
        if len(self.mean) != n:
            raise CaseError(f"stiffness_table.mean: needs one value per torque ({n}), "
                            f"got {len(self.mean)}")
        if not all(math.isfinite(v) and v > 0 for v in self.mean):
            raise CaseError("stiffness_table.mean: every mean stiffness must be a positive "
                            "finite number")
        cos = self.cos if len(self.cos) else ((),) * n
        sin = self.sin if len(self.sin) else ((),) * n
        for key, rows in (("cos", cos), ("sin", sin)):
            if len(rows) != n:
                raise CaseError(f"stiffness_table.{key}: needs one row per torque ({n}), "
                                f"got {len(rows)}")
        widths = {len(r) for r in cos} | {len(r) for r in sin}
        if len(widths) > 1:
            raise CaseError("stiffness_table: every cos and sin row must have the same number "
                            "of harmonics")
        if not all(math.isfinite(v) for r in cos + sin for v in r):
            raise CaseError("stiffness_table: cos and sin coefficients must be finite")
        if not isinstance(self.extrapolate, bool):
            raise CaseError("stiffness_table.extrapolate: must be a boolean")
        object.__setattr__(self, "cos", tuple(tuple(float(v) for v in r) for r in cos))
        object.__setattr__(self, "sin", tuple(tuple(float(v) for v in r) for r in sin))
        object.__setattr__(self, "torques", tuple(float(v) for v in self.torques))
        object.__setattr__(self, "mean", tuple(float(v) for v in self.mean))

    # ------------------------------------------------------------------ shape
    @property
    def nodes(self) -> int:
        """Number of tabulated torques."""
        return len(self.torques)

    @property
    def harmonics(self) -> int:
        """Number of harmonics H per node."""
        return len(self.cos[0])

    @property
    def range(self) -> tuple[float, float]:
        """(lowest, highest) tabulated torque [N m]."""
        return self.torques[0], self.torques[-1]

    def values(self) -> np.ndarray:
        """(nodes, 1 + 2H) array [mean, cos_1..H, sin_1..H] per node."""
        return np.column_stack([np.asarray(self.mean, float),
                                np.asarray(self.cos, float).reshape(self.nodes, -1),
                                np.asarray(self.sin, float).reshape(self.nodes, -1)])

    @property
    def is_constant(self) -> bool:
        """True when every node holds the same coefficients (no torque dependence)."""
        v = self.values()
        return bool(np.all(v == v[0]))

    @cached_property
    def _spline(self):
        """``CubicSpline`` through the nodes (None for one node); picklable, built once.

        scipy's not-a-knot spline is the straight line for two nodes and the
        parabola through three, the documented fallbacks.
        """
        if self.nodes == 1:
            return None
        from scipy.interpolate import CubicSpline

        return CubicSpline(np.asarray(self.torques, float), self.values(), axis=0,
                           bc_type="not-a-knot", extrapolate=True)

    # ------------------------------------------------------------------ evaluation
    def at(self, torque: float, name: str = "stiffness_table"):
        """Coefficients at ``torque`` [N m]: ``(mean, cos, sin)``.

        Returns
        -------
        mean : float
            Mean stiffness [N/m].
        cos, sin : ndarray (H,)
            Harmonic coefficients [N/m].

        Raises
        ------
        CaseError
            ``<name>: torque T N·m outside the table range [T_1, T_n] (set
            extrapolate = true to allow)``, and when the interpolated stiffness
            is not positive over the whole mesh cycle.
        """
        T = float(torque)
        if not math.isfinite(T):
            raise CaseError(f"{name}: torque must be finite, got {torque!r}")
        lo, hi = self.range
        H = self.harmonics
        if T in self.torques:
            j = self.torques.index(T)
            return (self.mean[j], np.array(self.cos[j], dtype=float),
                    np.array(self.sin[j], dtype=float))
        if not self.extrapolate and not lo <= T <= hi:
            raise CaseError(f"{name}: torque {_fmt(T)} N·m outside the table range "
                            f"[{_fmt(lo)}, {_fmt(hi)}] (set extrapolate = true to allow)")
        v = self.values()[0] if self._spline is None else np.asarray(self._spline(T), float)
        mean = float(v[0])
        if not mean > 0:
            raise CaseError(f"{name}: interpolated mean stiffness at {_fmt(T)} N·m is not "
                            f"positive ({mean:g} N/m)")
        cos, sin = v[1:1 + H].copy(), v[1 + H:].copy()
        check_stiffness_positive(mean, cos, sin, name, f" of the stiffness interpolated at "
                                 f"{_fmt(T)} N m")
        return mean, cos, sin

    def derivative(self, torque: float, order: int = 1) -> np.ndarray:
        """d^order/dT^order of [mean, cos_1..H, sin_1..H] at ``torque`` (zero for one node)."""
        if self._spline is None:
            return np.zeros(1 + 2 * self.harmonics)
        return np.asarray(self._spline(float(torque), order), dtype=float)


def mesh_at_torque(mesh: Mesh, torque: float, name: str = "stiffness_table") -> Mesh:
    """``mesh`` with ``mean_stiffness``, ``cos``, ``sin`` evaluated at ``torque``.

    Without a stiffness table the mesh is returned unchanged (the same object).
    The table itself is kept on the returned mesh.
    """
    table = getattr(mesh, "stiffness_table", None)
    if table is None:
        return mesh
    mean, cos, sin = table.at(torque, name)
    return replace(mesh, mean_stiffness=float(mean), cos=tuple(float(c) for c in cos),
                   sin=tuple(float(s) for s in sin))


def case_at_torque(case: Case, torque: float | None = None) -> Case:
    """``case`` with every tabulated mesh stiffness evaluated at ``torque``.

    ``torque`` defaults to the case torque. A case without stiffness tables is
    returned unchanged (the same object), so this costs nothing for them.
    """
    T = case.sun_torque if torque is None else float(torque)
    changes = {}
    for family in MESH_FAMILIES:
        mesh = getattr(case, family)
        if getattr(mesh, "stiffness_table", None) is not None:
            changes[family] = mesh_at_torque(mesh, T, f"meshes.{family}.stiffness_table")
    if not changes:
        return case
    return replace(case, **changes)


def has_torque_dependent_stiffness(case: Case) -> bool:
    """True when a mesh has a stiffness table whose nodes differ."""
    for family in MESH_FAMILIES:
        table = getattr(getattr(case, family), "stiffness_table", None)
        if table is not None and not table.is_constant:
            return True
    return False
