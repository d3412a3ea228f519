"""Continuation branches as JSON: writing the branch document, reading it and ``continue --out``.

Two JSON files hold continuation branches:

* the *branch document* (format ``gearbif.orbit-branch``, :func:`branch_document`,
  written by ``gearbif run``): one :meth:`GearBranch.to_dict` with provenance
  (case TOML, options, gearbif version, command line);
* the *continuation result* (format ``gearbif.continuation``, written by
  ``gearbif continue --out``): the branch started at ``--from`` (``branch``,
  ``special_points``, ``other_special_points``) and, with ``--diagram``, every
  branch of the bifurcation diagram (``diagram.branches``, special points
  tagged with their branch id).

:func:`read_branch_file` reads either one back to
:class:`~gearbif.bifurcation.GearBranch` objects (without the orbit states,
which are not stored). Every field is checked on the way: a damaged or
hand-edited file is refused with one line naming the file and the field.
"""

from __future__ import annotations

import datetime as _dt
import json
import os

import numpy as np

from .._version import __version__
from ..sweeps import fields as F
from ..maps.point import jsonable
from ..model.case import CaseError

BRANCH_FORMAT = "gearbif.orbit-branch"
CONTINUATION_FORMAT = "gearbif.continuation"
PARAMETERS = ("mesh_frequency", "torque")
SIDES = ("contact_loss", "back_contact")


def branch_document(branch, case=None, options=None, command_line=None) -> dict:
    """JSON document of a GearBranch with provenance (read back by :func:`load_branch`)."""
    from ..model.casefile import dumps_case

    doc = {"format": BRANCH_FORMAT, "format_version": 1, "gearbif_version": __version__,
           "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
           "command_line": None if command_line is None else [str(a) for a in command_line],
           "case_toml": None if case is None else dumps_case(case),
           "options": None if options is None else jsonable(getattr(options, "__dict__", options))}
    doc.update(jsonable(branch.to_dict()))
    states = np.asarray(branch.states, dtype=float)
    if states.ndim == 2 and states.shape[0] == len(branch) and states.shape[1] > 0:
        doc["states"] = states.tolist()
    return doc


# --------------------------------------------------------------------------- checked reading
def _points(rows, field: str) -> list:
    F.sequence(rows, field)
    for i, p in enumerate(rows):
        where = f"{field}[{i}]"
        F.mapping(p, where)
        F.number(F.required(p, "mesh_frequency_hz", where + "."), where + ".mesh_frequency_hz",
                 positive=True)
        F.number(F.required(p, "torque", where + "."), where + ".torque")
        F.number(p.get("rms"), where + ".rms", null=True, minimum=0.0)
        F.boolean(F.required(p, "stable", where + "."), where + ".stable")
        F.number(p.get("spectral_radius"), where + ".spectral_radius", null=True, minimum=0.0)
    return rows


def _special_point(s: dict, where: str, period_k: int):
    from ..bifurcation import GearSpecialPoint
    from ..bifurcation.orbit_branch import SPECIAL_POINT_KINDS

    F.mapping(s, where)
    kind = F.string(F.required(s, "kind", where + "."), where + ".kind", choices=SPECIAL_POINT_KINDS)
    f = F.number(F.required(s, "mesh_frequency_hz", where + "."), where + ".mesh_frequency_hz",
                 positive=True)
    t = F.number(F.required(s, "torque", where + "."), where + ".torque")
    bracket = F.numbers(s.get("bracket", []), where + ".bracket")
    rms = F.number(s.get("rms"), where + ".rms", null=True, minimum=0.0)
    mesh = F.string(s.get("mesh"), where + ".mesh", null=True)
    side = F.string(s.get("side"), where + ".side", null=True, choices=SIDES)
    mu = s.get("multiplier")
    if mu is not None:
        F.numbers(mu, where + ".multiplier", length=2)
    entering = s.get("entering")
    if entering is not None:
        F.boolean(entering, where + ".entering")
    before, after = (F.integer(s.get(k), f"{where}.{k}", null=True, minimum=0)
                     for k in ("unstable_before", "unstable_after"))
    return GearSpecialPoint(
        kind=kind, mesh_frequency_hz=f, torque=t, bracket=tuple(bracket),
        rms=np.nan if rms is None else rms, mesh=mesh, side=side,
        multiplier=None if mu is None else complex(mu[0], mu[1]),
        index=F.integer(s.get("index", 0), where + ".index", minimum=0),
        period_k=F.integer(s.get("period", period_k), where + ".period", minimum=1),
        located=F.boolean(s.get("located", True), where + ".located"),
        unstable_before=before, unstable_after=after, entering=entering,
        degenerate=F.boolean(s.get("degenerate", False), where + ".degenerate"))


def _branch(case_name: str, parameter: str, period_k: int, rows: list, specials: list,
            status: str, stop_reason: str, counters: dict, states=None):
    from ..bifurcation import GearBranch

    def col(key, dtype=float):
        return np.array([np.nan if p.get(key) is None else p[key] for p in rows], dtype=dtype)

    return GearBranch(case_name=case_name, parameter=parameter, period_k=period_k,
                      mesh_frequency_hz=col("mesh_frequency_hz"), torque=col("torque"),
                      rms=col("rms"), stable=col("stable", bool),
                      spectral_radius=col("spectral_radius"),
                      states=np.empty((len(rows), 0)) if states is None else states,
                      special_points=tuple(specials), status=status, stop_reason=stop_reason,
                      counters=counters)


