"""The speed x torque grid of a stability map: ``A:B:N`` ranges, rpm to mesh frequency.

A range ``A:B:N`` is ``N`` equally spaced values from ``A`` to ``B`` inclusive
(``numpy.linspace``); a single number ``A`` (or ``A:A:1``) is one value.
Speeds are given either as mesh frequencies f_m [Hz] or as sun speeds n_s
[rpm]; with the ring fixed the mesh frequency of the paper,

.. math:: \\omega_m = \\omega_s \\frac{z_s z_r}{z_s + z_r}, \\qquad
          f_m = \\frac{n_s}{60} \\frac{z_s z_r}{z_s + z_r},

needs the tooth numbers ``gearbox.sun_teeth`` z_s and ``gearbox.ring_teeth``
z_r of the case. Torques [N m] may be any finite numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.case import Case, CaseError
from ..model.limits import check_torque
from ..sweeps.sweep import format_bytes

FREQUENCY_UNITS = ("hz", "rpm")
MAX_MAP_POINTS = 200_000
"""Largest map (points, up and down sweeps counted): every finished point stays in memory."""
POINT_MEMORY_BYTES = 20_000
"""Memory of one loaded point record (measured: about 18 kB on the built-in cases, verdict included)."""
POINT_FILE_BYTES = 6_000
"""Size of one point file (measured: 4-6 kB on the built-in cases, verdict included)."""


def check_map_size(n_torques: int, n_frequencies: int, name: str = "grid") -> None:
    """Refuse a grid of more than :data:`MAX_MAP_POINTS` points, with what it would take."""
    points = 2 * int(n_torques) * int(n_frequencies)
    if points > MAX_MAP_POINTS:
        raise CaseError(
            f"{name}: {n_frequencies} frequencies x {n_torques} torques give {points} map "
            f"points (up and down sweeps), more than the limit of {MAX_MAP_POINTS} (they would "
            f"need about {format_bytes(points * POINT_MEMORY_BYTES)} of memory and "
            f"{format_bytes(points * POINT_FILE_BYTES)} of point files); split the map or use fewer "
            f"points")


def parse_range(text, name: str, positive: bool = False) -> tuple[float, float, int]:
    """Parse ``A:B:N`` (or a single number ``A``) into ``(A, B, N)``.

    Rules: A and B finite numbers, N an integer >= 1, A < B when N > 1 and
    A == B when N == 1; with ``positive`` both must be > 0. Every failure is
    a one-line :class:`CaseError` that starts with ``name`` (the size of a
    whole map is checked by :func:`check_map_size`).
    """
    if not isinstance(text, str):
        raise CaseError(f"{name}: expected a range A:B:N, got {text!r}")
    parts = [p.strip() for p in text.strip().split(":")]
    if len(parts) == 1 and parts[0]:
        parts = [parts[0], parts[0], "1"]
    if len(parts) != 3 or not all(parts):
        raise CaseError(f"{name}: expected a range A:B:N (N values from A to B) or one number, "
                        f"got {text!r}")
    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise CaseError(f"{name}: A and B of A:B:N must be numbers, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise CaseError(f"{name}: A and B must be finite, got {text!r}")
    try:
        n = int(parts[2])
    except ValueError:
        raise CaseError(f"{name}: N of A:B:N must be an integer >= 1, got {parts[2]!r}") from None
    if n < 1:
        raise CaseError(f"{name}: N of A:B:N must be an integer >= 1, got {n}")
    if n > 1 and not a < b:
        raise CaseError(f"{name}: needs A < B for N = {n} values, got {text!r}")
    if n == 1 and a != b:
        raise CaseError(f"{name}: one value (N = 1) needs A == B, got {text!r} "
                        f"(write just {parts[0]!r} for one value)")
    if positive and not (a > 0 and b > 0):
        raise CaseError(f"{name}: values must be positive, got {text!r}")
    return a, b, n


def range_values(a: float, b: float, n: int) -> tuple[float, ...]:
    """``n`` equally spaced values from a to b inclusive (exact end points)."""
    if n == 1:
        return (float(a),)
    step = (b - a) / (n - 1)
    return tuple(float(a + i * step) if i < n - 1 else float(b) for i in range(n))


def mesh_frequency_ratio(case: Case) -> float:
    """z_s z_r / (z_s + z_r): mesh cycles per sun revolution (ring fixed)."""
    zs, zr = case.sun_teeth, case.ring_teeth
    if zs is None or zr is None:
        missing = " and ".join(k for k, v in (("gearbox.sun_teeth", zs), ("gearbox.ring_teeth", zr))
                               if v is None)
        raise CaseError(f"--rpm: case '{case.name}' has no {missing}; give --mesh-frequency in Hz")
    return zs * zr / (zs + zr)


def mesh_frequency_from_rpm(rpm: float, case: Case) -> float:
    """f_m [Hz] = n_s/60 z_s z_r/(z_s+z_r) for a sun speed n_s [rpm]."""
    return float(rpm) / 60.0 * mesh_frequency_ratio(case)


def rpm_from_mesh_frequency(f_hz: float, case: Case) -> float:
    """Sun speed [rpm] at mesh frequency f_m [Hz] (inverse of :func:`mesh_frequency_from_rpm`)."""
    return 60.0 * float(f_hz) / mesh_frequency_ratio(case)


@dataclass(frozen=True)
class MapGrid:
    """Grid of a stability map: mesh frequencies x torques.

    Attributes
    ----------
    mesh_frequency_hz : tuple of float
        Mesh frequencies f_m [Hz], ascending (the up sweep's order).
    torque : tuple of float
        Sun torques [N m], ascending.
    frequency_spec, torque_spec : str
        The ranges as given (informational).
    frequency_unit : str
        ``"hz"`` (``frequency_spec`` in Hz) or ``"rpm"`` (sun speed).
    sun_speed_rpm : tuple of float or None
        The sun speeds [rpm] when the grid was given in rpm.
    """

    mesh_frequency_hz: tuple[float, ...]
    torque: tuple[float, ...]
    frequency_spec: str = ""
    torque_spec: str = ""
    frequency_unit: str = "hz"
    sun_speed_rpm: tuple[float, ...] | None = None

    def __post_init__(self):
        try:
            check_map_size(len(self.torque), len(self.mesh_frequency_hz))
            f = tuple(float(x) for x in self.mesh_frequency_hz)
            t = tuple(float(x) for x in self.torque)
            rpm = (None if self.sun_speed_rpm is None
                   else tuple(float(x) for x in self.sun_speed_rpm))
        except CaseError:
            raise
        except (TypeError, ValueError) as exc:
            raise CaseError(f"grid: frequencies, torques and speeds must be lists of numbers "
                            f"({exc})") from None
        if not f or not all(math.isfinite(x) and x > 0 for x in f):
            raise CaseError("grid.mesh_frequency_hz: needs positive finite frequencies")
        if not t or not all(math.isfinite(x) for x in t):
            raise CaseError("grid.torque: needs finite torques")
        if any(b <= a for a, b in zip(f, f[1:])) or any(b <= a for a, b in zip(t, t[1:])):
            raise CaseError("grid: frequencies and torques must be strictly ascending")
        if self.frequency_unit not in FREQUENCY_UNITS:
            raise CaseError(f"grid.frequency_unit: must be 'hz' or 'rpm', got {self.frequency_unit!r}")
        object.__setattr__(self, "mesh_frequency_hz", f)
        object.__setattr__(self, "torque", t)
        if rpm is not None:
            if len(rpm) != len(f) or not all(math.isfinite(x) and x > 0 for x in rpm):
                raise CaseError("grid.sun_speed_rpm: needs one positive finite speed per mesh "
                                "frequency")
            object.__setattr__(self, "sun_speed_rpm", rpm)

    @classmethod
    def from_specs(cls, case: Case, *, torque: str, mesh_frequency: str | None = None,
                   rpm: str | None = None) -> "MapGrid":
        """Grid from ``A:B:N`` texts: ``torque`` and one of ``mesh_frequency`` [Hz] / ``rpm``."""
        if (mesh_frequency is None) == (rpm is None):
            raise CaseError("map: give exactly one of --mesh-frequency A:B:N (Hz) and --rpm A:B:N")
        if torque is None:
            raise CaseError("map: --torque A:B:N is required")
        t_range = parse_range(torque, "--torque")
        flag, spec = ("--rpm", rpm) if rpm is not None else ("--mesh-frequency", mesh_frequency)
        f_range = parse_range(spec, flag, positive=True)
        check_map_size(t_range[2], f_range[2], f"{flag} x --torque")
        tv = range_values(*t_range)
        for t in tv:   # the model has no reverse drive: say so naming the flag
            check_torque(t, "--torque")
        if rpm is not None:
            speeds = range_values(*f_range)
            freqs = tuple(mesh_frequency_from_rpm(s, case) for s in speeds)
            return cls(freqs, tv, rpm, torque, "rpm", speeds)
        return cls(range_values(*f_range), tv, mesh_frequency, torque, "hz", None)

    @property
    def shape(self) -> tuple[int, int]:
        """(number of torques, number of frequencies)."""
        return len(self.torque), len(self.mesh_frequency_hz)

    @property
    def size(self) -> int:
        """Number of map points (each torque has an up and a down sweep)."""
        return 2 * len(self.torque) * len(self.mesh_frequency_hz)

    def identity(self) -> dict:
        """The values that define the grid (what a store compares on resume)."""
        return {"mesh_frequency_hz": list(self.mesh_frequency_hz), "torque": list(self.torque)}

    def to_dict(self) -> dict:
        return {"mesh_frequency_hz": list(self.mesh_frequency_hz), "torque": list(self.torque),
                "frequency_spec": self.frequency_spec, "torque_spec": self.torque_spec,
                "frequency_unit": self.frequency_unit,
                "sun_speed_rpm": None if self.sun_speed_rpm is None else list(self.sun_speed_rpm)}

    @classmethod
    def from_dict(cls, data: dict) -> "MapGrid":
        try:
            return cls(tuple(data["mesh_frequency_hz"]), tuple(data["torque"]),
                       str(data.get("frequency_spec", "")), str(data.get("torque_spec", "")),
                       str(data.get("frequency_unit", "hz")),
                       None if data.get("sun_speed_rpm") is None else tuple(data["sun_speed_rpm"]))
        except (KeyError, TypeError) as exc:
            raise CaseError(f"grid: malformed grid description ({exc})") from None
