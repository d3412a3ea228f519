"""Kinds of case-file values: how each is checked and how the reference describes it.

A :class:`ValueKind` checks one value read from a case file (raising
:class:`~gearbif.model.case.CaseError` with one line naming the key path and
the problem, e.g. ``bodies.sun.mass: must be a positive finite number, got
-1.0``) and returns it in the form the :class:`~gearbif.model.case.Case`
holds (floats for numbers, tuples for arrays). The same object says, for the
generated case-file reference, what type the value has, its unit and what is
allowed, so that the documentation is the validator's own description.

The keys that use these kinds are declared in :mod:`gearbif.model.case_schema`.
"""

from __future__ import annotations

import datetime
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Callable

from . import limits
from .case import CaseError


# --------------------------------------------------------------------------- messages
def describe(value: Any) -> str:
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


def is_number(value: Any) -> bool:
    """A real number that is not a boolean (TOML integers count)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def doc_number(x: float) -> str:
    """A bound for the reference: ``1e-6``, ``100``, ``0.1``, ``1e14``."""
    text = f"{x:g}"
    if "e" in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}e{int(exponent)}"
    return text


# --------------------------------------------------------------------------- kinds
class ValueKind:
    """Base of the value kinds: ``check(value, path)``, ``type_name``, ``unit``, ``allowed()``."""

    type_name = "value"
    unit = ""

    def check(self, value: Any, path: str) -> Any:
        raise NotImplementedError

    def allowed(self) -> str:
        """What the reference lists as allowed (plain Markdown, one line)."""
        return ""


_SIGN_WANTED = {None: "a finite number", "positive": "a positive finite number",
                "nonnegative": "a finite number >= 0"}
_SIGN_TEST = {None: lambda v: True, "positive": lambda v: v > 0,
              "nonnegative": lambda v: v >= 0}


@dataclass(frozen=True)
class Number(ValueKind):
    """A finite real number (TOML integers accepted, stored as float; booleans refused).

    ``sign``: None, ``"positive"`` or ``"nonnegative"`` (checked first, with
    its own message); ``kind``: the physical range of :data:`limits.RANGES`
    (and its unit); ``interval``: ``(low, high, low_closed, high_closed)`` for a
    mathematical range instead (pressure angles, fractions), with ``wanted``
    its message and ``unit_name`` its unit. ``sign_reason`` is added to the
    message of a finite number of the wrong sign (why the sign is required).
    """

    kind: str | None = None
    sign: str | None = None
    interval: tuple | None = None
    wanted: str | None = None
    unit_name: str | None = None
    sign_reason: str | None = None

    type_name = "number"

    @property
    def unit(self) -> str:
        if self.unit_name is not None:
            return self.unit_name
        return limits.RANGES[self.kind][2] if self.kind else ""

    def _inside(self, v: float) -> bool:
        if not _SIGN_TEST[self.sign](v):
            return False
        if self.interval is None:
            return True
        lo, hi, lo_closed, hi_closed = self.interval
        return (v >= lo if lo_closed else v > lo) and (v <= hi if hi_closed else v < hi)

    def check(self, value: Any, path: str) -> float:
        if not is_number(value) or not math.isfinite(value) or not self._inside(float(value)):
            wanted = self.wanted or _SIGN_WANTED[self.sign]
            if self.sign_reason and is_number(value) and math.isfinite(value):
                wanted += f" ({self.sign_reason})"
            raise CaseError(f"{path}: must be {wanted}, got {describe(value)}")
        value = float(value)
        if self.kind is not None:
            limits.check_range(value, path, self.kind, positive=self.sign == "positive")
        return value

    def allowed(self) -> str:
        if self.interval is not None:
            lo, hi, lo_closed, hi_closed = self.interval
            return (f"{doc_number(lo)} {'≤' if lo_closed else '<'} value "
                    f"{'≤' if hi_closed else '<'} {doc_number(hi)}")
        if self.kind is None:
            return {None: "any finite number", "positive": "> 0",
                    "nonnegative": "≥ 0"}[self.sign]
        lo, hi, _ = limits.RANGES[self.kind]
        if self.sign == "positive" and lo == 0.0:
            return f"> 0, at most {doc_number(hi)}"
        return f"{doc_number(lo)} to {doc_number(hi)}"


@dataclass(frozen=True)
class Zero(ValueKind):
    """A number that must be 0 (a key kept for symmetry with the other bodies)."""

    why: str
    unit_name: str = ""

    type_name = "number"

    @property
    def unit(self) -> str:
        return self.unit_name

    def check(self, value: Any, path: str) -> float:
        number = Number().check(value, path)
        if number != 0:
            raise CaseError(f"{path}: must be 0 or absent ({self.why}), got {describe(value)}")
        return number

    def allowed(self) -> str:
        return "0 only"


@dataclass(frozen=True)
class Integer(ValueKind):
    """An integer >= 1 (a float such as 3.0 is refused) with an upper limit.

    ``limit(value, path)`` applies the upper limit with its message
    (``limits.check_count`` or ``limits.check_planets``); ``most`` is that
    limit for the reference.
    """

    most: int
    limit: Callable[[int, str], int]

    type_name = "integer"

    def check(self, value: Any, path: str) -> int:
        if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < 1:
            raise CaseError(f"{path}: must be an integer >= 1, got {describe(value)}")
        return self.limit(int(value), path)

    def allowed(self) -> str:
        return f"1 to {self.most}"


@dataclass(frozen=True)
class Text(ValueKind):
    """A string: a name (non-empty, one line, printable) or a description (printable, any lines)."""

    multiline: bool = False

    type_name = "string"

    def check(self, value: Any, path: str) -> str:
        if not isinstance(value, str):
            raise CaseError(f"{path}: must be a string, got {describe(value)}")
        if not self.multiline and (not value.strip() or "\n" in value or "\r" in value):
            raise CaseError(f"{path}: must be a non-empty single-line string, got "
                            f"{describe(value)}")
        return limits.check_printable(value, path, multiline=self.multiline)

    def allowed(self) -> str:
        if self.multiline:
            return "printable text, tabs and line ends allowed"
        return "non-empty, one line, printable"


@dataclass(frozen=True)
class Boolean(ValueKind):
    """``true`` or ``false``."""

    type_name = "boolean"

    def check(self, value: Any, path: str) -> bool:
        if not isinstance(value, bool):
            raise CaseError(f"{path}: must be true or false, got {describe(value)}")
        return value

    def allowed(self) -> str:
        return "`true`, `false`"


@dataclass(frozen=True)
class Choice(ValueKind):
    """One of a few strings."""

    options: tuple[str, ...]

    type_name = "string"

    def check(self, value: Any, path: str) -> str:
        if not isinstance(value, str) or value not in self.options:
            listed = ", ".join(repr(o) for o in self.options)
            raise CaseError(f"{path}: must be one of {listed}, got {describe(value)}")
        return value

    def allowed(self) -> str:
        return ", ".join(f'`"{o}"`' for o in self.options)


@dataclass(frozen=True)
class Array(ValueKind):
    """An array of ``item`` values, at most ``most`` of them (``what``: what they are)."""

    item: ValueKind
    most: int | None = None
    what: str = "entries"

    @property
    def type_name(self) -> str:
        return f"array of {_plural(self.item.type_name)}"

    @property
    def unit(self) -> str:
        return self.item.unit

    def check(self, value: Any, path: str) -> tuple:
        if not isinstance(value, (list, tuple)):
            raise CaseError(f"{path}: must be an array, got {describe(value)}")
        if self.most is not None:
            limits.check_count(len(value), path, self.most, self.what)
        return tuple(self.item.check(v, f"{path}[{i}]") for i, v in enumerate(value))

    def allowed(self) -> str:
        each = self.item.allowed()
        count = f"at most {self.most} {self.what}" if self.most is not None else ""
        return "; ".join(p for p in (count, f"each {each}" if each else "") if p)


def _plural(name: str) -> str:
    if name.startswith("array of "):
        return "arrays of " + name[len("array of "):]
    return name + "s"


@dataclass(frozen=True)
class ArrayOrWord(ValueKind):
    """An array (``array``) or one keyword string (``word``), e.g. ``phase = "from_teeth"``."""

    array: Array
    word: str

    @property
    def type_name(self) -> str:
        return f'{self.array.type_name} or "{self.word}"'

    @property
    def unit(self) -> str:
        return self.array.unit

    def check(self, value: Any, path: str) -> tuple | str:
        if isinstance(value, str):
            if value != self.word:
                raise CaseError(f"{path}: must be an array or {self.word!r}, got "
                                f"{describe(value)}")
            return value
        return self.array.check(value, path)

    def allowed(self) -> str:
        return f'{self.array.allowed()}; or `"{self.word}"`'


@dataclass(frozen=True)
class Patterns(ValueKind):
    """An array of strings checked by the reader, which knows the context (e.g. DOF patterns)."""

    description: str

    type_name = "array of strings"

    def check(self, value: Any, path: str) -> Any:
        return value

    def allowed(self) -> str:
        return self.description


@dataclass(frozen=True)
class TableKind(ValueKind):
    """A sub-table, declared in the schema under ``path``."""

    path: str

    type_name = "table"

    def check(self, value: Any, path: str) -> Any:
        return value   # the reader opens it as a table of its own

    def allowed(self) -> str:
        return f"see [`[{self.path}]`](#{anchor(self.path)})"


def anchor(path: str) -> str:
    """The HTML anchor the reference puts before the table ``path`` (``table-bodies-sun``)."""
    if not path:
        return "table-top-level"
    return "table-" + path.replace(".*.", ".any.").replace(".", "-").replace("_", "-")