def load_branch(doc: dict):
    """A :class:`~gearbif.bifurcation.GearBranch` from :func:`branch_document` output.

    A missing or malformed field is a :class:`~gearbif.maps.fields.FieldError` naming it.
    """
    F.mapping(doc, "(the document)")
    F.check_finite_everywhere(doc)
    period_k = F.integer(doc.get("period", 1), "period", minimum=1)
    rows = _points(F.required(doc, "branch"), "branch")
    specials = [_special_point(s, f"special_points[{i}]", period_k)
                for i, s in enumerate(F.sequence(doc.get("special_points", []), "special_points"))]
    states = None
    if doc.get("states") is not None:
        raw = F.sequence(doc["states"], "states", length=len(rows))
        for i, row in enumerate(raw):
            for j, x in enumerate(F.sequence(row, f"states[{i}]", length=len(raw[0]))):
                F.number(x, f"states[{i}][{j}]")
        states = np.array(raw, dtype=float).reshape(len(rows), -1)
    return _branch(F.string(doc.get("case", ""), "case"),
                   F.string(F.required(doc, "parameter"), "parameter", choices=PARAMETERS),
                   period_k, rows, specials, F.string(doc.get("status", ""), "status"),
                   F.string(doc.get("stop_reason", ""), "stop_reason"),
                   F.mapping(doc.get("counters", {}), "counters"), states)


def load_continuation(doc: dict) -> list:
    """The branches of a ``gearbif continue --out`` file (all of a ``--diagram``), in order.

    A missing or malformed field is a :class:`~gearbif.maps.fields.FieldError` naming it.
    """
    F.mapping(doc, "(the document)")
    F.check_finite_everywhere(doc)
    case = F.string(doc.get("case", ""), "case")
    rows = F.sequence(doc.get("special_points", []), "special_points") + \
        F.sequence(doc.get("other_special_points", []), "other_special_points")
    by_branch: dict = {}
    for i, s in enumerate(rows):
        F.mapping(s, f"special_points[{i}]")
        by_branch.setdefault(F.string(s.get("branch", "b0"), f"special_points[{i}].branch"),
                             []).append((i, s))

    def specials(bid, period_k):
        found = sorted(by_branch.get(bid, []), key=lambda r: F.integer(r[1].get("index", 0),
                                                                         "index", minimum=0))
        return [_special_point(s, f"special_points[{i}]", period_k) for i, s in found]

    diagram = F.mapping(doc.get("diagram"), "diagram", null=True)
    if diagram is None:
        period_k = F.integer(doc.get("period", 1), "period", minimum=1)
        return [_branch(case, "mesh_frequency", period_k, _points(F.required(doc, "branch"), "branch"),
                        specials("b0", period_k), F.string(doc.get("status", ""), "status"),
                        F.string(doc.get("stop_reason", ""), "stop_reason"),
                        F.mapping(doc.get("counters", {}), "counters"))]
    out = []
    for k, b in enumerate(F.sequence(F.required(diagram, "branches", "diagram."),
                                     "diagram.branches")):
        where = f"diagram.branches[{k}]"
        F.mapping(b, where)
        period_k = F.integer(F.required(b, "period", where + "."), where + ".period", minimum=1)
        bid = F.string(F.required(b, "id", where + "."), where + ".id")
        out.append(_branch(case, "mesh_frequency", period_k,
                           _points(F.required(b, "branch", where + "."), where + ".branch"),
                           specials(bid, period_k), F.string(b.get("status", ""), where + ".status"),
                           F.string(b.get("stop_reason", ""), where + ".stop_reason"), {}))
    return out


def read_json_file(path) -> object:
    """The parsed JSON of a file (CaseError naming the file if it is not UTF-8 JSON)."""
    src = os.fspath(path)
    try:
        with open(src, "rb") as fh:
            return json.loads(fh.read().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise CaseError(f"{src}: not a JSON file ({type(exc).__name__}: {str(exc)[:120]})") from None


def branches_from_document(doc: dict, src: str) -> tuple[list, str | None]:
    """``(branches, case_toml)`` of a parsed branch document or ``continue --out`` file.

    A malformed field is refused with one line naming the file and the field.
    """
    fmt = doc.get("format") if isinstance(doc, dict) else None
    try:
        if fmt == BRANCH_FORMAT:
            branches = [load_branch(doc)]
        elif fmt == CONTINUATION_FORMAT:
            branches = load_continuation(doc)
        else:
            raise CaseError(f"{src}: not a branch file (format {fmt!r}, expected "
                            f"{BRANCH_FORMAT!r} or {CONTINUATION_FORMAT!r})")
        toml = F.string(doc.get("case_toml"), "case_toml", null=True)
    except F.FieldError as exc:
        raise CaseError(f"{src}: damaged branch file: {exc}") from None
    return branches, toml


def read_branch_file(path) -> tuple[list, str | None]:
    """``(branches, case_toml)`` of a branch document or a ``continue --out`` file."""
    return branches_from_document(read_json_file(path), os.fspath(path))
