"""TOML case files: strict reading, validation and exact writing of a :class:`Case`.

A case file is the public, hand-written description of a planetary gear case in
SI units. Every problem found while reading one raises
:class:`gearbif.model.case.CaseError` with a single line that names the key path
and the problem, e.g. ``bodies.sun.mass: must be a positive finite number, got
-1.0``; read from a file, the line starts with the file name.

Format
------
::

    name = "example"
    description = "first line is the summary"        # optional
    [gearbox]
    planets = 3
    planet_angles_deg = [0, 120, 240]   # optional, one per planet (default equally spaced)
    sun_teeth = 27                      # optional integers: sun_teeth, planet_teeth, ring_teeth
    [bodies.sun]                        # likewise ring, carrier; `planet` holds for every planet
    mass = 1.64                         # kg
    inertia_over_r2 = 1.56              # kg, I / r^2 with r the base radius (carrier: radius)
    base_radius = 0.0352                # m; the carrier has `radius` (centre distance) instead
    bearing_stiffness = 2.19e9          # N/m, x and y (planets: to the carrier), default 0
    torsional_stiffness = 0.0           # N m/rad, default 0 (planets: must be 0 or absent)
    bearing_damping = 0.0               # N s/m, optional
    torsional_damping = 0.0             # N m s/rad, optional (planets: must be 0 or absent)
    [meshes.sun_planet]                 # likewise ring_planet
    pressure_angle_deg = 24.6
    mean_stiffness = 6.197e8            # N/m, > 0
    cos = [-12.632e7, -0.634e7]         # N/m, harmonics 1..H (same length as sin)
    sin = [8.462e7, 2.634e7]
    half_backlash = 0.3e-3              # m, default 0
    phase = [0.0, 0.0, 0.0]             # optional, fractions of a mesh period in [0, 1)
    damping = 0.0                       # N s/m, optional explicit mesh damper
    error_mean = 0.0                    # m, optional static transmission error and its
    error_cos = []                      #    harmonics (error_cos, error_sin: same length)
    error_sin = []
    [meshes.sun_planet.stiffness_table] # optional load-dependent stiffness; when given,
    torque = [300.0, 700.0, 1130.0]     #   mean_stiffness/cos/sin must be absent. N m, ascending
    mean = [5.9e8, 6.1e8, 6.2e8]        # N/m, one per torque
    cos = [[-1.2e8], [-1.25e8], [-1.26e8]]   # N/m, one row of H harmonics per torque
    sin = [[8.0e7], [8.3e7], [8.46e7]]       #   (optional; same shape as cos)
    extrapolate = false                 # optional: allow torques outside [300, 1130]
    [damping]                           # optional; no modal_ratios/rayleigh => no damping
    modal_ratios = [0.027, 0.011]       # or: rayleigh = { alpha = 1.0, beta = 1e-6 }
    mesh_damping = "always"             # or "contact"; optional `kind` = none|modal|rayleigh
    [load]
    sun_torque = 1130.0                 # N m, default 0
    [constraints]
    locked = ["ring.theta", "planet.x"] # BODY.AXIS, see :func:`expand_locked_dofs`

Integers are accepted where numbers are expected (and stored as floats); booleans
are not numbers; NaN and infinities are refused; unknown keys are refused. Every
number must lie in its physical range (:data:`gearbif.model.limits.RANGES`, e.g.
radii 1e-5 to 100 m, stiffnesses up to 1e14 N/m, torques within 1e9 N m), a
case has at most 100 planets and 1000 harmonics per series, every mesh
stiffness must stay positive over the whole mesh cycle, names must be
printable, and arrays or inline tables may nest at most 32 deep.

Writing (:func:`dumps_case`) produces the canonical form: canonical key names,
floats as floats, the locked DOFs expanded, fields that are None omitted, so that
``loads_case(dumps_case(case)) == case`` for every valid case whose sequences are
tuples and whose ``locked`` is canonical (as :func:`load_case` returns them).
"""

from __future__ import annotations

import datetime
import difflib
import json
import math
import numbers
import os
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Callable

