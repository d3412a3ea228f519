"""One self-contained analysis report (HTML or Markdown) from gearbif results.

:func:`build_report` takes any mix of results -- in memory or as paths -- and
writes one HTML file with every figure embedded as a base64 PNG ``<img>`` (no
external assets, no JavaScript, a small inline style sheet), or a Markdown file
with the PNGs in a sibling folder ``<stem>_files/``. Every number of the report
is also written as JSON next to it (``report.json`` beside ``report.html``).

Accepted inputs (dispatched on type)
------------------------------------
- :class:`~gearbif.model.case.Case`, a case TOML file or a built-in case name;
- :class:`~gearbif.integrate.SimulationResult` (or :class:`RegimeExample`:
  the recorded response of a regime verdict, with the verdict);
- :class:`~gearbif.sweeps.SweepResult`;
- :class:`~gearbif.maps.MapResult` or a map store directory;
- :class:`~gearbif.bifurcation.GearBranch`, a branch JSON file written by
  :func:`branch_document` (``gearbif run``) or by ``gearbif continue --out``
  (every branch of a ``--diagram``; :mod:`gearbif.io.branches`), or a diagram
  object with a ``branches`` attribute;
- ``.npz`` result files (:func:`gearbif.io.load_result`);
- a ``gearbif run`` output directory (its ``run.json`` lists the rest).

Sections: first the answer (:mod:`gearbif.plotting.report_summary`: the
regimes found with where and why, the special points, the hysteresis jumps),
then sweeps, contact behaviour (:mod:`gearbif.plotting.report_contact`),
regime map, continuation branches, special points, one example per distinct
verdict (time history, spectrum, phase portrait, Poincaré section, bearing
force orbit when :mod:`gearbif.analysis.imbalance` is available), case
parameters (with the TOML), modes (+ mode shapes), and the provenance: every
file the report was read from. A piece that is missing or fails is left out
with a note. With ``figure_dir`` every figure is also written as PNG with the
data it draws as NPZ (``gearbif run``: ``figures/`` in the run folder).

Every regime shown is a verdict stored by the pipeline
(:func:`gearbif.analysis.verdict.classify_operating_point`) with the result:
the report never classifies. A simulation given without a verdict is shown as
such ("no verdict").
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from ..model.case import Case, CaseError
from . import report_sections as rs
from .report_files import figure_stem, write_figures
from .report_parts import (contact_part, draw_examples_ahead, example_part,  # noqa: F401
                           job_result, maps_part, modes_part, sweeps_part)

REPORT_FORMAT = "gearbif.report"
RUN_FORMAT = "gearbif.run"
FORMATS = ("html", "md")


@dataclass(frozen=True)
class RegimeExample:
    """A simulation shown as the example of a regime: a verdict's recorded response.

    ``verdict`` is the stored verdict (:func:`gearbif.sweeps.verdicts.verdict_record`,
    a :meth:`Verdict.to_dict`), or None: then the example is shown without a regime.
    """

    simulation: object
    verdict: dict | None = None
    source: str = ""


@dataclass(frozen=True)
class ReportResult:
    """What :func:`build_report` wrote."""

    path: str
    json_path: str
    format: str
    figures: int
    sections: tuple
    notes: tuple
    status: str = "ok"
    asset_dir: str | None = None
    figure_files: tuple = ()


@dataclass
class _Inputs:
    cases: list = field(default_factory=list)       # (Case, source)
    examples: list = field(default_factory=list)    # RegimeExample
    sweeps: list = field(default_factory=list)      # (SweepResult, source)
    maps: list = field(default_factory=list)        # (MapResult, source, case_toml)
    branches: list = field(default_factory=list)    # (branch, source)
    runs: list = field(default_factory=list)        # run manifests
    curves: list = field(default_factory=list)      # FoldCurve (continuation boundaries)
    sources: list = field(default_factory=list)
    files: list = field(default_factory=list)       # (path, what): every file read
    notes: list = field(default_factory=list)


# --------------------------------------------------------------------------- JSON helpers
from ..io.branches import (BRANCH_FORMAT, CONTINUATION_FORMAT,  # noqa: E402,F401  (re-exported)
                           branch_document, branches_from_document, load_branch,
                           read_json_file)
from ..sweeps.fields import jsonable  # noqa: E402  (re-exported: the report's JSON hygiene)


# --------------------------------------------------------------------------- input dispatch
def _is_branch(obj) -> bool:
    return all(hasattr(obj, a) for a in ("parameter_values", "rms", "stable", "special_points"))


def _add_case(acc: _Inputs, case: Case, source: str) -> None:
    if all(c != case for c, _ in acc.cases):
        acc.cases.append((case, source))


def _case_from_toml(text, origin):
    from ..model.casefile import loads_case

    return loads_case(text, origin) if text else None


def _collect_path(acc: _Inputs, p: Path, raw) -> None:
    from ..model.casefile import builtin_case_names, load_case

    src = os.fspath(raw)
    if not src.strip():
        raise CaseError(f"results: an empty name ({src!r}) is not a file, directory or case")
    if p.is_dir():
        if (p / "run.json").is_file():
            acc.files.append((p / "run.json", "run manifest (case, options, version, timings)"))
            _collect_run(acc, _json_object(p / "run.json", str(p / "run.json")), p)
        elif (p / "manifest.json").is_file():
            from ..maps import read_manifest, read_map

            mr = read_map(p)
            acc.files.append((p, f"map store ({len(mr.points)} points)"))
            acc.maps.append((mr, src, read_manifest(p).get("case_toml")))
        else:
            raise CaseError(f"{src}: not a gearbif run or map directory (no run.json or manifest.json)")
    elif p.exists() and not p.is_file():
        raise CaseError(f"{src}: not a regular file (give .npz or .json result files, a map or "
                        "run directory, a case file or name)")
    elif p.suffix.lower() == ".npz":
        from ..io import load_result, read_metadata

        meta = read_metadata(p)
        res = load_result(p)
        acc.files.append((p, f"{type(res).__name__} (gearbif {meta.get('gearbif_version', '?')})"))
        case = _case_from_toml(meta.get("case_toml"), src)
        if case is not None:
            _add_case(acc, case, src)
        _collect(acc, res, src)
    elif p.suffix.lower() == ".json" and p.is_file():
        doc = read_json_file(p)
        fmt = doc.get("format") if isinstance(doc, dict) else None
        if fmt in (BRANCH_FORMAT, CONTINUATION_FORMAT):
            branches, toml = branches_from_document(doc, src)
            acc.files.append((p, f"continuation branches ({len(branches)})"))
            if toml:
                _add_case(acc, _case_from_toml(toml, src), src)
            acc.branches += [(b, src) for b in branches]
        elif fmt == RUN_FORMAT:
            _collect_run(acc, doc, p.parent)
        else:
            raise CaseError(f"{src}: not a result the report reads (format {fmt!r}; give .npz "
                            "result files, map directories, branch JSON (gearbif run, gearbif "
                            "continue --out) or a run directory)")
    elif p.suffix.lower() == ".toml" or p.is_file():
        acc.files.append((p, "case file"))
        _add_case(acc, load_case(p), src)
    elif not p.exists() and src in builtin_case_names():
        _add_case(acc, load_case(src), f"built-in case {src}")
    else:
        raise CaseError(f"{src}: no such file or directory")


def _json_object(path: Path, src: str) -> dict:
    doc = read_json_file(path)
    if not isinstance(doc, dict):
        raise CaseError(f"{src}: not a gearbif run file (not a JSON object)")
    return doc


def example_source(entry: dict) -> str:
    """"file (the verdict of: point)" of a run's example entry."""
    sel = entry.get("selected_from") or {}
    if not sel:
        return entry["file"]
    return f"{entry['file']} (the verdict of {sel.get('point')})"


