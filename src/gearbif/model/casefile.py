"""TOML case files: strict reading and validation of a :class:`Case`.

A case file is the public, hand-written description of a planetary gear case in
SI units. Its tables and keys (type, unit, default, allowed range, meaning) are
declared once in :mod:`gearbif.model.case_schema`; the reference
``docs/CASE_FILE.md`` is generated from that declaration
(``gearbif case reference``), and this reader accepts exactly those keys. A
short example::

    name = "example"
    [gearbox]
    planets = 3
    sun_teeth = 27
    ring_teeth = 99
    [bodies.sun]                        # likewise ring, carrier; `planet` holds for every planet
    mass = 1.64                         # kg
    inertia_over_r2 = 1.56              # kg, I / r^2 with r the base radius (carrier: radius)
    base_radius = 0.0352                # m; the carrier has `radius` (centre distance) instead
    bearing_stiffness = 2.19e9          # N/m
    [meshes.sun_planet]                 # likewise ring_planet
    pressure_angle_deg = 24.6
    mean_stiffness = 6.197e8            # N/m
    cos = [-12.632e7, -0.634e7]         # N/m, harmonics 1..H (same length as sin)
    sin = [8.462e7, 2.634e7]
    half_backlash = 0.3e-3              # m
    phase = "from_teeth"                # or one fraction of a mesh period per planet
    [damping]
    modal_ratios = [0.027, 0.011]
    [load]
    sun_torque = 1130.0                 # N m

Every problem found while reading one raises
:class:`gearbif.model.case.CaseError` with a single line that names the key path
and the problem, e.g. ``bodies.sun.mass: must be a positive finite number, got
-1.0``; read from a file, the line starts with the file name. Integers are
accepted where numbers are expected (and stored as floats); booleans are not
numbers; NaN and infinities are refused; unknown keys are refused. Every
number must lie in its physical range (:data:`gearbif.model.limits.RANGES`), a
case has at most 100 planets and 1000 harmonics per series, every mesh
stiffness must stay positive over the whole mesh cycle, names must be
printable, and arrays or inline tables may nest at most 32 deep. Base radii
that do not fit the carrier radius and pressure angles give a
:class:`~gearbif.model.case.CaseWarning`.

Writing (:func:`dumps_case`, :mod:`gearbif.model.casefile_write`) produces the
canonical form, so that ``loads_case(dumps_case(case)) == case`` for every valid
case whose sequences are tuples and whose ``locked`` is canonical (as
:func:`load_case` returns them).
"""

from __future__ import annotations

import difflib
import json
import math
import os
import re
import tomllib
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gearbif.model import case_schema, limits
from gearbif.model.case import (AXES, Body, Case, CaseError, CaseWarning, Damping, Mesh,
                                equally_spaced_angles_deg)
from gearbif.model.case_schema import PHASE_FROM_TEETH
from gearbif.model.case_values import describe as _describe
from gearbif.model.stiffness_table import StiffnessTable, mesh_at_torque

CASES_DIR = Path(__file__).resolve().parent / "cases"
"""Folder of the built-in case files (package data ``model/cases/*.toml``)."""

_BODIES = ("sun", "ring", "planet", "carrier")
_MESHES = ("sun_planet", "ring_planet")
_TABLE_FLAT = ("mean_stiffness", "cos", "sin")
_DOF_RE = re.compile(r"^(sun|ring|carrier|planet)([0-9]*)\.(x|y|theta|\*)$")


# --------------------------------------------------------------------------- tables
def _key(path: str, key: str) -> str:
    """Dotted key path, quoting keys that TOML would have to quote."""
    part = key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)
    return f"{path}.{part}" if path else part