import tomli_w

from gearbif.model import limits
from gearbif.model.case import AXES, Body, Case, CaseError, Damping, Mesh
from gearbif.model.limits import check_printable, check_range
from gearbif.model.stiffness_table import StiffnessTable, mesh_at_torque

CASES_DIR = Path(__file__).resolve().parent / "cases"
"""Folder of the built-in case files (package data ``model/cases/*.toml``)."""

_REQUIRED = object()
_TOP_KEYS = ("name", "description", "gearbox", "bodies", "meshes", "damping", "load",
             "constraints")
_GEARBOX_KEYS = ("planets", "planet_angles_deg", "sun_teeth", "planet_teeth", "ring_teeth")
_BODIES = ("sun", "ring", "planet", "carrier")
_BODY_OPTIONAL = ("bearing_stiffness", "torsional_stiffness", "bearing_damping",
                  "torsional_damping")
_MESHES = ("sun_planet", "ring_planet")
_MESH_KEYS = ("pressure_angle_deg", "mean_stiffness", "cos", "sin", "half_backlash", "phase",
              "damping", "error_mean", "error_cos", "error_sin", "stiffness_table")
_TABLE_KEYS = ("torque", "mean", "cos", "sin", "extrapolate")
_TABLE_FLAT = ("mean_stiffness", "cos", "sin")
_DAMPING_KEYS = ("kind", "modal_ratios", "rayleigh", "mesh_damping")
_DAMPING_KINDS = ("none", "modal", "rayleigh")
_MESH_DAMPING = ("always", "contact")
_DOF_RE = re.compile(r"^(sun|ring|carrier|planet)([0-9]*)\.(x|y|theta|\*)$")


# --------------------------------------------------------------------------- messages
def _key(path: str, key: str) -> str:
    """Dotted key path, quoting keys that TOML would have to quote."""
    part = key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)
    return f"{path}.{part}" if path else part


def _describe(value: Any) -> str:
    """A short one-line rendering of a value for an error message."""
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"{text!r} (a string)"
    if isinstance(value, numbers.Integral):
        return repr(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, (list, tuple)):
        return f"an array of length {len(value)}"
    if isinstance(value, (datetime.date, datetime.time)):
        return f"{value.isoformat()} (a date/time)"
    if value is None:
        return "nothing (None)"
    return f"a {type(value).__name__}"


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


# --------------------------------------------------------------------------- checkers
def _number(test: Callable[[float], bool], wanted: str) -> Callable[[Any, str], float]:
    def check(value: Any, path: str) -> float:
        if not _is_number(value) or not math.isfinite(value) or not test(float(value)):
            raise CaseError(f"{path}: must be {wanted}, got {_describe(value)}")
        return float(value)
    return check


_finite = _number(lambda v: True, "a finite number")
_positive = _number(lambda v: v > 0, "a positive finite number")
_nonnegative = _number(lambda v: v >= 0, "a finite number >= 0")
_pressure_angle = _number(lambda v: 0 < v < 90, "a number of degrees in (0, 90)")
_fraction = _number(lambda v: 0 <= v < 1, "a number in [0, 1)")


def _in(kind: str, base: Callable[[Any, str], float] = _finite) -> Callable[[Any, str], float]:
    """``base`` (the type and sign check), then the range of :data:`limits.RANGES` ``kind``."""
    def check(value: Any, path: str) -> float:
        return check_range(base(value, path), path, kind, positive=base is _positive)
    return check


def _integer_ge1(value: Any, path: str) -> int:
    if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < 1:
        raise CaseError(f"{path}: must be an integer >= 1, got {_describe(value)}")
    return int(value)


def _teeth(value: Any, path: str) -> int:
    return limits.check_count(_integer_ge1(value, path), path, limits.MAX_TEETH, "teeth")


def _string(value: Any, path: str) -> str:
    if not isinstance(value, str):
        raise CaseError(f"{path}: must be a string, got {_describe(value)}")
    return value


