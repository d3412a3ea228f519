"""Branch of solutions (struct of arrays) and its special points.

A :class:`Branch` holds the m accepted points :math:`(u_k, p_k)` of one
continuation run as arrays (row k = point k), the special points located
between them, how the run ended (``status``, ``stop_reason``) and its cost.

Special points are *not* inserted into the arrays: ``SpecialPoint.index = k``
means the point lies on the branch between rows k and k+1, at the located
(u, p) stored in the special point.

JSON form
---------
:meth:`Branch.to_dict` gives plain numbers, strings, lists and dicts that
``json.dumps(..., allow_nan=False)`` accepts: real arrays as nested lists,
complex numbers as ``[re, im]``, non-finite floats as the strings
``"nan"``, ``"inf"``, ``"-inf"``; arrays of unknown type (monitor values,
special-point data) carry their dtype and shape so that
:meth:`Branch.from_dict` restores them exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["SpecialPoint", "Branch", "BRANCH_STATUSES", "to_jsonable", "from_jsonable"]

BRANCH_STATUSES = ("completed", "max_steps", "bound", "corrector_failed", "error")

STOP_KINDS = ("max_steps", "bound", "bound_not_converged", "bound_tangent_failed",
              "corrector_failed", "initial_not_converged", "initial_tangent_failed", "loop",
              "progress_stop", "callback_error", "internal_error")
"""``Branch.stop["kind"]``: why the engine stopped (layers above may add their own)."""


# ---------------------------------------------------------------- JSON helpers
def _encode_float(x: float) -> float | str:
    x = float(x)
    if math.isfinite(x):
        return x
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def _decode_float(x: Any) -> float:
    return float(x)  # float("nan"/"inf"/"-inf") and numbers


def _encode_real_list(a: np.ndarray) -> Any:
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        return _encode_float(a)
    return [_encode_real_list(x) for x in a]


def _decode_real_array(data: Any) -> np.ndarray:
    def walk(x: Any) -> Any:
        return [walk(y) for y in x] if isinstance(x, list) else _decode_float(x)
    return np.asarray(walk(data), dtype=float)


def to_jsonable(value: Any) -> Any:
    """Convert numbers, arrays, tuples and dicts to JSON-compatible data.

    Real and integer arrays become ``{"__array__": dtype, "shape": [...],
    "data": nested list}``; complex arrays store ``data`` with a trailing
    ``[re, im]`` axis; complex scalars become ``{"__complex__": [re, im]}``.
    Tuples become lists. :func:`from_jsonable` inverts this.
    """
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        kind = value.dtype.kind
        if kind == "c":
            stacked = np.stack([value.real, value.imag], axis=-1)
            return {"__array__": "complex", "shape": list(value.shape),
                    "data": _encode_real_list(stacked)}
        if kind == "b":
            return {"__array__": "bool", "shape": list(value.shape), "data": value.tolist()}
        if kind in "iu":
            return {"__array__": "int", "shape": list(value.shape), "data": value.tolist()}
        if kind == "f":
            return {"__array__": "float", "shape": list(value.shape),
                    "data": _encode_real_list(value)}
        return {"__array__": "object", "shape": list(value.shape),
                "data": [to_jsonable(v) for v in value.ravel().tolist()]}
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _encode_float(value)
    if isinstance(value, (complex, np.complexfloating)):
        return {"__complex__": [_encode_float(value.real), _encode_float(value.imag)]}
    if value is None or isinstance(value, str):
        return value
    return str(value)


def from_jsonable(value: Any) -> Any:
    """Inverse of :func:`to_jsonable` (lists stay lists, arrays come back as ndarray)."""
    if isinstance(value, list):
        return [from_jsonable(v) for v in value]
    if not isinstance(value, dict):
        return value
    if "__complex__" in value:
        re, im = value["__complex__"]
        return complex(_decode_float(re), _decode_float(im))
    if "__array__" in value:
        kind, shape, data = value["__array__"], tuple(value["shape"]), value["data"]
        if kind == "complex":
            pairs = _decode_real_array(data).reshape(shape + (2,))
            return pairs[..., 0] + 1j * pairs[..., 1]
        if kind == "bool":
            return np.asarray(data, dtype=bool).reshape(shape)
        if kind == "int":
            return np.asarray(data, dtype=np.int64).reshape(shape)
        if kind == "float":
            return _decode_real_array(data).reshape(shape)
        out = np.empty(len(data), dtype=object)
        out[:] = [from_jsonable(v) for v in data]
        return out.reshape(shape)
    return {k: from_jsonable(v) for k, v in value.items()}


# ---------------------------------------------------------------- special point
@dataclass(frozen=True)
class SpecialPoint:
    """A located special point (fold, bifurcation, user event) of a branch.

    Attributes
    ----------
    kind : str
        ``"fold"``, ``"period_doubling"``, ``"neimark_sacker"``,
        ``"branch_point"`` or a user test-function name.
    index : int
        The point lies between branch rows ``index`` and ``index + 1``.
    p : float
        Located parameter value.
    u : ndarray (n,)
        Located state.
    bracket : tuple of float
        (p_left, p_right): parameters of the final bracket of the location.
    value : float
        Test value at (u, p): tangent p-component (fold), |mu| - 1 of the
        critical multiplier (multiplier events), the test function (events).
    located : bool
        The bracket reached the tolerance (False: not located or failed).
    data : dict
        Extra information, e.g. ``multiplier`` (complex), ``multiplier_index``
        (index into the monitor's multipliers at (u, p)), ``unstable_left``,
        ``unstable_right``, ``s`` (arclength from the left branch point),
        ``locate_iterations``, ``monitor`` (monitor dict at (u, p)).
    """

    kind: str
    index: int
    p: float
    u: np.ndarray
    bracket: tuple[float, float]
    value: float
    located: bool = True
    data: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-compatible dict."""
        return {"kind": self.kind, "index": int(self.index), "p": _encode_float(self.p),
                "u": _encode_real_list(self.u),
                "bracket": [_encode_float(self.bracket[0]), _encode_float(self.bracket[1])],
                "value": _encode_float(self.value), "located": bool(self.located),
                "data": to_jsonable(self.data)}

    @classmethod
    def from_dict(cls, d: dict) -> "SpecialPoint":
        """Inverse of :meth:`to_dict`."""
        return cls(kind=str(d["kind"]), index=int(d["index"]), p=_decode_float(d["p"]),
                   u=_decode_real_array(d["u"]),
                   bracket=(_decode_float(d["bracket"][0]), _decode_float(d["bracket"][1])),
                   value=_decode_float(d["value"]), located=bool(d["located"]),
                   data=from_jsonable(d["data"]))


# ---------------------------------------------------------------- branch
@dataclass(frozen=True)
class Branch:
    """One continuation run as a struct of arrays.

    Attributes
    ----------
    p : ndarray (m,)
        Parameter of each point.
    u : ndarray (m, n)
        State of each point.
    ds : ndarray (m,)
        Theta-norm length of the step that produced each point (0 for the first).
    newton_iterations : ndarray (m,) int
        Corrector iterations of each point.
    tangent : ndarray (m, n+1)
        Unit (theta-norm) tangent (t_u, t_p) at each point, oriented along the run.
    stable : ndarray (m,) bool or None
        All multipliers inside the unit circle (None without multipliers).
    monitor : dict of str -> ndarray
        Monitor values stacked per key (first axis = point).
    test_values : ndarray (m, k)
        User test-function values.
    test_names : tuple of str
        Names of the test functions (columns of ``test_values``).
    special_points : tuple of SpecialPoint
        In order of occurrence along the branch.
    status : str
        One of ``BRANCH_STATUSES``.
    stop_reason : str
        Human-readable reason the run ended (in the engine's terms: p, options).
    stop : dict
        The same, machine-readable, for layers that know what p means:
        ``kind`` (:data:`STOP_KINDS`), ``steps`` (accepted steps), ``p``
        (parameter of the last point, None before the first), ``detail``
        (e.g. Newton's reason), and by kind ``option``/``value`` (the limiting
        option: ``max_steps``, ``ds_min``), ``bound`` (``"p_min"``/``"p_max"``)
        with its ``value``, ``state`` (the problem's description of the last
        point).
    n_residual_evals, n_jacobian_evals, n_monitor_evals : int
        Calls of the user functions (finite differences included in residual).
    n_steps : int
        Accepted steps (m - 1 when the start point was accepted).
    n_rejected : int
        Rejected step attempts.
    """

    p: np.ndarray
    u: np.ndarray
    ds: np.ndarray
    newton_iterations: np.ndarray
    tangent: np.ndarray
    stable: np.ndarray | None
    monitor: dict
    test_values: np.ndarray
    test_names: tuple[str, ...]
    special_points: tuple[SpecialPoint, ...]
    status: str
    stop_reason: str
    stop: dict = field(default_factory=dict)
    n_residual_evals: int = 0
    n_jacobian_evals: int = 0
    n_monitor_evals: int = 0
    n_steps: int = 0
    n_rejected: int = 0

    def __post_init__(self) -> None:
        if self.status not in BRANCH_STATUSES:
            raise ValueError(f"status: must be one of {BRANCH_STATUSES}, got {self.status!r}")

    def __len__(self) -> int:
        return int(self.p.size)

    @property
    def n_points(self) -> int:
        """Number of points m."""
        return int(self.p.size)

    @property
    def state_dimension(self) -> int:
        """State dimension n."""
        return int(self.u.shape[1])

    def specials(self, kind: str | None = None) -> tuple[SpecialPoint, ...]:
        """Special points, optionally only those of one kind."""
        return tuple(sp for sp in self.special_points if kind is None or sp.kind == kind)

    def p_range(self) -> tuple[float, float]:
        """(min p, max p) over the points (nan, nan) if empty."""
        if self.p.size == 0:
            return (math.nan, math.nan)
        return (float(np.min(self.p)), float(np.max(self.p)))

    def to_dict(self) -> dict:
        """JSON-compatible dict (see module docstring)."""
        return {
            "p": _encode_real_list(self.p),
            "u": _encode_real_list(self.u),
            "state_dimension": self.state_dimension,
            "ds": _encode_real_list(self.ds),
            "newton_iterations": [int(k) for k in self.newton_iterations],
            "tangent": _encode_real_list(self.tangent),
            "stable": None if self.stable is None else [bool(s) for s in self.stable],
            "monitor": {str(k): to_jsonable(np.asarray(v)) for k, v in self.monitor.items()},
            "test_values": _encode_real_list(self.test_values),
            "test_names": list(self.test_names),
            "special_points": [sp.to_dict() for sp in self.special_points],
            "status": self.status,
            "stop_reason": self.stop_reason,
            "stop": to_jsonable(dict(self.stop)),
            "n_residual_evals": int(self.n_residual_evals),
            "n_jacobian_evals": int(self.n_jacobian_evals),
            "n_monitor_evals": int(self.n_monitor_evals),
            "n_steps": int(self.n_steps),
            "n_rejected": int(self.n_rejected),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Branch":
        """Inverse of :meth:`to_dict`."""
        m = len(d["p"])
        n = int(d["state_dimension"])
        names = tuple(d["test_names"])
        return cls(
            p=_decode_real_array(d["p"]).reshape(m),
            u=_decode_real_array(d["u"]).reshape(m, n),
            ds=_decode_real_array(d["ds"]).reshape(m),
            newton_iterations=np.asarray(d["newton_iterations"], dtype=np.int64).reshape(m),
            tangent=_decode_real_array(d["tangent"]).reshape(m, n + 1),
            stable=None if d["stable"] is None else np.asarray(d["stable"], dtype=bool),
            monitor={k: from_jsonable(v) for k, v in d["monitor"].items()},
            test_values=_decode_real_array(d["test_values"]).reshape(m, len(names)),
            test_names=names,
            special_points=tuple(SpecialPoint.from_dict(s) for s in d["special_points"]),
            status=str(d["status"]),
            stop_reason=str(d["stop_reason"]),
            stop=dict(from_jsonable(d.get("stop", {}))),
            n_residual_evals=int(d["n_residual_evals"]),
            n_jacobian_evals=int(d["n_jacobian_evals"]),
            n_monitor_evals=int(d["n_monitor_evals"]),
            n_steps=int(d["n_steps"]),
            n_rejected=int(d["n_rejected"]),
        )

    def summary(self) -> str:
        """One line: status, points, p-range, special points."""
        lo, hi = self.p_range()
        kinds = ", ".join(f"{sp.kind}@{sp.p:.6g}" for sp in self.special_points) or "none"
        return (f"{self.status}: {self.n_points} points, p in [{lo:.6g}, {hi:.6g}], "
                f"special points: {kinds}; {self.stop_reason}")