class _Table:
    """A TOML table being validated against its schema: refuses unknown keys, reads values."""

    def __init__(self, data: Any, path: str, spec: case_schema.Table):
        if not isinstance(data, Mapping):
            raise CaseError(f"{path or 'case'}: must be a table, got {_describe(data)}")
        for key in data:
            if key not in spec.names:
                hint = spec.hint_map.get(key)
                if hint is None:
                    close = difflib.get_close_matches(str(key), spec.names, n=1)
                    hint = f"did you mean '{close[0]}'?" if close else None
                raise CaseError(f"{_key(path, str(key))}: unknown key"
                                + (f" ({hint})" if hint else ""))
        self.data, self.path, self.spec = data, path, spec

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str) -> Any:
        """The checked value of ``key``, or its schema default when absent."""
        spec = self.spec.key(key)
        if key not in self.data:
            if spec.required:
                raise CaseError(f"{_key(self.path, key)}: missing (required)")
            return spec.default
        return spec.value.check(self.data[key], _key(self.path, key))

    def table(self, key: str) -> "_Table":
        """The sub-table ``key`` (empty when absent and optional)."""
        required = self.spec.key(key).required
        path = _key(self.path, key)
        spec = case_schema.table(path)
        if key not in self.data:
            if required:
                raise CaseError(f"{path}: missing (required table)")
            return _Table({}, path, spec)
        return _Table(self.data[key], path, spec)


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
    t = bodies.table(which)
    return Body(mass=t.get("mass"), inertia_over_r2=t.get("inertia_over_r2"),
                radius=t.get("radius" if which == "carrier" else "base_radius"),
                bearing_stiffness=t.get("bearing_stiffness"),
                torsional_stiffness=t.get("torsional_stiffness"),
                bearing_damping=t.get("bearing_damping"),
                torsional_damping=t.get("torsional_damping"))


def _pair(t: _Table, first: str, second: str) -> tuple[tuple, tuple]:
    a, b = t.get(first), t.get(second)
    if len(a) != len(b):
        if not t.has(second):
            raise CaseError(f"{_key(t.path, second)}: missing ({first} has length {len(a)})")
        if not t.has(first):
            raise CaseError(f"{_key(t.path, first)}: missing ({second} has length {len(b)})")
        raise CaseError(f"{_key(t.path, second)}: length {len(b)} differs from {first} "
                        f"(length {len(a)})")
    return a, b


def _rows(t: _Table, key: str, nodes: int) -> tuple[tuple[float, ...], ...] | None:
    """An array of ``nodes`` equally long arrays of finite numbers (None if absent)."""
    if not t.has(key):
        return None
    path = _key(t.path, key)
    rows = t.get(key)
    if len(rows) != nodes:
        raise CaseError(f"{path}: needs one row per torque ({nodes}), got {len(rows)}")
    for i, row in enumerate(rows[1:], start=1):
        if len(row) != len(rows[0]):
            raise CaseError(f"{path}[{i}]: length {len(row)} differs from {key}[0] "
                            f"(length {len(rows[0])})")
    return rows


def _stiffness_table(mesh: _Table) -> StiffnessTable:
    t = mesh.table("stiffness_table")
    for key in _TABLE_FLAT:
        if mesh.has(key):
            raise CaseError(f"{_key(mesh.path, key)}: must be absent when stiffness_table is "
                            f"given (the stiffness comes from the table)")
    torques = t.get("torque")
    path = _key(t.path, "torque")
    if not torques:
        raise CaseError(f"{path}: must hold at least one torque")
    for i in range(1, len(torques)):
        if torques[i] <= torques[i - 1]:
            raise CaseError(f"{path}: must be strictly ascending, got {torques[i - 1]!r} "
                            f"then {torques[i]!r}")
    mean = t.get("mean")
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
                          extrapolate=t.get("extrapolate"))


def phases_from_teeth(which: str, sun_teeth: int | None, ring_teeth: int | None,
                      angles_deg, path: str) -> tuple[float, ...]:
    """The ``phase`` of mesh family ``which`` for ``phase = "from_teeth"``.

    Parker & Lin's phases (:func:`gearbif.model.phasing.mesh_phases`, no
    sun-ring offset): sun-planet ``frac(Z_s psi_n / 2 pi)``, ring-planet
    ``frac(-Z_r psi_n / 2 pi)``. CaseError naming ``path`` without both tooth counts.
    """
    from gearbif.model.phasing import mesh_phases

    for key, value in (("sun_teeth", sun_teeth), ("ring_teeth", ring_teeth)):
        if value is None:
            raise CaseError(f'{path}: "{PHASE_FROM_TEETH}" needs gearbox.{key} '
                            f"(the phases follow from the tooth counts)")
    gamma_s, gamma_r = mesh_phases(sun_teeth, ring_teeth, [math.radians(a) for a in angles_deg])
    return tuple(float(g) for g in (gamma_s if which == "sun_planet" else gamma_r))