def _name(value: Any, path: str) -> str:
    text = _string(value, path)
    if not text.strip() or "\n" in text or "\r" in text:
        raise CaseError(f"{path}: must be a non-empty single-line string, got {_describe(text)}")
    return check_printable(text, path)


def _description(value: Any, path: str) -> str:
    return check_printable(_string(value, path), path, multiline=True)


def _choice(options: tuple[str, ...]) -> Callable[[Any, str], str]:
    def check(value: Any, path: str) -> str:
        if value not in options or not isinstance(value, str):
            listed = ", ".join(repr(o) for o in options)
            raise CaseError(f"{path}: must be one of {listed}, got {_describe(value)}")
        return value
    return check


def _array(item: Callable[[Any, str], Any], most: int | None = None,
           what: str = "entries") -> Callable[[Any, str], tuple]:
    def check(value: Any, path: str) -> tuple:
        if not isinstance(value, (list, tuple)):
            raise CaseError(f"{path}: must be an array, got {_describe(value)}")
        if most is not None:
            limits.check_count(len(value), path, most, what)
        return tuple(item(v, f"{path}[{i}]") for i, v in enumerate(value))
    return check


def _harmonics(kind: str) -> Callable[[Any, str], tuple]:
    """An array of at most MAX_HARMONICS coefficients in the range ``kind``."""
    return _array(_in(kind), limits.MAX_HARMONICS, "harmonics")


class _Table:
    """A TOML table being validated: refuses unknown keys, gets checked values."""

    def __init__(self, data: Any, path: str, allowed: tuple[str, ...], hints=None):
        if not isinstance(data, Mapping):
            raise CaseError(f"{path or 'case'}: must be a table, got {_describe(data)}")
        for key in data:
            if key not in allowed:
                hint = (hints or {}).get(key)
                if hint is None:
                    close = difflib.get_close_matches(str(key), allowed, n=1)
                    hint = f"did you mean '{close[0]}'?" if close else None
                raise CaseError(f"{_key(path, str(key))}: unknown key"
                                + (f" ({hint})" if hint else ""))
        self.data, self.path = data, path

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, check: Callable[[Any, str], Any], default: Any = _REQUIRED):
        if key not in self.data:
            if default is _REQUIRED:
                raise CaseError(f"{_key(self.path, key)}: missing (required)")
            return default
        return check(self.data[key], _key(self.path, key))

    def table(self, key: str, allowed: tuple[str, ...], required: bool = True, hints=None):
        if key not in self.data:
            if required:
                raise CaseError(f"{_key(self.path, key)}: missing (required table)")
            return _Table({}, _key(self.path, key), allowed)
        return _Table(self.data[key], _key(self.path, key), allowed, hints)


# --------------------------------------------------------------------------- locked DOFs
def _dof_names(planets: int) -> tuple[str, ...]:
    bodies = ["sun", "ring"] + [f"planet{n + 1}" for n in range(planets)] + ["carrier"]
    return tuple(f"{b}.{a}" for b in bodies for a in AXES)


