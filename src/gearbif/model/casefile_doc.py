"""The case-file reference (``docs/CASE_FILE.md``), generated from the schema.

Every table and key of :mod:`gearbif.model.case_schema` with its type, unit,
default, allowed range and meaning, so that the reference cannot drift from
the reader that validates case files. Regenerate after changing the schema::

    python -m gearbif.model.casefile_doc > docs/CASE_FILE.md

(``gearbif case reference`` prints the same text); ``tests/model/
test_casefile_doc.py`` fails when the committed file is out of date or misses
a key.
"""

from __future__ import annotations

import sys

from . import limits
from .case_schema import TABLES, Key, Table
from .case_values import anchor, doc_number

COMMAND = "python -m gearbif.model.casefile_doc > docs/CASE_FILE.md"


def _cell(text: str) -> str:
    """Text for a Markdown table cell (pipes escaped, one line)."""
    return " ".join(text.replace("|", "\\|").split())


def _title(table: Table) -> str:
    if table.paths == ("",):
        return "Top level"
    if table.paths == ("meshes.*.stiffness_table",):
        return "`[meshes.sun_planet.stiffness_table]`, `[meshes.ring_planet.stiffness_table]`"
    return ", ".join(f"`[{p}]`" for p in table.paths)


def _row(key: Key) -> str:
    cells = [f"`{key.name}`", key.value.type_name, key.unit or "–", key.describe_default(),
             key.value.allowed() or "–", key.meaning]
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def _section(table: Table) -> list[str]:
    lines = [f'<a id="{anchor(p)}"></a>' for p in table.paths]
    lines += [f"### {_title(table)}", ""]
    presence = "required" if table.required else "optional"
    lines += [f"{table.meaning} The table is {presence}." if table.paths != ("",)
              else table.meaning, ""]
    lines += ["| key | type | unit | default | allowed | meaning |",
              "|-----|------|------|---------|---------|---------|"]
    lines += [_row(k) for k in table.keys]
    if table.notes:
        lines += [""] + [f"- {note}" for note in table.notes]
    return lines + [""]


def _ranges() -> list[str]:
    lines = ["| range | allowed | unit |", "|-------|---------|------|"]
    for kind, (lo, hi, unit) in limits.RANGES.items():
        lines.append(f"| {kind} | {doc_number(lo)} to {doc_number(hi)} | {unit} |")
    return lines


def reference_markdown() -> str:
    """The text of ``docs/CASE_FILE.md``."""
    lines = [
        "# Case-file reference",
        "",
        f"<!-- Generated from gearbif.model.case_schema by `{COMMAND}` (or `gearbif case "
        f"reference`); do not edit by hand. -->",
        "",
        "A case is a TOML file in SI units (m, kg, N/m, N m/rad, s; angles in degrees, phases in "
        "fractions of a mesh period). `gearbif case show NAME` prints a built-in case with the "
        "unit of every key as a comment, `gearbif case check FILE` validates a file. The model "
        "and the corrections to the paper (Masoumi, Pellicano, Samani & Barbieri, Nonlinear "
        "Dynamics 80, 2015) are in [MODEL.md](MODEL.md).",
        "",
        "## Rules for every key",
        "",
        "- Unknown keys are refused (with the closest known key as a hint); required keys and "
        "tables must be present.",
        "- Numbers: TOML integers are accepted and stored as floats; booleans, NaN and "
        "infinities are refused. Integers (planets, tooth counts) must be TOML integers.",
        "- Every value must lie in its range (column *allowed*); the physical ranges reach at "
        "least three orders of magnitude beyond any gear set built, so that no product the "
        "model forms comes near overflow (why: [MODEL.md, limits of valid input]"
        "(MODEL.md#limits-of-valid-input)).",
        f"- At most {limits.MAX_PLANETS} planets, {limits.MAX_HARMONICS} harmonics per Fourier "
        f"series, arrays and inline tables nested at most {limits.MAX_NESTING} deep; names and "
        f"descriptions must be printable.",
        "- A refusal is one line naming the key path and the problem, e.g. `bodies.sun.mass: "
        "must be a positive finite number, got -1.0` (from a file, prefixed with its name); "
        "the command line exits with status 2.",
        f"- A case whose radii do not fit its pressure angles (r_c cos α_s = r_bs + r_bp, "
        f"r_c cos α_r = r_br − r_bp, relative tolerance {limits.GEOMETRY_RTOL:g}) is read with "
        f"a one-line warning.",
        "",
        "## Tables",
        "",
    ]
    lines += [f"- [{_title(t)}](#{anchor(t.paths[0])})" for t in TABLES]
    lines += [""]
    for table in TABLES:
        lines += _section(table)
    lines += ["## Physical ranges", "",
              "The ranges the *allowed* column refers to (`gearbif.model.limits.RANGES`); a "
              "positive value must also be more than 0.", ""]
    lines += _ranges()
    return "\n".join(lines) + "\n"


def main() -> int:
    sys.stdout.write(reference_markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