def _mesh(meshes: _Table, which: str, gearbox: dict) -> Mesh:
    t = meshes.table(which)
    pressure = t.get("pressure_angle_deg")
    table = _stiffness_table(t) if t.has("stiffness_table") else None
    if table is None:
        mean = t.get("mean_stiffness")
        cos, sin = _pair(t, "cos", "sin")
        limits.check_stiffness_positive(mean, cos, sin, t.path)
    else:   # filled in at the case torque by _case
        mean, cos, sin = table.mean[0], table.cos[0], table.sin[0]
    half_backlash = t.get("half_backlash")
    phase = t.get("phase")
    planets = gearbox["planets"]
    if phase == PHASE_FROM_TEETH:
        phase = phases_from_teeth(which, gearbox["sun_teeth"], gearbox["ring_teeth"],
                                  gearbox["angles"], _key(t.path, "phase"))
    elif phase is not None and len(phase) != planets:
        raise CaseError(f"{_key(t.path, 'phase')}: needs one value per planet ({planets}), "
                        f"got {len(phase)}")
    error_mean = t.get("error_mean")
    error_cos, error_sin = _pair(t, "error_cos", "error_sin")
    return Mesh(pressure_angle_deg=pressure, mean_stiffness=mean, cos=cos, sin=sin,
                half_backlash=half_backlash, phase=phase, damping=t.get("damping"),
                error_mean=error_mean, error_cos=error_cos, error_sin=error_sin,
                stiffness_table=table)


def _damping(top: _Table) -> Damping:
    t = top.table("damping")
    kind = t.get("kind")
    mesh_damping = t.get("mesh_damping")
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
        ratios = t.get("modal_ratios")
        if not ratios:
            raise CaseError(f"{_key(t.path, 'modal_ratios')}: must hold at least one ratio")
        return Damping(kind="modal", modal_ratios=ratios, mesh_damping=mesh_damping)
    if implied == "rayleigh":
        r = t.table("rayleigh")
        return Damping(kind="rayleigh", rayleigh_alpha=r.get("alpha"),
                       rayleigh_beta=r.get("beta"), mesh_damping=mesh_damping)
    return Damping(kind="none", mesh_damping=mesh_damping)


def _distinct_angles(angles: tuple[float, ...], path: str) -> None:
    wrapped = sorted(a % 360.0 for a in angles)
    gaps = [b - a for a, b in zip(wrapped, wrapped[1:])]
    if len(wrapped) > 1:
        gaps.append(wrapped[0] + 360.0 - wrapped[-1])
    if gaps and min(gaps) < 1e-9:
        raise CaseError(f"{path}: two planets at the same angle (modulo 360 degrees)")