def expand_locked_dofs(patterns, planets: int, path: str = "constraints.locked"):
    """Expand DOF patterns to canonical per-DOF names in Table-7 order.

    Parameters
    ----------
    patterns : sequence of str
        ``BODY.AXIS`` with BODY one of ``sun``, ``ring``, ``carrier``, ``planet``
        (every planet) or ``planetK`` (K = 1..planets) and AXIS one of ``x``,
        ``y``, ``theta`` or ``*`` (all three). Duplicates are merged.
    planets : int
        Number of planets N.
    path : str
        Key path used in error messages.

    Returns
    -------
    tuple of str
        Sorted in the order of :meth:`Case.dof_names` (sun, ring, planet1..N,
        carrier; each x, y, theta), e.g. ``("planet1.x", "planet2.x", ...)``.
    """
    if not isinstance(patterns, (list, tuple)):
        raise CaseError(f"{path}: must be an array of strings, got {_describe(patterns)}")
    chosen: set[str] = set()
    for i, pattern in enumerate(patterns):
        if not isinstance(pattern, str):
            raise CaseError(f"{path}[{i}]: must be a string, got {_describe(pattern)}")
        match = _DOF_RE.match(pattern)
        if match is not None and match.group(2) and match.group(1) != "planet":
            match = None
        if match is None:
            raise CaseError(
                f"{path}: unknown DOF {pattern!r} (expected BODY.AXIS, BODY one of sun, "
                f"ring, carrier, planet, planetK; AXIS one of x, y, theta, *)")
        body, number, axis = match.groups()
        if number:
            planets_text = f"{planets} planet" + ("s" if planets != 1 else "")
            if number != str(int(number)) or not 1 <= int(number) <= planets:
                raise CaseError(f"{path}: unknown DOF {pattern!r} (the case has {planets_text})")
            bodies = [f"planet{number}"]
        elif body == "planet":
            bodies = [f"planet{n + 1}" for n in range(planets)]
        else:
            bodies = [body]
        axes = AXES if axis == "*" else (axis,)
        chosen.update(f"{b}.{a}" for b in bodies for a in axes)
    return tuple(name for name in _dof_names(planets) if name in chosen)


# --------------------------------------------------------------------------- reading
def _body(bodies: _Table, which: str) -> Body:
    radius_key = "radius" if which == "carrier" else "base_radius"
    other = "base_radius" if which == "carrier" else "radius"
    hint = (f"the carrier has 'radius'" if which == "carrier"
            else f"the {which} has 'base_radius'; only the carrier has 'radius'")
    allowed = ("mass", "inertia_over_r2", radius_key) + _BODY_OPTIONAL
    t = bodies.table(which, allowed, hints={other: hint})
    if which == "planet":
        for key in ("torsional_stiffness", "torsional_damping"):
            if t.has(key) and t.get(key, _finite) != 0:
                raise CaseError(f"{_key(t.path, key)}: must be 0 or absent (planets have no "
                                f"torsional bearing, k_pu = 0), got {_describe(t.data[key])}")
    return Body(
        mass=t.get("mass", _in("mass", _positive)),
        inertia_over_r2=t.get("inertia_over_r2", _in("mass", _positive)),
        radius=t.get(radius_key, _in("length", _positive)),
        bearing_stiffness=t.get("bearing_stiffness", _in("stiffness", _nonnegative), 0.0),
        torsional_stiffness=t.get("torsional_stiffness",
                                  _in("torsional_stiffness", _nonnegative), 0.0),
        bearing_damping=t.get("bearing_damping", _in("damping", _nonnegative), 0.0),
        torsional_damping=t.get("torsional_damping", _in("torsional_damping", _nonnegative),
                                0.0),
    )


def _pair(t: _Table, first: str, second: str, kind: str) -> tuple[tuple, tuple]:
    a = t.get(first, _harmonics(kind), ())
    b = t.get(second, _harmonics(kind), ())
    if len(a) != len(b):
        if not t.has(second):
            raise CaseError(f"{_key(t.path, second)}: missing ({first} has length {len(a)})")
        if not t.has(first):
            raise CaseError(f"{_key(t.path, first)}: missing ({second} has length {len(b)})")
        raise CaseError(f"{_key(t.path, second)}: length {len(b)} differs from {first} "
                        f"(length {len(a)})")
    return a, b


def _boolean(value: Any, path: str) -> bool:
    if not isinstance(value, bool):
        raise CaseError(f"{path}: must be true or false, got {_describe(value)}")
    return value


def _rows(t: _Table, key: str, nodes: int) -> tuple[tuple[float, ...], ...] | None:
    """An array of ``nodes`` equally long arrays of finite numbers (None if absent)."""
    if not t.has(key):
        return None
    path = _key(t.path, key)
    rows = t.get(key, _array(_harmonics("harmonic")))
    if len(rows) != nodes:
        raise CaseError(f"{path}: needs one row per torque ({nodes}), got {len(rows)}")
    for i, row in enumerate(rows[1:], start=1):
        if len(row) != len(rows[0]):
            raise CaseError(f"{path}[{i}]: length {len(row)} differs from {key}[0] "
                            f"(length {len(rows[0])})")
    return rows


