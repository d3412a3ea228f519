"""Writing a :class:`Case` as its canonical TOML, with or without unit comments.

:func:`dumps_case` is the canonical form recorded in every result's provenance
(canonical key names, floats as floats, the locked DOFs expanded, fields that
are None omitted); ``dumps_case(case, comments=True)`` is the same TOML with
each key's unit from :mod:`gearbif.model.case_schema` as a comment (what
``gearbif case show`` prints). Both load back to the same case:
``loads_case(dumps_case(c)) == c``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

import tomli_w

from gearbif.model import case_schema
from gearbif.model.case import Body, Case, Damping, Mesh
from gearbif.model.case_values import is_number as _is_number
from gearbif.model.casefile import _BODIES, _MESHES, _key, case_from_dict, phases_from_teeth
from gearbif.model.stiffness_table import StiffnessTable

COMMENT_COLUMN = 32
"""Column of the unit comments of ``dumps_case(case, comments=True)``."""

HEADER = ("# gearbif case file, SI units; every key with its unit, default and allowed range:\n"
          "# 'gearbif case reference'\n")
"""First lines of the commented form."""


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
    constraints: dict[str, Any] = {}
    if case.locked:
        constraints["locked"] = list(case.locked)
    if case.condense_above_hz is not None:
        constraints["condense_above_hz"] = _out(case.condense_above_hz)
    if constraints:
        d["constraints"] = constraints
    return d


def validate_case(case: Case) -> Case:
    """Check a Case built in Python by the case-file rules; return its canonical form.

    The canonical form equals ``case`` when its sequences are tuples and its
    ``locked`` is expanded and sorted; patterns in ``locked`` are expanded.
    """
    return case_from_dict(case_to_dict(case), origin=f"case {case.name!r}")


def dumps_case(case: Case, comments: bool = False) -> str:
    """The canonical TOML text of a (validated) case: ``loads_case(dumps_case(c)) == c``.

    With ``comments`` each key carries its unit (and a few words) as a comment,
    after a header naming the reference; the text loads back to the same case.
    """
    data = case_to_dict(case)
    case_from_dict(data, origin=f"case {case.name!r}")
    # tomli_w's multi-line strings turn "\r\n" into "\n"; keep exactness then.
    multiline = not any("\r" in s for s in (case.name, case.description))
    if not comments:
        return tomli_w.dumps(data, multiline_strings=multiline)
    lines: list[str] = []
    _commented_table(lines, "", data, multiline, _teeth_phases(case))
    return HEADER + "\n".join(lines) + "\n"


def _teeth_phases(case: Case) -> dict[str, tuple]:
    """The phases ``phase = "from_teeth"`` would give, per mesh (empty without tooth counts)."""
    if case.sun_teeth is None or case.ring_teeth is None:
        return {}
    return {m: phases_from_teeth(m, case.sun_teeth, case.ring_teeth, case.angles_deg(), m)
            for m in _MESHES}


def toml_float(x: float) -> str:
    """The shortest TOML float that reads back as ``x``: ``2.19e9``, ``0.0003``, ``1130.0``."""
    if not math.isfinite(x):
        return {math.inf: "inf", -math.inf: "-inf"}.get(x, "nan")
    if x == 0 or 1e-4 <= abs(x) < 1e5:
        return repr(float(x))
    for digits in range(17):
        text = f"{x:.{digits}e}"
        if float(text) == x:
            mantissa, exponent = text.split("e")
            return f"{mantissa}e{int(exponent)}"
    return repr(float(x))


def _scalar(value: Any, multiline: bool) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return toml_float(value)
    if isinstance(value, int):
        return str(value)
    return tomli_w.dumps({"k": value}, multiline_strings=multiline)[len("k = "):].rstrip("\n")


LINE_WIDTH = 96
"""Arrays longer than this are written one row (or a few numbers) per line."""


def _one_line(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_one_line(v) for v in value) + "]"
    return _scalar(value, False)


def _value_lines(value: Any, multiline: bool) -> list[str]:
    """The TOML text of a value as lines (arrays on one line when short, else one row or a
    few numbers per line)."""
    if not isinstance(value, (list, tuple)):
        return _scalar(value, multiline).split("\n")
    items = [_one_line(v) for v in value]
    one_line = "[" + ", ".join(items) + "]"
    if len(one_line) <= LINE_WIDTH - COMMENT_COLUMN or not items:
        return [one_line]
    rows, row = [], ""
    for item in items:
        if row and len(row) + len(item) + 2 > LINE_WIDTH - 4:
            rows.append(row)
            row = ""
        row = f"{row} {item}," if row else f"{item},"
        if isinstance(value[0], (list, tuple)):   # one row of a table per line
            rows.append(row)
            row = ""
    if row:
        rows.append(row)
    return ["["] + ["    " + r for r in rows] + ["]"]


def _commented_table(lines: list[str], path: str, data: Mapping, multiline: bool,
                     teeth_phases: dict) -> None:
    spec = case_schema.table(path)
    values = [(k, v) for k, v in data.items() if not isinstance(v, Mapping)]
    tables = [(k, v) for k, v in data.items() if isinstance(v, Mapping)]
    if path and (values or not tables):
        lines += ["", f"[{path}]"] if lines else [f"[{path}]"]
    mesh = path.rpartition(".")[2]
    for key, value in values:
        text = _value_lines(value, multiline)
        text[0] = f"{_key('', key)} = {text[0]}"
        comment = spec.key(key).unit_comment()
        if key == "phase" and mesh in teeth_phases and \
                all(math.isclose(a, b, abs_tol=1e-12) for a, b in zip(value, teeth_phases[mesh])):
            comment += ' (= "from_teeth")'
        if comment and not text[0].endswith('"""'):   # not inside a multi-line string
            text[0] += " " * max(2, COMMENT_COLUMN - len(text[0])) + "# " + comment
        lines.extend(text)
    for key, value in tables:
        _commented_table(lines, _key(path, key), value, multiline, teeth_phases)