def geometry_mismatches(case: Case) -> list[str]:
    """The mesh-geometry relations ``case`` breaks by more than ``limits.GEOMETRY_RTOL``.

    The centre distance r_c and the base radii are tied by the pressure angles:
    r_c cos(alpha_s) = r_bs + r_bp (sun-planet) and r_c cos(alpha_r) = r_br - r_bp
    (ring-planet). Each broken relation is one line naming both sides, the
    relative difference |r_c cos(alpha) - rhs| / (r_c cos(alpha)) and the keys.
    """
    r_c, r_bs, r_bp, r_br = (case.carrier.radius, case.sun.radius, case.planet.radius,
                             case.ring.radius)
    out = []
    for mesh, alpha_name, rhs, rhs_text, keys in (
            ("sun_planet", "alpha_s", r_bs + r_bp, "r_bs + r_bp", "bodies.sun.base_radius"),
            ("ring_planet", "alpha_r", r_br - r_bp, "r_br - r_bp", "bodies.ring.base_radius")):
        alpha = getattr(case, mesh).pressure_angle_deg
        lhs = r_c * math.cos(math.radians(alpha))
        relative = abs(lhs - rhs) / lhs
        if relative > limits.GEOMETRY_RTOL:
            out.append(f"mesh geometry: r_c cos({alpha_name}) = {lhs:.6g} m but {rhs_text} = "
                       f"{rhs:.6g} m (relative difference {relative:.2g} > "
                       f"{limits.GEOMETRY_RTOL:g}; keys bodies.carrier.radius, "
                       f"meshes.{mesh}.pressure_angle_deg, {keys}, bodies.planet.base_radius)")
    return out


def case_from_dict(data: Mapping[str, Any], origin: str | None = None) -> Case:
    """Validate a parsed case file (nested mappings) and build the :class:`Case`.

    Raises :class:`CaseError` naming the first offending key; with ``origin``
    (a file or case name) the message starts with ``"<origin>: "``. Warns
    (:class:`~gearbif.model.case.CaseWarning`) for each relation of
    :func:`geometry_mismatches` the case breaks (one warning, one line).
    """
    try:
        case = _case(data)
    except CaseError as exc:
        if origin:
            raise CaseError(f"{origin}: {exc}") from None
        raise
    mismatches = geometry_mismatches(case)
    if mismatches:   # one line; the same text from every reading of the case, printed once
        warnings.warn("; ".join(mismatches), CaseWarning)
    return case


def _case(data: Mapping[str, Any]) -> Case:
    top = _Table(data, "", case_schema.TOP)
    name = top.get("name")
    description = top.get("description")
    gearbox = top.table("gearbox")
    planets = gearbox.get("planets")
    angles = gearbox.get("planet_angles_deg")
    if angles is not None:
        path = _key(gearbox.path, "planet_angles_deg")
        if len(angles) != planets:
            raise CaseError(f"{path}: needs one angle per planet ({planets}), got {len(angles)}")
        _distinct_angles(angles, path)
    teeth = {k: gearbox.get(k) for k in ("sun_teeth", "planet_teeth", "ring_teeth")}
    bodies = top.table("bodies")
    body = {b: _body(bodies, b) for b in _BODIES}
    meshes = top.table("meshes")
    context = {"planets": planets, "angles": angles or equally_spaced_angles_deg(planets),
               **teeth}
    mesh = {m: _mesh(meshes, m, context) for m in _MESHES}
    damping = _damping(top)
    load = top.table("load")
    sun_torque = load.get("sun_torque")
    for m in _MESHES:   # tabulated stiffness: the flat values are those at the case torque
        mesh[m] = mesh_at_torque(mesh[m], sun_torque, f"meshes.{m}.stiffness_table")
    constraints = top.table("constraints")
    locked = expand_locked_dofs(constraints.get("locked"), planets,
                                _key(constraints.path, "locked"))
    return Case(name=name, planets=planets, sun=body["sun"], ring=body["ring"],
                carrier=body["carrier"], planet=body["planet"],
                sun_planet=mesh["sun_planet"], ring_planet=mesh["ring_planet"],
                damping=damping, sun_torque=sun_torque, planet_angles_deg=angles,
                locked=locked, condense_above_hz=constraints.get("condense_above_hz"),
                description=description, **teeth)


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




_WRITER = ("case_to_dict", "dumps_case", "validate_case")


def __getattr__(name: str):
    """The writer's functions (:mod:`gearbif.model.casefile_write`, which imports this module)."""
    if name in _WRITER:
        from gearbif.model import casefile_write

        return getattr(casefile_write, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["CASES_DIR", "builtin_case_names", "builtin_case_path", "case_from_dict",
           "case_to_dict", "dumps_case", "expand_locked_dofs", "geometry_mismatches",
           "load_case", "loads_case", "phases_from_teeth", "validate_case"]