def _stiffness_table(mesh: _Table) -> StiffnessTable:
    t = mesh.table("stiffness_table", _TABLE_KEYS)
    for key in _TABLE_FLAT:
        if mesh.has(key):
            raise CaseError(f"{_key(mesh.path, key)}: must be absent when stiffness_table is "
                            f"given (the stiffness comes from the table)")
    torques = t.get("torque", _array(_in("table_torque", _nonnegative)))
    path = _key(t.path, "torque")
    if not torques:
        raise CaseError(f"{path}: must hold at least one torque")
    for i in range(1, len(torques)):
        if torques[i] <= torques[i - 1]:
            raise CaseError(f"{path}: must be strictly ascending, got {torques[i - 1]!r} "
                            f"then {torques[i]!r}")
    mean = t.get("mean", _array(_in("mesh_stiffness", _positive)))
    if len(mean) != len(torques):
        raise CaseError(f"{_key(t.path, 'mean')}: needs one value per torque "
                        f"({len(torques)}), got {len(mean)}")
    cos = _rows(t, "cos", len(torques))
    sin = _rows(t, "sin", len(torques))
    width_cos = len(cos[0]) if cos is not None else 0
    width_sin = len(sin[0]) if sin is not None else 0
    if width_cos != width_sin:
        if sin is None:
            raise CaseError(f"{_key(t.path, 'sin')}: missing (cos has {width_cos} harmonics)")
        if cos is None:
            raise CaseError(f"{_key(t.path, 'cos')}: missing (sin has {width_sin} harmonics)")
        raise CaseError(f"{_key(t.path, 'sin')}: {width_sin} harmonics per row differ from "
                        f"cos ({width_cos})")
    empty = ((),) * len(torques)
    for j, torque in enumerate(torques):
        limits.check_stiffness_positive(mean[j], (cos or empty)[j], (sin or empty)[j], t.path,
                                        f" of the row for {limits.fmt(torque)} N m")
    return StiffnessTable(torques=torques, mean=mean, cos=cos or empty, sin=sin or empty,
                          extrapolate=t.get("extrapolate", _boolean, False))


def _mesh(meshes: _Table, which: str, planets: int) -> Mesh:
    t = meshes.table(which, _MESH_KEYS)
    pressure = t.get("pressure_angle_deg", _pressure_angle)
    table = _stiffness_table(t) if t.has("stiffness_table") else None
    if table is None:
        mean = t.get("mean_stiffness", _in("mesh_stiffness", _positive))
        cos, sin = _pair(t, "cos", "sin", "harmonic")
        limits.check_stiffness_positive(mean, cos, sin, t.path)
    else:   # filled in at the case torque by _case
        mean, cos, sin = table.mean[0], table.cos[0], table.sin[0]
    half_backlash = t.get("half_backlash", _in("backlash", _nonnegative), 0.0)
    phase = t.get("phase", _array(_fraction, limits.MAX_PLANETS), None)
    if phase is not None and len(phase) != planets:
        raise CaseError(f"{_key(t.path, 'phase')}: needs one value per planet ({planets}), "
                        f"got {len(phase)}")
    damping = t.get("damping", _in("damping", _nonnegative), 0.0)
    error_mean = t.get("error_mean", _in("error"), 0.0)
    error_cos, error_sin = _pair(t, "error_cos", "error_sin", "error")
    return Mesh(pressure_angle_deg=pressure, mean_stiffness=mean, cos=cos, sin=sin,
                half_backlash=half_backlash, phase=phase, damping=damping,
                error_mean=error_mean, error_cos=error_cos, error_sin=error_sin,
                stiffness_table=table)