def check_run_document(doc, src: str) -> dict:
    """The fields of a ``run.json`` the report reads, checked (one line naming file and field)."""
    from ..sweeps import fields as F
    from ..sweeps.verdicts import check_verdict

    try:
        F.mapping(doc, "(the document)")
        F.string(doc.get("case_toml"), "case_toml", null=True)
        for key in ("case", "gearbif_version", "created"):
            F.string(doc.get(key, ""), key)
        F.strings(doc.get("command_line") or [], "command_line")
        F.keyed(doc.get("timings", {}), "timings", lambda v, k: F.number(v, k, null=True))
        F.mapping(doc.get("options", {}), "options")
        F.strings(doc.get("notes", []), "notes")
        files = F.mapping(doc.get("files", {}), "files")
        for key in ("sweep", "map", "branch"):
            F.string(files.get(key), f"files.{key}", null=True)
        for i, ex in enumerate(F.sequence(files.get("examples", []), "files.examples")):
            where = f"files.examples[{i}]"
            F.mapping(ex, where)
            F.string(F.required(ex, "file", where + "."), where + ".file")
            if ex.get("verdict") is not None:
                check_verdict(ex["verdict"], where + ".verdict")
            sel = F.mapping(ex.get("selected_from", {}), where + ".selected_from", null=True)
            if sel and sel.get("verdict") is not None:
                F.sequence(sel["verdict"], where + ".selected_from.verdict", length=3)
    except F.FieldError as exc:
        raise CaseError(f"{src}: damaged run file: {exc}") from None
    return doc


