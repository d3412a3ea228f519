"""The report of a quick ``gearbif run``: the answer first, every figure a labelled file with data.

One small run (the 4-DOF rotational case, small budgets) is built once for the
module. The browser check needs ``/usr/bin/chromium`` (Debian package
``chromium``); without it the test fails, it does not skip.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from gearbif.io import load_result
from gearbif.sweeps.verdicts import verdict_label

from test_report import _chromium, _tags  # noqa: E402  (same folder: the browser helpers)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from gearbif.pipeline import RunOptions, run_analysis

    opts = RunOptions(band=(1400.0, 2600.0), points=7, transient_periods=40, max_periods=400,
                      record_periods=20, map_points=3, map_torque_factors=(0.5, 1.0),
                      map_transient_periods=30, map_max_periods=300, map_record_periods=10,
                      continuation_steps=6, max_examples=3)
    out = tmp_path_factory.mktemp("quick") / "run"
    res = run_analysis("masoumi2015-rotational", out, workers=1, options=opts, progress=False)
    return res, out


def _labels_found(out: Path) -> set:
    """The verdict labels of every sweep and map point, read from the saved results."""
    from gearbif.maps import read_map

    points = load_result(out / "sweep.npz").points() + read_map(out / "map").points
    return {verdict_label(p["verdict"]) for p in points if p["status"] == "ok"}


PROBE = """<script>
window.addEventListener("load", function () {
  var first = document.body.querySelector("section, table, figure, img, nav");
  var sec = document.querySelector("section");
  var table = document.querySelector("table");
  var rect = table.getBoundingClientRect();
  document.body.setAttribute("data-first", first.tagName + "#" + (first.id || ""));
  document.body.setAttribute("data-first-table-section", table.closest("section").id);
  document.body.setAttribute("data-table-top", String(rect.top));
  document.body.setAttribute("data-window", String(window.innerHeight));
  var cells = [];
  var rows = table.querySelectorAll("tr");
  for (var i = 1; i < rows.length; i++) { cells.push(rows[i].cells[0].textContent.trim()); }
  document.body.setAttribute("data-regimes", JSON.stringify(cells));
  document.body.setAttribute("data-done", "1");
});
</script>"""


def test_summary_table_is_the_first_thing_and_lists_the_regimes(run, tmp_path):
    res, out = run
    text = Path(res.report).read_text(encoding="utf-8")
    probe = tmp_path / "probe.html"       # a copy with a probe script; the report has none
    probe.write_text(text.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    done = _chromium(f"--user-data-dir={tmp_path / 'ud'}", "--window-size=1200,900",
                     "--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    assert done.returncode == 0, done.stderr[-2000:]
    body = dict(next(a for t, a in _tags(done.stdout) if t == "body"))
    assert body.get("data-done") == "1", "the page did not finish loading"
    # the first block after the title is the summary section, its table the first table
    assert body["data-first"] == "SECTION#summary"
    assert body["data-first-table-section"] == "summary"
    assert 0 <= float(body["data-table-top"]) < float(body["data-window"])  # on the first screen
    found = _labels_found(out)
    assert found
    assert set(json.loads(body["data-regimes"])) == found


def _axes(npz) -> list:
    return json.loads(str(npz["axes"]))


def _inside(npz, ax) -> list:
    """Per data series of ``ax``: the (x, y) points inside the axes' limits."""
    (x0, x1), (y0, y1) = sorted(ax["xlim"]), sorted(ax["ylim"])
    out = []
    for s in ax["series"]:
        if not s["data_coordinates"]:
            continue
        k = s["key"]
        if s["kind"] in ("line", "mesh", "bars"):
            x, y = np.ravel(npz[k + "_x"]), np.ravel(npz[k + "_y"])
        else:
            x, y = npz[k][:, 0], npz[k][:, 1]
        ok = np.isfinite(x) & np.isfinite(y) & (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        out.append((x[ok], y[ok]))
    return out


def test_every_figure_is_a_file_with_labelled_axes_and_data(run):
    res, out = run
    doc = json.loads((out / "run.json").read_text())
    figures = doc["files"]["figures"]
    pngs = [f for f in figures if f.endswith(".png")]
    imgs = [a for t, a in _tags(Path(res.report).read_text(encoding="utf-8")) if t == "img"]
    assert len(pngs) == len(figures) // 2 == len(imgs) >= 5     # every figure of the report
    for png in pngs:
        assert (out / png).read_bytes()[:8] == PNG_MAGIC
        npz = np.load(out / png.replace(".png", ".npz"))
        assert str(npz["caption"])
        axes = [a for a in _axes(npz) if not a["colorbar"]]
        assert axes, png
        for ax in axes:
            where = f"{png} axes {ax['index']} ({ax['title']!r})"
            assert ax["xlabel"].strip() and ax["ylabel"].strip(), where
            assert not ax["cut_off"], f"{where}: {ax['cut_off']} cut off at the figure's edge"
            series = _inside(npz, ax)
            xs = np.concatenate([x for x, _ in series] + [np.empty(0)])
            ys = np.concatenate([y for _, y in series] + [np.empty(0)])
            assert xs.size >= 2, f"{where}: no data within the axes"
            # more than noise: the drawn data spread over the axes in both directions
            (x0, x1), (y0, y1) = sorted(ax["xlim"]), sorted(ax["ylim"])
            assert np.ptp(xs) > 0.05 * (x1 - x0), f"{where}: data span {np.ptp(xs):.3g} in x"
            assert np.ptp(ys) > 0.05 * (y1 - y0), f"{where}: data span {np.ptp(ys):.3g} in y"


def test_provenance_lists_the_saved_files(run):
    res, out = run
    doc = json.loads((out / "report.json").read_text())
    read = {f["file"] for f in doc["files_read"]}
    listed = json.loads((out / "run.json").read_text())["files"]
    expected = {"run.json", listed["sweep"], listed["map"], listed["branch"]}
    expected |= {e["file"] for e in listed["examples"]}
    assert expected == read
    assert not any(re.match(r"\(in memory", f) for f in read)


def test_cli_report_writes_the_figures_of_a_run_folder(run, tmp_path, capsys):
    from gearbif.cli.main import main

    res, out = run
    assert main(["report", str(out), "--out", str(tmp_path / "r.html"),
                 "--figures", str(tmp_path / "figs")]) == 0
    imgs = [a for t, a in _tags((tmp_path / "r.html").read_text(encoding="utf-8")) if t == "img"]
    pngs = sorted(p.name for p in (tmp_path / "figs").glob("*.png"))
    assert len(pngs) == len(imgs) and pngs == sorted(Path(f).name for f in json.loads(
        (out / "run.json").read_text())["files"]["figures"] if f.endswith(".png"))
    assert all((tmp_path / "figs" / p.replace(".png", ".npz")).exists() for p in pngs)
    capsys.readouterr()
    assert main(["report", str(out), "--out", str(tmp_path / "s.html"),
                 "--figures", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gearbif: error: --figures:") and err.count("\n") == 1


@pytest.mark.parametrize("draw_unstarted_here", [False, True])
def test_examples_drawn_in_a_worker_process_give_the_same_report(run, tmp_path, monkeypatch,
                                                                 draw_unstarted_here):
    """build_report(executor=...) draws the examples' figures, the contact, sweep and map
    sections and the mode shapes in other processes (gearbif run does, on its workers; here,
    with DRAW_UNSTARTED_HERE off, they may not be drawn in this one; with it on, the parts no
    worker has started yet when they are needed are drawn here): the same report, figures and
    JSON as the run's own, drawn in one process."""
    import concurrent.futures as cf
    import multiprocessing

    import gearbif.plotting.report_parts as report_parts
    import gearbif.plotting.report_contact as report_contact
    import gearbif.plotting.report_examples as report_examples
    import gearbif.plotting.report_maps as report_maps
    import gearbif.plotting.report_sections as report_sections
    import gearbif.plotting.report_sweeps as report_sweeps
    from gearbif.plotting.report import build_report

    def not_here(*args):
        raise AssertionError("a section was drawn in the main process")

    res, out = run        # its report was drawn in one process (workers=1)
    assert (out / "map").is_dir() and json.loads((out / "run.json").read_text())["files"]["sweep"]
    monkeypatch.setattr(report_parts, "DRAW_UNSTARTED_HERE", draw_unstarted_here)
    if not draw_unstarted_here:
        monkeypatch.setattr(report_examples, "example_figures", not_here)
        monkeypatch.setattr(report_contact, "contact_section", not_here)
        monkeypatch.setattr(report_sweeps, "sweeps_section", not_here)
        monkeypatch.setattr(report_maps, "maps_section", not_here)
        monkeypatch.setattr(report_sections, "modes_figure", not_here)
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        there = build_report([out], tmp_path / "there.html", figure_dir=tmp_path / "there",
                             title=f"gearbif analysis of {res.summary['case']}", executor=ex)
    # (not compared: when and where each report was written, and the run manifest, which
    # the run completed after its report)
    strip = lambda p: {k: v for k, v in json.loads(Path(p).read_text()).items()   # noqa: E731
                       if k not in ("created", "inputs", "files_read", "runs")}
    assert strip(there.json_path) == strip(out / "report.json")
    assert "examples" in strip(there.json_path) and "branch_contact" in strip(there.json_path)
    names = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert names and names == sorted(p.name for p in (tmp_path / "there").glob("*.png"))
    for name in names:
        assert (tmp_path / "there" / name).read_bytes() == (out / "figures" / name).read_bytes()


def test_examples_drawn_ahead_by_the_run_are_taken_by_the_report(run, tmp_path, monkeypatch):
    """gearbif run starts the examples' figures while its continuation runs
    (pipeline_examples.draw_examples_ahead, from the saved example files): build_report(drawn=...)
    takes them instead of drawing them (here they may not be drawn in this process) and
    gives the run's report; a figure drawn for another source or label is not taken."""
    import concurrent.futures as cf
    import multiprocessing

    import gearbif.plotting.report_examples as report_examples
    from gearbif.pipeline_examples import draw_examples_ahead
    from gearbif.plotting.report import build_report

    res, out = run
    doc = json.loads((out / "run.json").read_text())
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        drawn = draw_examples_ahead(doc["files"]["examples"], doc["case_toml"], out, ex)
        assert drawn and all(src.startswith("examples/") for src, _ in drawn)
        for job in drawn.values():
            job.result()
    stray = {(src + " (elsewhere)", label): job for (src, label), job in drawn.items()}

    def not_here(*args):
        raise AssertionError("an example was drawn in the main process")

    strip = lambda p: {k: v for k, v in json.loads(Path(p).read_text()).items()   # noqa: E731
                       if k not in ("created", "inputs", "files_read", "runs")}
    title = f"gearbif analysis of {res.summary['case']}"
    again = build_report([out], tmp_path / "stray.html", figure_dir=tmp_path / "stray",
                         title=title, drawn=stray)            # not taken: drawn here
    monkeypatch.setattr(report_examples, "example_figures", not_here)
    there = build_report([out], tmp_path / "there.html", figure_dir=tmp_path / "there",
                         title=title, drawn=drawn)
    for rep, folder in ((there, "there"), (again, "stray")):
        assert strip(rep.json_path) == strip(out / "report.json")
        names = sorted(p.name for p in (out / "figures").glob("*.png"))
        assert names == sorted(p.name for p in (tmp_path / folder).glob("*.png"))
        for name in names:
            assert (tmp_path / folder / name).read_bytes() == (out / "figures" / name).read_bytes()