def _damping(top: _Table) -> Damping:
    t = top.table("damping", _DAMPING_KEYS, required=False)
    kind = t.get("kind", _choice(_DAMPING_KINDS), None)
    mesh_damping = t.get("mesh_damping", _choice(_MESH_DAMPING), "always")
    if t.has("modal_ratios") and t.has("rayleigh"):
        raise CaseError(f"{t.path}: give either modal_ratios or rayleigh, not both")
    implied = "modal" if t.has("modal_ratios") else "rayleigh" if t.has("rayleigh") else "none"
    if kind is not None and kind != implied:
        if kind == "none":
            key = "modal_ratios" if implied == "modal" else "rayleigh"
            raise CaseError(f"{_key(t.path, 'kind')}: 'none' conflicts with {_key(t.path, key)}")
        key = "modal_ratios" if kind == "modal" else "rayleigh"
        raise CaseError(f"{_key(t.path, 'kind')}: {kind!r} needs {_key(t.path, key)}")
    if implied == "modal":
        ratios = t.get("modal_ratios", _array(_fraction, 3 * limits.MAX_PLANETS + 9, "ratios"))
        if not ratios:
            raise CaseError(f"{_key(t.path, 'modal_ratios')}: must hold at least one ratio")
        return Damping(kind="modal", modal_ratios=ratios, mesh_damping=mesh_damping)
    if implied == "rayleigh":
        r = t.table("rayleigh", ("alpha", "beta"))
        return Damping(kind="rayleigh",
                       rayleigh_alpha=r.get("alpha", _in("rayleigh_alpha", _nonnegative)),
                       rayleigh_beta=r.get("beta", _in("rayleigh_beta", _nonnegative)),
                       mesh_damping=mesh_damping)
    return Damping(kind="none", mesh_damping=mesh_damping)


def _distinct_angles(angles: tuple[float, ...], path: str) -> None:
    wrapped = sorted(a % 360.0 for a in angles)
    gaps = [b - a for a, b in zip(wrapped, wrapped[1:])]
    if len(wrapped) > 1:
        gaps.append(wrapped[0] + 360.0 - wrapped[-1])
    if gaps and min(gaps) < 1e-9:
        raise CaseError(f"{path}: two planets at the same angle (modulo 360 degrees)")


def case_from_dict(data: Mapping[str, Any], origin: str | None = None) -> Case:
    """Validate a parsed case file (nested mappings) and build the :class:`Case`.

    Raises :class:`CaseError` naming the first offending key; with ``origin``
    (a file or case name) the message starts with ``"<origin>: "``.
    """
    try:
        return _case(data)
    except CaseError as exc:
        if origin:
            raise CaseError(f"{origin}: {exc}") from None
        raise


def _case(data: Mapping[str, Any]) -> Case:
    top = _Table(data, "", _TOP_KEYS)
    name = top.get("name", _name)
    description = top.get("description", _description, "")
    gearbox = top.table("gearbox", _GEARBOX_KEYS)
    planets = limits.check_planets(gearbox.get("planets", _integer_ge1),
                                   _key(gearbox.path, "planets"))
    angles = gearbox.get("planet_angles_deg", _array(_in("angle"), limits.MAX_PLANETS), None)
    if angles is not None:
        path = _key(gearbox.path, "planet_angles_deg")
        if len(angles) != planets:
            raise CaseError(f"{path}: needs one angle per planet ({planets}), got {len(angles)}")
        _distinct_angles(angles, path)
    teeth = {k: gearbox.get(k, _teeth, None)
             for k in ("sun_teeth", "planet_teeth", "ring_teeth")}
    bodies = top.table("bodies", _BODIES)
    body = {b: _body(bodies, b) for b in _BODIES}
    meshes = top.table("meshes", _MESHES)
    mesh = {m: _mesh(meshes, m, planets) for m in _MESHES}
    damping = _damping(top)
    load = top.table("load", ("sun_torque",), required=False)
    sun_torque = load.get("sun_torque", _in("torque"), 0.0)
    for m in _MESHES:   # tabulated stiffness: the flat values are those at the case torque
        mesh[m] = mesh_at_torque(mesh[m], sun_torque, f"meshes.{m}.stiffness_table")
    constraints = top.table("constraints", ("locked",), required=False)
    locked = expand_locked_dofs(constraints.data.get("locked", ()), planets,
                                _key(constraints.path, "locked"))
    return Case(name=name, planets=planets, sun=body["sun"], ring=body["ring"],
                carrier=body["carrier"], planet=body["planet"],
                sun_planet=mesh["sun_planet"], ring_planet=mesh["ring_planet"],
                damping=damping, sun_torque=sun_torque, planet_angles_deg=angles,
                locked=locked, description=description, **teeth)