def _collect_run(acc: _Inputs, doc: dict, folder: Path) -> None:
    check_run_document(doc, str(folder / "run.json"))
    files = doc.get("files", {})
    acc.runs.append(doc)
    if doc.get("case_toml"):
        _add_case(acc, _case_from_toml(doc["case_toml"], str(folder / "run.json")), "run.json")
    for key in ("sweep", "map", "branch"):
        rel = files.get(key)
        if rel and (folder / rel).exists():
            _collect_path(acc, folder / rel, folder / rel)
    for ex in files.get("examples", []):
        path = folder / ex["file"]
        if not path.exists():
            acc.notes.append(f"example file {ex['file']} listed in run.json is missing")
            continue
        from ..io import load_result

        acc.files.append((path, "example response (the recorded response of a verdict)"))
        acc.examples.append(RegimeExample(load_result(path), ex.get("verdict"),
                                          example_source(ex)))


def _collect(acc: _Inputs, item, source: str | None = None) -> None:
    from ..integrate.result import SimulationResult
    from ..sweeps.result import SweepResult

    src = source or f"in-memory {type(item).__name__}"
    if isinstance(item, (str, os.PathLike)):
        _collect_path(acc, Path(item), item)
        return
    if isinstance(item, Case):
        _add_case(acc, item, src)
    elif isinstance(item, RegimeExample):
        acc.examples.append(item)
    elif isinstance(item, SimulationResult):
        acc.examples.append(RegimeExample(item, None, src))
    elif isinstance(item, SweepResult):
        acc.sweeps.append((item, src))
        if item.case_toml:
            _add_case(acc, _case_from_toml(item.case_toml, src), src)
    elif isinstance(item, dict) and item.get("format") == RUN_FORMAT:
        acc.runs.append(item)
    elif type(item).__name__ == "MapResult" and hasattr(item, "grid"):
        toml = None
        if getattr(item, "out_dir", "") and (Path(item.out_dir) / "manifest.json").is_file():
            from ..maps import read_manifest

            toml = read_manifest(item.out_dir).get("case_toml")
        acc.maps.append((item, src, toml))
    elif type(item).__name__ == "FoldCurve" and hasattr(item, "torque"):
        acc.curves.append(item)
    elif _is_branch(item):
        acc.branches.append((item, src))
    elif hasattr(item, "branches") and all(_is_branch(b) for b in item.branches):
        for b in item.branches:
            acc.branches.append((b, src))
    else:
        raise CaseError(f"results: cannot report a {type(item).__name__} (expected a case, "
                        "simulation, sweep, map, branch or a path to one)")


