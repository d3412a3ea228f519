"""Checked reading of JSON records: every field's type and range, one-line errors naming it.

Files written by gearbif (map point files, checkpoints, branch JSON) are read
back by later runs; a file damaged or edited by hand must be refused with one
line naming the file and the field, never turned into a ``TypeError`` deep in
the computation or a silently wrong number. The checks here raise
:class:`FieldError` (a ``ValueError``) carrying the dotted field path; the
reader of a file adds the file's name.

``json.loads`` accepts the non-standard tokens ``NaN``, ``Infinity`` and
``-Infinity``; gearbif never writes them (a non-finite number is stored as
``null``), so :func:`nonfinite_path` finds any that a file holds.
"""

from __future__ import annotations

import math
import numbers as _numbers

import numpy as np

from ..model.case import CaseError


def jsonable(value):
    """Plain JSON types: numpy scalars/arrays to Python, tuples to lists, NaN/inf to None,
    complex numbers to [re, im] (shared by sweeps, maps, reports and the main job)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return x if math.isfinite(x) else None
    if isinstance(value, (complex, np.complexfloating)):
        return [jsonable(value.real), jsonable(value.imag)]
    if value is None or isinstance(value, str):
        return value
    return str(value)


class FieldError(CaseError):
    """A field of a JSON record has the wrong type or value (message: ``field 'x' ...``)."""

    def __init__(self, field: str, problem: str):
        self.field, self.problem = field, problem
        super().__init__(f"field '{field}' {problem}")


def describe(value) -> str:
    """A short printable description of a JSON value (control characters escaped)."""
    if isinstance(value, float) and not math.isfinite(value):
        return {math.inf: "Infinity", -math.inf: "-Infinity"}.get(value, "NaN")
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _is_number(value) -> bool:
    return isinstance(value, _numbers.Real) and not isinstance(value, bool)


def number(value, field: str, *, null: bool = False, minimum: float | None = None,
           maximum: float | None = None, positive: bool = False) -> float | None:
    """A finite JSON number (optionally null, >= minimum, <= maximum, > 0)."""
    if value is None and null:
        return None
    if minimum is not None and maximum is not None:
        bounds = [f"in [{minimum:g}, {maximum:g}]"]
    else:
        bounds = [("> 0" if positive else None), (None if minimum is None else f">= {minimum:g}"),
                  (None if maximum is None else f"<= {maximum:g}")]
    wanted = " ".join(filter(None, ["a finite number"] + bounds))
    if null:
        wanted = "null or " + wanted
    if (not _is_number(value) or not math.isfinite(value) or (positive and not value > 0)
            or (minimum is not None and value < minimum)
            or (maximum is not None and value > maximum)):
        raise FieldError(field, f"must be {wanted}, got {describe(value)}")
    return float(value)


def fraction(value, field: str, *, null: bool = False) -> float | None:
    """A number in [0, 1]."""
    return number(value, field, null=null, minimum=0.0, maximum=1.0)


def integer(value, field: str, *, null: bool = False, minimum: int | None = None) -> int | None:
    """A JSON integer (not a bool, not 1.0), optionally null, >= minimum."""
    if value is None and null:
        return None
    if (not isinstance(value, _numbers.Integral) or isinstance(value, bool)
            or (minimum is not None and value < minimum)):
        wanted = "an integer" + ("" if minimum is None else f" >= {minimum}")
        raise FieldError(field, f"must be {'null or ' if null else ''}{wanted}, "
                                f"got {describe(value)}")
    return value


def string(value, field: str, *, null: bool = False, choices=None) -> str | None:
    """A JSON string (optionally null, one of ``choices``)."""
    if value is None and null:
        return None
    if not isinstance(value, str) or (choices is not None and value not in choices):
        wanted = ("one of " + ", ".join(repr(c) for c in choices)) if choices else "a string"
        raise FieldError(field, f"must be {'null or ' if null else ''}{wanted}, "
                                f"got {describe(value)}")
    return value


def boolean(value, field: str) -> bool:
    if not isinstance(value, bool):
        raise FieldError(field, f"must be true or false, got {describe(value)}")
    return value


def mapping(value, field: str, *, null: bool = False) -> dict | None:
    """A JSON object (optionally null)."""
    if value is None and null:
        return None
    if not isinstance(value, dict):
        raise FieldError(field, f"must be {'null or ' if null else ''}an object, "
                                f"got {describe(value)}")
    return value


def sequence(value, field: str, *, null: bool = False, length: int | None = None) -> list | None:
    """A JSON list (optionally null, of a given length)."""
    if value is None and null:
        return None
    if not isinstance(value, list):
        raise FieldError(field, f"must be {'null or ' if null else ''}a list, got {describe(value)}")
    if length is not None and len(value) != length:
        raise FieldError(field, f"must have {length} entries, got {len(value)}")
    return value


def numbers(value, field: str, *, length: int | None = None) -> list:
    """A list of finite numbers."""
    for i, x in enumerate(sequence(value, field, length=length)):
        number(x, f"{field}[{i}]")
    return value


def strings(value, field: str) -> list:
    """A list of strings."""
    for i, x in enumerate(sequence(value, field)):
        string(x, f"{field}[{i}]")
    return value


def keyed(value, field: str, check, *, null: bool = False, keys=None) -> dict | None:
    """An object whose every value passes ``check(value, field_path)``; with ``keys`` exactly those."""
    if mapping(value, field, null=null) is None:
        return None
    if keys is not None and set(value) != set(keys):
        extra, missing = sorted(set(value) - set(keys)), sorted(set(keys) - set(value))
        what = "; ".join(filter(None, [missing and "misses " + ", ".join(missing),
                                       extra and "has unknown " + ", ".join(extra)]))
        raise FieldError(field, f"must have the keys {', '.join(sorted(keys))} ({what})")
    for k, v in value.items():
        check(v, f"{field}.{k}")
    return value


def required(record: dict, key: str, prefix: str = ""):
    """``record[key]``, or a FieldError saying it is missing."""
    if key not in record:
        raise FieldError(prefix + key, "is missing")
    return record[key]


def nonfinite_path(value, path: str = "") -> tuple[str, float] | None:
    """(dotted path, value) of the first NaN or infinity anywhere in a parsed JSON value, or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else (path or "(the record)", value)
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list):
        items = ((f"[{i}]", v) for i, v in enumerate(value))
    else:
        return None
    for k, v in items:
        sub = (f"{path}{k}" if str(k).startswith("[") else f"{path}.{k}" if path else str(k))
        found = nonfinite_path(v, sub)
        if found is not None:
            return found
    return None


def check_finite_everywhere(record) -> None:
    """FieldError naming the first NaN / infinity in ``record`` (gearbif writes null instead)."""
    found = nonfinite_path(record)
    if found is not None:
        raise FieldError(found[0], f"must be a finite number or null, got {describe(found[1])} "
                                   f"(gearbif never writes NaN or infinity)")