def loads_case(text: str, origin: str | None = None) -> Case:
    """Read a case from TOML text; ``origin`` (e.g. a file name) prefixes errors."""
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise CaseError(f"{origin or 'case'}: not UTF-8 text (byte {exc.start})") from None
    depth, line = limits.toml_nesting_depth(text)
    if depth > limits.MAX_NESTING:
        raise CaseError(f"{origin or 'case'}: arrays or inline tables nested too deeply, got "
                        f"{depth} levels at line {line} (allowed at most {limits.MAX_NESTING})")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{origin or 'case'}: invalid TOML: {exc}") from None
    except RecursionError:   # a nesting the depth scan did not see (it skips strings)
        raise CaseError(f"{origin or 'case'}: arrays or inline tables nested too deeply "
                        f"(allowed at most {limits.MAX_NESTING} levels)") from None
    return case_from_dict(data, origin)


def builtin_case_names() -> list[str]:
    """Names of the built-in cases (the ``model/cases/*.toml`` stems), sorted."""
    return sorted(p.stem for p in CASES_DIR.glob("*.toml"))


def builtin_case_path(name: str) -> Path:
    """Path of the built-in case file ``name``; CaseError if there is none."""
    names = builtin_case_names()
    if name not in names:
        raise CaseError(f"unknown built-in case {name!r} (built-ins: {', '.join(names)})")
    return CASES_DIR / f"{name}.toml"


def load_case(source: str | os.PathLike) -> Case:
    """Load a case: a built-in name (see :func:`builtin_case_names`) or a TOML file path.

    A string without a path separator that names a built-in case is the
    built-in; anything else is a path. Every failure is a one-line CaseError.
    """
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"case source must be a name or a path, not {type(source).__name__}")
    if isinstance(source, str) and source in builtin_case_names():
        return loads_case(builtin_case_path(source).read_text(encoding="utf-8"), source)
    shown = os.fspath(source)
    try:
        raw = Path(source).read_bytes()
    except FileNotFoundError:
        looks_like_name = os.sep not in shown and "/" not in shown and "." not in shown
        hint = (f" (nor a built-in case: {', '.join(builtin_case_names())})"
                if looks_like_name else "")
        raise CaseError(f"case file '{shown}': not found{hint}") from None
    except IsADirectoryError:
        raise CaseError(f"case file '{shown}': is a directory") from None
    except OSError as exc:
        raise CaseError(f"case file '{shown}': cannot read ({exc.strerror or exc})") from None
    return loads_case(raw, shown)


# --------------------------------------------------------------------------- writing
def _out(value: Any) -> Any:
    """Numbers as floats (bools and other types pass through for the validator)."""
    return float(value) if _is_number(value) else value