# --------------------------------------------------------------------------- sections
def _primary_case(acc: _Inputs) -> Case | None:
    if acc.cases:
        return acc.cases[0][0]
    for _, _, toml in acc.maps:
        if toml:
            return _case_from_toml(toml, "map manifest")
    from ..model.casefile import builtin_case_names, load_case

    names = {getattr(e.simulation, "case_name", None) for e in acc.examples}
    names |= {getattr(b, "case_name", None) for b, _ in acc.branches}
    for n in sorted(x for x in names if x):
        if n in builtin_case_names():
            acc.notes.append(f"case '{n}' was not stored with the results; the built-in case "
                             "of that name is shown")
            return load_case(n)
    return None


def _case_sections(case, acc: _Inputs, doc: dict, modes_job=None) -> list:
    """(the case's sections, its model or None); the mode shapes from ``modes_job`` if it has them."""
    from ..model.casefile import dumps_case
    from ..model.gear_model import build_model

    sec = rs.Section("Case parameters", "case")
    modes = rs.Section("Natural frequencies and modes", "modes")
    if case is None:
        sec.blocks.append(rs.Para("No case was given or stored with the results.", note=True))
        modes.blocks.append(rs.Para("No modes without a case.", note=True))
        return [sec, modes], None
    toml = dumps_case(case)
    doc["case"] = {"name": case.name, "description": case.description, "toml": toml,
                   "tables": [{"caption": t.caption, "header": t.header, "rows": t.rows}
                              for t in rs.case_tables(case)]}
    if case.description.strip():
        sec.blocks.append(rs.Para(" ".join(case.description.split())))
    sec.blocks += rs.case_tables(case)
    sec.blocks.append(rs.Details("Case file (TOML, SI units)", toml))
    others = [c.name for c, _ in acc.cases[1:]]
    if others:
        sec.blocks.append(rs.Para("Results of other cases are included too: " + ", ".join(others)
                                  + "; the parameters above are those of the first case.", note=True))
    try:
        model = build_model(case)
    except Exception as exc:  # noqa: BLE001 - a report of a broken case still shows its table
        modes.blocks.append(rs.Para(f"No modes: the case cannot be assembled ({exc}).", note=True))
        return [sec, modes], None
    doc["modes"] = model.modal.to_dict()
    if model.condensation is not None:
        doc["condensation"] = model.condensation.to_dict()
        sec.blocks.append(rs.Para("Every result below is of the condensed model: "
                                  + model.condensation.summary() + " (the table gives the "
                                  "full model's modes)."))
    modes.blocks.append(rs.modes_table(model.modal))
    try:
        drawn = job_result(modes_job)
        modes.blocks.append(drawn if drawn is not None else rs.modes_figure(model.modal, case))
    except Exception as exc:  # noqa: BLE001
        modes.blocks.append(rs.Para(f"Mode shapes left out ({type(exc).__name__}: {exc}).", note=True))
    return [sec, modes], model


def _where(path: Path, base: Path) -> str:
    """``path`` relative to the report's folder when inside it, else absolute."""
    path = Path(path).resolve()
    try:
        return path.relative_to(base.resolve()).as_posix()
    except ValueError:
        return str(path)


def _provenance_section(acc: _Inputs, doc: dict, base: Path) -> rs.Section:
    """The files the report was built from (and what was given in memory), then the runs."""
    sec = rs.Section("Provenance", "run")
    rows = [[_where(p, base), what] for p, what in acc.files]
    rows += [["(in memory, not saved)", s.replace("in-memory ", "")] for s in acc.sources
             if s.startswith("in-memory ")]
    doc["files_read"] = [{"file": r[0], "what": r[1]} for r in rows]
    sec.blocks.append(rs.Table(["file", "what"], rows, "Files this report was built from "
                               "(paths relative to the report's folder)"))
    doc["runs"] = acc.runs
    for r in acc.runs:
        sec.blocks.append(rs.Para(f"gearbif run of case {r.get('case', '?')} with gearbif "
                                  f"{r.get('gearbif_version', '?')}, {r.get('created', '')}; "
                                  f"command: {' '.join(r.get('command_line') or []) or '—'}."))
        for caption, d, fmt in (("Timings [s, wall]", r.get("timings", {}), lambda v: rs.fmt(v, 4)),
                                ("Options", r.get("options", {}), json.dumps)):
            if d:
                sec.blocks.append(rs.Table(["", "value"], [[k, fmt(v)] for k, v in d.items()], caption))
        sec.blocks += [rs.Para(n, note=True) for n in r.get("notes", [])]
    return sec


