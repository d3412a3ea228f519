"""The case-file schema, its generated reference (docs/CASE_FILE.md) and the reader agree."""

from __future__ import annotations

import copy
import math
import re
import tomllib
from pathlib import Path

import pytest
import tomli_w

from gearbif.model import case_schema, limits
from gearbif.model.case import CaseError
from gearbif.model.case_values import Array, ArrayOrWord, Integer, Number, anchor, doc_number
from gearbif.model.casefile import builtin_case_path, loads_case
from gearbif.model.casefile_doc import COMMAND, reference_markdown

DOC = Path(__file__).resolve().parents[2] / "docs" / "CASE_FILE.md"


def test_committed_reference_is_the_generated_one():
    assert DOC.read_text(encoding="utf-8") == reference_markdown(), \
        f"docs/CASE_FILE.md is out of date: run `{COMMAND}`"


def _section(text: str, name: str) -> str:
    """The part of the reference under the heading that follows ``<a id="name">``."""
    start = text.index(f'<a id="{name}"></a>')
    heading = text.index("\n### ", start)
    ends = [i for i in (text.find("\n<a id=", heading), text.find("\n## ", heading)) if i >= 0]
    return text[heading:min(ends) if ends else len(text)]


def test_every_schema_key_has_a_row_in_its_table_of_the_reference():
    text = DOC.read_text(encoding="utf-8")
    for table in case_schema.TABLES:
        for path in table.paths:
            section = _section(text, anchor(path))
            for key in table.keys:
                row = re.search(rf"^\| `{re.escape(key.name)}` \|(.*)\|$", section, re.M)
                assert row, f"{path}.{key.name}: no row in docs/CASE_FILE.md"
                if key.unit:
                    assert f"| {key.unit} |" in row.group(0), f"{path}.{key.name}: unit missing"


def test_reader_accepts_exactly_the_schema_keys_of_every_table():
    """A key the schema does not declare is refused in every table (and named)."""
    base = _translational()
    for table in case_schema.TABLES:
        for path in table.paths:
            if "*" in path:
                path = "meshes.sun_planet.stiffness_table"
            data = _with_table(base, path)
            _table_at(data, path)["not_a_key"] = 1.0
            with pytest.raises(CaseError, match=re.escape(
                    f"{path + '.' if path else ''}not_a_key: unknown key")):
                loads_case(tomli_w.dumps(data))


def _translational() -> dict:
    return tomllib.loads(builtin_case_path("masoumi2015-translational").read_text())


def _stiffness_table_case() -> dict:
    return tomllib.loads(builtin_case_path("example-load-dependent").read_text())


def _with_table(base: dict, path: str) -> dict:
    """A valid case holding the table ``path``."""
    if "stiffness_table" in path:
        return _stiffness_table_case()
    data = copy.deepcopy(base)
    if path == "damping.rayleigh":
        data["damping"] = {"rayleigh": {"alpha": 1.0, "beta": 1e-6}}
    data.setdefault("constraints", {"locked": []})
    return data


def _table_at(data: dict, path: str) -> dict:
    table = data
    for part in filter(None, path.split(".")):
        table = table[part]
    return table


def _upper_limit(kind) -> tuple[float, float] | None:
    """(documented upper limit, a value just above it) of a numeric kind, None if unbounded."""
    if isinstance(kind, Integer):
        return kind.most, kind.most + 1
    if kind.interval is not None:
        high = kind.interval[1]
        return high, (math.nextafter(high, math.inf) if kind.interval[3] else high)
    if kind.kind is not None:
        high = limits.RANGES[kind.kind][1]
        return high, high * 1.001
    return None


def _numeric_keys():
    for table in case_schema.TABLES:
        path = table.paths[0].replace("*", "sun_planet")
        for key in table.keys:
            value = key.value
            while isinstance(value, (Array, ArrayOrWord)):
                value = value.array if isinstance(value, ArrayOrWord) else value.item
            if isinstance(value, (Number, Integer)) and _upper_limit(value) is not None:
                yield path, key, value


NUMERIC = list(_numeric_keys())


@pytest.mark.parametrize("path, key, kind", NUMERIC, ids=[f"{p}.{k.name}" for p, k, _ in NUMERIC])
def test_the_reader_enforces_the_upper_limit_the_reference_states(path, key, kind):
    """Just above the documented upper limit, the reader refuses the key, naming it."""
    high, bad = _upper_limit(kind)
    assert doc_number(high) in key.value.allowed()      # what the reference lists
    data = _with_table(_translational(), path)
    table = _table_at(data, path)
    old = table.get(key.name)
    if isinstance(key.value, Array) and isinstance(key.value.item, Array):  # table rows
        rows = [list(r) for r in old]
        rows[0][0] = bad
        table[key.name] = rows
    elif isinstance(key.value, (Array, ArrayOrWord)):
        values = list(old) if old else [0.0] * data["gearbox"]["planets"]
        values[-1] = bad
        table[key.name] = values
    else:
        table[key.name] = bad
    with pytest.raises(CaseError) as info:
        loads_case(tomli_w.dumps(data))
    assert str(info.value).startswith(f"{path}.{key.name}")


PAIRS = {"cos": "sin", "sin": "cos", "error_cos": "error_sin", "error_sin": "error_cos"}


def test_required_keys_are_refused_when_missing_and_defaults_are_used_when_absent():
    base = _translational()
    for path in ("gearbox", "bodies.sun", "bodies.carrier", "meshes.ring_planet", "damping"):
        for key in case_schema.table(path).keys:
            data = copy.deepcopy(base)
            table = _table_at(data, path)
            if key.name not in table:
                continue
            del table[key.name]
            table.pop(PAIRS.get(key.name, ""), None)
            if key.required:
                with pytest.raises(CaseError, match=re.escape(f"{path}.{key.name}: missing")):
                    loads_case(tomli_w.dumps(data))
            elif key.name != "modal_ratios":   # without ratios: no damping at all
                assert _case_value(loads_case(tomli_w.dumps(data)), path, key.name) \
                    == key.default, f"{path}.{key.name}"


def _case_value(case, path: str, name: str):
    field = "radius" if name == "base_radius" else name
    if path == "gearbox":
        return getattr(case, field)
    return getattr(getattr(case, path.split(".")[-1]), field)


def test_reference_cites_the_paper():
    assert "Masoumi, Pellicano, Samani & Barbieri, Nonlinear Dynamics 80, 2015" in \
        DOC.read_text(encoding="utf-8")