def _out_int(value: Any) -> Any:
    """Integers as Python ints (anything else passes through for the validator)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return int(value)
    return value


def _outs(values: Any) -> Any:
    if hasattr(values, "__len__") and not isinstance(values, (str, bytes, Mapping)):
        return [_out(v) for v in values]
    return values


def _body_dict(body: Body, which: str) -> dict[str, Any]:
    d = {"mass": _out(body.mass), "inertia_over_r2": _out(body.inertia_over_r2),
         ("radius" if which == "carrier" else "base_radius"): _out(body.radius),
         "bearing_stiffness": _out(body.bearing_stiffness)}
    if which != "planet" or body.torsional_stiffness != 0:
        d["torsional_stiffness"] = _out(body.torsional_stiffness)
    for key in ("bearing_damping", "torsional_damping"):
        if getattr(body, key) != 0:
            d[key] = _out(getattr(body, key))
    return d


def _table_dict(table: Any) -> Any:
    if not isinstance(table, StiffnessTable):
        return table   # for the validator to refuse
    d: dict[str, Any] = {"torque": _outs(table.torques), "mean": _outs(table.mean)}
    if table.harmonics:
        d["cos"] = [_outs(row) for row in table.cos]
        d["sin"] = [_outs(row) for row in table.sin]
    d["extrapolate"] = table.extrapolate
    return d


def _mesh_dict(mesh: Mesh) -> dict[str, Any]:
    d = {"pressure_angle_deg": _out(mesh.pressure_angle_deg)}
    if mesh.stiffness_table is None:
        d.update({"mean_stiffness": _out(mesh.mean_stiffness),
                  "cos": _outs(mesh.cos), "sin": _outs(mesh.sin)})
    d["half_backlash"] = _out(mesh.half_backlash)
    if mesh.phase is not None:
        d["phase"] = _outs(mesh.phase)
    if mesh.damping != 0:
        d["damping"] = _out(mesh.damping)
    if mesh.error_mean != 0:
        d["error_mean"] = _out(mesh.error_mean)
    if len(mesh.error_cos) or len(mesh.error_sin):
        d["error_cos"], d["error_sin"] = _outs(mesh.error_cos), _outs(mesh.error_sin)
    if mesh.stiffness_table is not None:
        d["stiffness_table"] = _table_dict(mesh.stiffness_table)
    return d


def _damping_dict(damping: Damping) -> dict[str, Any]:
    d: dict[str, Any] = {}
    if damping.kind not in ("modal", "rayleigh"):
        d["kind"] = damping.kind
    if damping.kind == "modal" or len(damping.modal_ratios):
        d["modal_ratios"] = _outs(damping.modal_ratios)
    if damping.kind == "rayleigh" or damping.rayleigh_alpha != 0 or damping.rayleigh_beta != 0:
        d["rayleigh"] = {"alpha": _out(damping.rayleigh_alpha),
                         "beta": _out(damping.rayleigh_beta)}
    d["mesh_damping"] = damping.mesh_damping
    return d


def case_to_dict(case: Case) -> dict[str, Any]:
    """The canonical case-file mapping of ``case`` (not validated; see :func:`dumps_case`)."""
    d: dict[str, Any] = {"name": case.name}
    if case.description:
        d["description"] = case.description
    gearbox: dict[str, Any] = {"planets": _out_int(case.planets)}
    if case.planet_angles_deg is not None:
        gearbox["planet_angles_deg"] = _outs(case.planet_angles_deg)
    for key in ("sun_teeth", "planet_teeth", "ring_teeth"):
        if getattr(case, key) is not None:
            gearbox[key] = _out_int(getattr(case, key))
    d["gearbox"] = gearbox
    d["bodies"] = {b: _body_dict(getattr(case, b), b) for b in _BODIES}
    d["meshes"] = {m: _mesh_dict(getattr(case, m)) for m in _MESHES}
    d["damping"] = _damping_dict(case.damping)
    d["load"] = {"sun_torque": _out(case.sun_torque)}
    if case.locked:
        d["constraints"] = {"locked": list(case.locked)}
    return d


def validate_case(case: Case) -> Case:
    """Check a Case built in Python by the case-file rules; return its canonical form.

    The canonical form equals ``case`` when its sequences are tuples and its
    ``locked`` is expanded and sorted; patterns in ``locked`` are expanded.
    """
    return case_from_dict(case_to_dict(case), origin=f"case {case.name!r}")


def dumps_case(case: Case) -> str:
    """The canonical TOML text of a (validated) case: ``loads_case(dumps_case(c)) == c``."""
    data = case_to_dict(case)
    case_from_dict(data, origin=f"case {case.name!r}")
    # tomli_w's multi-line strings turn "\r\n" into "\n"; keep exactness then.
    multiline = not any("\r" in s for s in (case.name, case.description))
    return tomli_w.dumps(data, multiline_strings=multiline)