def publish(*paths) -> None:
    """Give written files the usual permissions (0666 & ~umask; atomic writes create 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    for p in paths:
        try:
            os.chmod(p, 0o666 & ~mask)
        except OSError:
            pass


# --------------------------------------------------------------------------- rendering
CSS = """body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;max-width:1120px;margin:1.5em auto;
padding:0 1em;color:#222;line-height:1.45}h1{font-size:1.7em;margin-bottom:.2em}
h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}.meta{color:#555;font-size:.92em}
table{border-collapse:collapse;margin:.5em 0 1.2em;font-size:.88em}th,td{border:1px solid #ccc;
padding:.22em .55em;text-align:left;vertical-align:top}th{background:#f2f2f2}.tcap{font-weight:600;
margin:.8em 0 .2em}figure{margin:1em 0}img{max-width:100%;height:auto;
border:1px solid #eee}figcaption{font-size:.88em;color:#555}.note{background:#fff8e1;
border-left:4px solid #e0a800;padding:.35em .8em}pre{background:#f6f6f6;padding:.7em;overflow:auto;
font-size:.82em}nav ul{columns:2}.sw{display:inline-block;width:.85em;height:.85em;
border:1px solid #555;margin-right:.35em;vertical-align:-.1em}"""


def _cell_html(c) -> str:
    if isinstance(c, tuple):
        text, colour = c
        return f'<span class="sw" style="background:{html.escape(colour)}"></span>{html.escape(str(text))}'
    return html.escape(str(c))


def _render_html(title: str, meta: str, sections: list) -> str:
    e = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>{e(title)}</title>", f"<style>{CSS}</style></head><body>",
           f"<h1>{e(title)}</h1>"]
    nav = ["<nav><ul>"] + [f'<li><a href="#{e(s.anchor)}">{e(s.title)}</a></li>'
                           for s in sections] + ["</ul></nav>", f'<p class="meta">{e(meta)}</p>']
    for k, s in enumerate(sections):
        if k == 1:
            out += nav      # the answer first, then the contents and the details
        out.append(f'<section id="{e(s.anchor)}"><h2>{e(s.title)}</h2>')
        for b in s.blocks:
            if isinstance(b, rs.Para):
                out.append(f'<p class="note">{e(b.text)}</p>' if b.note else f"<p>{e(b.text)}</p>")
            elif isinstance(b, rs.Table):
                out.append((f'<p class="tcap">{e(b.caption)}</p>' if b.caption else "") + "<table>")
                out.append("<tr>" + "".join(f"<th>{e(str(h))}</th>" for h in b.header) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{_cell_html(c)}</td>" for c in r) + "</tr>" for r in b.rows]
                out.append("</table>")
            elif isinstance(b, rs.Fig):
                data = base64.b64encode(b.png).decode("ascii")
                out.append(f'<figure><img src="data:image/png;base64,{data}" alt="{e(b.caption)}" '
                           f'width="{b.width}" height="{b.height}"><figcaption>{e(b.caption)}'
                           "</figcaption></figure>")
            elif isinstance(b, rs.Details):
                out.append(f"<details><summary>{e(b.summary)}</summary><pre>{e(b.text)}</pre></details>")
        out.append("</section>")
    if len(sections) < 2:
        out += nav
    out.append("</body></html>")
    return "\n".join(out) + "\n"


_MD_SPECIAL = re.compile(r"([\\`*_\[\]|#])")


def _md(text) -> str:
    """Plain text for Markdown: HTML-escaped (no raw HTML gets through) and punctuation escaped."""
    return _MD_SPECIAL.sub(r"\\\1", html.escape(" ".join(str(text).split()), quote=False))


def _render_md(title: str, meta: str, sections: list, asset_dir: Path) -> tuple[str, list]:
    out, files = [f"# {_md(title)}", "", f"*{_md(meta)}*", ""], []
    for s in sections:
        out += [f"## {_md(s.title)}", ""]
        for b in s.blocks:
            if isinstance(b, rs.Para):
                out += [f"> **Note:** {_md(b.text)}" if b.note else _md(b.text), ""]
            elif isinstance(b, rs.Table):
                cell = lambda c: _md(c[0] if isinstance(c, tuple) else c)  # noqa: E731
                out += ([f"**{_md(b.caption)}**", ""] if b.caption else []) + [
                    "| " + " | ".join(_md(h) for h in b.header) + " |",
                    "|" + "---|" * len(b.header)] + [
                    "| " + " | ".join(cell(c) for c in r) + " |" for r in b.rows] + [""]
            elif isinstance(b, rs.Fig):
                name = figure_stem(len(files) + 1, b) + ".png"
                files.append((asset_dir / name, b.png))
                out += [f"![{_md(b.caption)}]({asset_dir.name}/{name})", "", f"*{_md(b.caption)}*", ""]
            elif isinstance(b, rs.Details):  # an HTML <pre> block: escaped, blank lines allowed
                out += [f"<details><summary>{html.escape(b.summary)}</summary>", "",
                        f"<pre>{html.escape(b.text.rstrip())}</pre>", "</details>", ""]
    return "\n".join(out) + "\n", files


# --------------------------------------------------------------------------- the report
def build_report(results, out_path, fmt: str = "html", title: str | None = None,
                 figure_dir=None, executor=None, drawn=None) -> ReportResult:
    """Write one analysis report of ``results`` to ``out_path`` (+ JSON beside it).

    Parameters
    ----------
    results : list
        Result objects or paths (module docstring); a single item is accepted too.
    out_path : path
        The report file (``report.html`` / ``report.md``); its folder must exist.
    fmt : {"html", "md"}
        HTML: one self-contained file, figures as base64 PNG ``<img>``. Markdown:
        the PNGs go to the folder ``<stem>_files`` beside the file.
    title : str, optional
        Default "gearbif report: <case name>".
    figure_dir : path, optional
        Also write every figure there as ``NN_<name>.png`` with the data drawn
        beside it as ``NN_<name>.npz`` (:func:`~gearbif.plotting.report_sections.figure_data`);
        created if missing.
    executor : concurrent.futures.Executor, optional
        Draw the figures of each example (about half the drawing of a ``gearbif
        run`` report) and the contact section there, e.g. in worker processes,
        while this process draws the others; the report is the same (drawn here
        if that fails).
    drawn : dict, optional
        Example figures whose drawing started earlier (:func:`draw_examples_ahead`),
        ``{(source, label): future}``: taken for the shown example of that source
        and label instead of drawing it again (drawn here if the future failed).

    Returns
    -------
    ReportResult
        Paths written, figure count, section titles and the notes about left-out pieces.
    """
    from ..io import atomic_write

    if fmt not in FORMATS:
        raise CaseError(f"format: must be 'html' or 'md', got {fmt!r}")
    out = Path(out_path)
    if not out.parent.is_dir():
        raise CaseError(f"{out}: folder '{out.parent}' does not exist")
    json_path = out.with_suffix(".json")
    if json_path == out:
        raise CaseError(f"{out}: the report must not be a .json file (the JSON goes beside it)")
    items = results if isinstance(results, (list, tuple)) else [results]
    if not items:
        raise CaseError("results: nothing to report")
    acc = _Inputs()
    for item in items:
        acc.sources.append(os.fspath(item) if isinstance(item, (str, os.PathLike))
                           else f"in-memory {type(item).__name__}")
        _collect(acc, item)
    case = _primary_case(acc)
    title = title or f"gearbif report: {case.name if case else 'results'}"
    created = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    doc = {"format": REPORT_FORMAT, "format_version": 1, "title": title, "created": created,
           "gearbif_version": __version__, "inputs": acc.sources}
    special: list = []
    example_jobs, contact_job = {}, None
    if drawn or executor is not None:
        from .report_examples import shown_examples

        for i, label in shown_examples(acc.examples):   # the costliest figures first
            ex = acc.examples[i]
            if not ex.simulation.success:
                continue
            job = (drawn or {}).get((ex.source, label))     # drawn ahead (draw_examples_ahead)
            if job is None and executor is not None:
                job = executor.submit(example_part, ex.simulation, label, case)
            if job is not None:
                example_jobs[i] = job
    modes_job = sweeps_job = maps_job = None
    if executor is not None:     # then the other sections with figures, largest first
        # (this process asks for the last ones first: any not started by then it draws itself)
        if acc.sweeps or acc.branches:
            contact_job = executor.submit(contact_part, acc.sweeps, acc.branches, case)
        if acc.sweeps:
            sweeps_job = executor.submit(sweeps_part, acc.sweeps, case)
        if acc.maps:
            maps_job = executor.submit(maps_part, acc.maps, acc.curves)
        if case is not None:
            modes_job = executor.submit(modes_part, case)
    details, model = _case_sections(case, acc, doc, modes_job)
    from .report_contact import contact_section
    from .report_examples import examples_section
    from .report_maps import maps_section
    from .report_summary import summary_section
    from .report_sweeps import sweeps_section

    part = job_result(maps_job)
    if part is None:
        maps = maps_section(acc.maps, doc, acc.curves)
    else:
        maps, maps_doc = part
        doc.update(maps_doc)
    branches_special: list = []        # (the sweeps' special points come first)
    branches = rs.branches_section(acc.branches, acc.sweeps, doc, branches_special)
    part = job_result(sweeps_job)
    if part is None:
        sweeps = sweeps_section(acc.sweeps, model, doc, special)
    else:
        sweeps, sweeps_doc, sweeps_special = part
        doc.update(sweeps_doc)
        special += sweeps_special
    special += branches_special
    contact = job_result(contact_job)
    if contact is None:
        contact = contact_section(acc.sweeps, acc.branches, model, doc)
    else:
        contact, part = contact
        doc.update(part)
    figures = {i: r for i, job in example_jobs.items() if (r := job_result(job)) is not None}
    examples = examples_section(acc.examples, model, doc, figures)
    results = [s for s in (sweeps, contact, maps, branches, rs.special_section(special), examples)
               if s is not None]
    # the answer first (regimes, special points, jumps), then the results, then the case
    sections = [summary_section(acc.sweeps, acc.maps, special, case, doc)] + results + details
    sections.append(_provenance_section(acc, doc, out.parent))
    missing = [name for name, have in (("sweeps", acc.sweeps), ("maps", acc.maps),
                                       ("continuation branches", acc.branches),
                                       ("example simulations", acc.examples)) if not have]
    if missing:
        acc.notes.append("Not in this report (no such results given): " + ", ".join(missing) + ".")
    notes = acc.notes + [b.text for s in sections for b in s.blocks if isinstance(b, rs.Para) and b.note]
    if acc.notes:
        sections.append(rs.Section("Notes", "notes", [rs.Para(n, note=True) for n in acc.notes]))
    doc["special_points"], doc["notes"] = special, notes
    doc["sections"] = [s.title for s in sections]
    meta = (f"Generated {created} by gearbif {__version__} from "
            f"{', '.join(os.path.basename(s) or s for s in acc.sources)}.")
    asset_dir = None
    if fmt == "html":
        atomic_write(out, _render_html(title, meta, sections).encode("utf-8"))
    else:
        asset_dir = out.with_name(out.stem + "_files")
        asset_dir.mkdir(exist_ok=True)
        text, files = _render_md(title, meta, sections, asset_dir)
        for path, data in files:
            atomic_write(path, data)
        atomic_write(out, text.encode("utf-8"))
    atomic_write(json_path, (json.dumps(jsonable(doc), indent=1, allow_nan=False) + "\n").encode("utf-8"))
    figures = [b for s in sections for b in s.blocks if isinstance(b, rs.Fig)]
    written = write_figures(figures, figure_dir) if figure_dir is not None else []
    publish(out, json_path, *([] if asset_dir is None else asset_dir.iterdir()), *written)
    return ReportResult(str(out), str(json_path), fmt, len(figures), tuple(s.title for s in sections),
                        tuple(notes), "ok", None if asset_dir is None else str(asset_dir),
                        tuple(str(p) for p in written))
