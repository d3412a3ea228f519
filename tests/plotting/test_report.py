"""The analysis report: self-contained HTML, escaping, JSON beside it, and rendering in Chromium.

The browser checks need ``/usr/bin/chromium`` (Debian package ``chromium``:
``apt-get update && apt-get install -y chromium``); without it they fail, they
do not skip.
"""

from __future__ import annotations

import base64
import html
import json
import os
import re
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from gearbif import SimulationOptions, build_model, load_case, simulate
from gearbif.cli.main import main
from gearbif.io import save_result
from gearbif.plotting.report import build_report
from gearbif.sweeps import frequency_sweep

CHROMIUM = "/usr/bin/chromium"
INSTALL = "apt-get update && apt-get install -y chromium"
EVIL = '<script>alert("x")</script> & <b>co</b>'
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class _Tags(HTMLParser):
    """Every start tag with its attributes."""

    def __init__(self):
        super().__init__()
        self.tags = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def _tags(text: str) -> list:
    p = _Tags()
    p.feed(text)
    return p.tags


@pytest.fixture(scope="module")
def results():
    """A short simulation and a small up/down sweep of a case with a hostile name."""
    case = load_case("masoumi2015-rotational").with_(name=EVIL, description=f"desc {EVIL}")
    sim = simulate(case, 2000.0, options=SimulationOptions(transient_periods=60, periods=30,
                                                           samples_per_period=40))
    sweep = frequency_sweep(case, 1500.0, 2500.0, 4, "both", progress=False, workers=1,
                            options=SimulationOptions(transient_periods=30, periods=12,
                                                      samples_per_period=20))
    return case, sim, sweep


@pytest.fixture(scope="module")
def report(results, tmp_path_factory):
    case, sim, sweep = results
    folder = tmp_path_factory.mktemp("report")
    rep = build_report([case, sweep, sim], folder / "report.html", title=f"Report of {EVIL}")
    return rep, Path(rep.path).read_text(encoding="utf-8")


def test_html_is_self_contained(report):
    rep, text = report
    tags = _tags(text)
    imgs = [a for t, a in tags if t == "img"]
    # modes, sweep, one example (time history etc.) and its bearing force orbits
    assert len(imgs) == rep.figures >= 3
    for a in imgs:
        assert a["src"].startswith("data:image/png;base64,")
        png = base64.b64decode(a["src"].split(",", 1)[1], validate=True)
        assert png[:8] == PNG_MAGIC
        assert (int(a["width"]), int(a["height"])) == (int.from_bytes(png[16:20], "big"),
                                                       int.from_bytes(png[20:24], "big"))
    assert not [t for t, _ in tags if t in ("script", "link", "iframe", "object", "embed")]
    for t, a in tags:
        for k, v in a.items():
            if k in ("src", "href", "data", "srcset"):
                assert not re.match(r"\s*(https?:)?//", v or ""), (t, k, v)
                assert k != "src" or v.startswith("data:"), (t, v)
    assert not re.search(r"(src|href)\s*=\s*[\"']?\s*(https?:)?//", text, re.I)


def test_user_strings_are_escaped(report, results, tmp_path):
    rep, text = report
    assert EVIL not in text and "<script>" not in text
    assert html.escape(EVIL) in text               # case name and title, escaped
    assert f"desc {html.escape(EVIL)}" in text     # description
    md = build_report(list(results), tmp_path / "r.md", fmt="md", title=EVIL)
    mtext = Path(md.path).read_text(encoding="utf-8")
    assert "<script>" not in mtext and "<b>" not in mtext
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", mtext)
    assert len(links) == md.figures >= 3
    for link in links:
        assert (tmp_path / link).read_bytes()[:8] == PNG_MAGIC
        assert Path(link).parent.name == "r_files"


def test_numbers_beside_as_json(report, results):
    rep, _ = report
    case, sim, sweep = results
    doc = json.loads(Path(rep.json_path).read_text(encoding="utf-8"),
                     parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    assert Path(rep.json_path) == Path(rep.path).with_suffix(".json")
    assert doc["case"]["name"] == EVIL
    assert [m["frequency_hz"] for m in doc["modes"]["modes"]] == pytest.approx(
        [g.frequency_hz for g in build_model(case).modal.groups])
    (s,) = doc["sweeps"]
    rms = [p["rms"] for p in s["points"]]
    assert rms == pytest.approx(np.concatenate([b.rms for b in sweep.branches]).tolist())
    # a plain sweep and a plain simulation carry no regime, and the report invents none
    assert s["verdict_options"] is None and all("verdict" not in p for p in s["points"])
    (ex,) = doc["examples"]
    assert ex["summary"]["rms"] == pytest.approx(sim.rms("sun.u"))
    assert ex["shown"] and ex["verdict"] is None


def _chromium(*args, timeout=45):
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"headless Chromium is required for the report tests and {CHROMIUM} is "
                    f"missing: install it with `{INSTALL}`")
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                           "--no-first-run", "--disable-background-networking",
                           "--disable-component-update", "--disable-sync", "--hide-scrollbars",
                           "--enable-logging=stderr", "--v=0", *args],
                          capture_output=True, text=True, timeout=timeout)


PROBE = """<script>
window.__errors = [];
window.addEventListener("error", function (e) { window.__errors.push(String(e.message || e.type)); }, true);
window.addEventListener("load", function () {
  var imgs = document.images;
  for (var i = 0; i < imgs.length; i++) {
    imgs[i].setAttribute("data-natural", imgs[i].naturalWidth + "x" + imgs[i].naturalHeight);
    imgs[i].setAttribute("data-shown", imgs[i].getBoundingClientRect().width > 0 ? "1" : "0");
  }
  document.body.setAttribute("data-images", String(imgs.length));
  document.body.setAttribute("data-errors", window.__errors.join("|"));
  document.body.setAttribute("data-done", "1");
});
</script>"""


def test_renders_in_headless_chromium(report, tmp_path):
    """The images decode in the browser to their PNG size, no errors, and the page is not blank."""
    rep, text = report
    probe = tmp_path / "probe.html"      # a copy with a probe script; the report has none
    probe.write_text(text.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    run = _chromium(f"--user-data-dir={tmp_path / 'ud1'}", "--virtual-time-budget=10000",
                    "--dump-dom", probe.as_uri())
    assert run.returncode == 0, run.stderr[-2000:]
    dom = run.stdout
    body = dict(next(a for t, a in _tags(dom) if t == "body"))
    assert body.get("data-done") == "1", "the page did not finish loading"
    assert body.get("data-errors") == ""
    imgs = [a for t, a in _tags(dom) if t == "img"]
    assert len(imgs) == int(body["data-images"]) == rep.figures
    for a in imgs:
        assert a["data-natural"] == f"{a['width']}x{a['height']}" and a["width"] != "0"
        assert a["data-shown"] == "1"
    assert not re.search(r"Uncaught|Failed to load resource|Not allowed to load", run.stderr)

    shot = tmp_path / "shot.png"
    run = _chromium(f"--user-data-dir={tmp_path / 'ud2'}", "--window-size=1200,2400",
                    f"--screenshot={shot}", Path(rep.path).as_uri())
    assert run.returncode == 0 and shot.exists(), run.stderr[-2000:]
    from matplotlib.image import imread

    img = imread(shot)[..., :3]
    assert img.shape[:2] == (2400, 1200)
    ink = np.any(img < 0.9, axis=2)
    assert ink.mean() > 0.03                    # text, tables and figures, not a blank page
    colourful = np.ptp(img, axis=2) > 0.25      # coloured pixels: plots and swatches
    assert colourful.mean() > 0.002


def test_cli_report(results, tmp_path, capsys):
    case, sim, sweep = results
    save_result(sim, tmp_path / "sim.npz", case=case)
    save_result(sweep, tmp_path / "sweep.npz")
    out = tmp_path / "rep.html"
    assert main(["report", str(tmp_path / "sim.npz"), str(tmp_path / "sweep.npz"),
                 "--out", str(out), "--title", "T"]) == 0
    assert html.escape(EVIL) in out.read_text(encoding="utf-8")
    assert (tmp_path / "rep.json").exists()
    capsys.readouterr()
    for bad in ([str(tmp_path / "missing.npz")], [str(tmp_path / "rep.json")],
                [str(tmp_path / "sim.npz"), "--out", str(tmp_path / "no" / "r.html")]):
        args = bad if "--out" in bad else bad + ["--out", str(tmp_path / "x.html")]
        assert main(["report", *args]) == 2
        err = capsys.readouterr().err
        assert err.startswith("gearbif: error:") and err.count("\n") == 1, err


def test_run_pipeline_tiny(tmp_path):
    """run_analysis end to end on the 4-DOF case with tiny settings; the run folder reports again.

    The examples are the recorded responses of the sweep points' verdicts, kept by the sweep;
    after a resumed sweep they are computed again from the same start: the identical verdict
    and response."""
    from gearbif.io import load_result
    from gearbif.pipeline import RunOptions, run_analysis

    opts = RunOptions(band=(1600.0, 2400.0), points=5, transient_periods=40, max_periods=500,
                      record_periods=20, map_points=3, map_torque_factors=(1.0,),
                      map_transient_periods=30, map_max_periods=300, map_record_periods=10,
                      continuation_steps=3, max_examples=2)
    res = run_analysis("masoumi2015-rotational", tmp_path / "run", workers=1, options=opts,
                       progress=False)
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["gearbif_version"] and "masoumi2015-rotational" in run["case_toml"]
    assert run["options"]["points"] == 5 and res.files["sweep"] == "sweep.npz"
    for key in ("modes", "sweep", "map", "branch"):
        assert (tmp_path / "run" / res.files[key]).exists(), key
    assert 1 <= len(res.files["examples"]) <= 2 and not res.notes
    sweep = load_result(tmp_path / "run" / "sweep.npz")
    assert sweep.verdict_options == opts.verdict_options()
    for ex in run["files"]["examples"]:
        _, direction, _, i = ex["selected_from"]["point"].split()
        assert ex["verdict"] == sweep.branch(direction).verdicts[int(i)]
        assert not ex["computed_again"]      # the sweep's own recorded response
        sim = load_result(tmp_path / "run" / ex["file"])
        assert np.array_equal(sim.final_q, sweep.branch(direction).final_q[int(i)])
    first_q = {ex["file"]: load_result(tmp_path / "run" / ex["file"]).q
               for ex in run["files"]["examples"]}
    # run again into the folder: sweep and map are resumed, and the examples, whose responses
    # a resumed sweep does not hold, are computed again from their start states: identical
    again_run = run_analysis("masoumi2015-rotational", tmp_path / "run", workers=1,
                             options=opts, progress=False)
    assert not again_run.notes
    for ex, ex2 in zip(run["files"]["examples"], again_run.files["examples"], strict=True):
        assert ex2["computed_again"] and ex2["verdict"] == ex["verdict"]
        assert ex2["file"] == ex["file"]
        # the same response, bit for bit
        assert np.array_equal(load_result(tmp_path / "run" / ex["file"]).q, first_q[ex["file"]])
    digest = run["summary"]["sweep_verdicts"]
    assert sum(digest["counts"].values()) == 10 and sum(run["summary"]["map"]["counts"].values()) == 6
    again = build_report([tmp_path / "run"], tmp_path / "again.html")
    first = json.loads(Path(res.report).with_suffix(".json").read_text())
    assert list(again.sections) == first["sections"]
    assert {"Speed × torque map", "Continuation and bifurcations",
            "Regimes and example responses"} <= set(again.sections)


def _text(path) -> str:
    t = re.sub(r"<[^>]+>", " ", Path(path).read_text(encoding="utf-8"))
    return html.unescape(re.sub(r"\s+", " ", t))


@pytest.fixture(scope="module")
def unresolved_maps(tmp_path_factory):
    """Two real maps with budgets too small to decide: undetermined and not settled points.

    Translational case without shooting, evidence budget 100 periods: lambda_1 cannot be
    estimated yet (undetermined); rotational case without shooting and no evidence budget: the samples
    of a 40-period probe do not pass the drift check (not settled)."""
    from gearbif.analysis.verdict import VerdictOptions
    from gearbif.maps import MapGrid, MapOptions, compute_map

    out = tmp_path_factory.mktemp("unresolved")
    case = load_case("masoumi2015-translational")
    grid = MapGrid.from_specs(case, torque="1130", mesh_frequency="4000:5000:2")
    und = compute_map(case, grid, MapOptions(verdict=VerdictOptions(
        max_periods=100, shooting=False, record_periods=10, samples_per_period=40)), out / "u",
        workers=0,
        progress=False)
    rot = load_case("masoumi2015-rotational")
    grid = MapGrid.from_specs(rot, torque="1130", mesh_frequency="1700:1900:2")
    ns = compute_map(rot, grid, MapOptions(verdict=VerdictOptions(
        transient_periods=0, probe_periods=40, block_periods=50, max_periods=0, shooting=False,
        record_periods=5,
        samples_per_period=20)), out / "n", workers=0, progress=False)
    return und, ns


def test_undetermined_points_are_in_the_map_legend_and_explained_in_the_report(unresolved_maps,
                                                                                tmp_path):
    from gearbif.plotting.report_maps import map_figures
    from gearbif.plotting.report_regimes import REGIME_HATCHES, regime_colour
    from gearbif.sweeps.verdicts import verdict_label

    und, ns = unresolved_maps
    assert {p["regime"] for p in und.points} == {"undetermined"}
    assert {p["regime"] for p in ns.points} == {"not_settled"}
    assert "undetermined" in map_figures(und, "u")[0].legend
    assert "not settled" in map_figures(ns, "n")[0].legend
    assert regime_colour(("undetermined", None)) != regime_colour(("not_settled", None))
    assert set(REGIME_HATCHES) == {"undetermined", "not_settled"}
    rep = build_report([und, ns], tmp_path / "r.html")
    text = _text(rep.path)
    for p in und.points + ns.points:     # every point listed with the reason its verdict gives
        row = (f"{verdict_label(p['verdict'])} {p['direction']} {p['mesh_frequency_hz']:g} "
               f"{p['torque']:g} {p['verdict']['budget']['evidence_periods']} "
               f"{' '.join(p['verdict']['reasons'])}")
        assert row in text, row
    doc = json.loads(Path(rep.json_path).read_text())
    assert [m["points"][0]["verdict"]["reasons"] for m in doc["maps"]] == [
        und.points[0]["verdict"]["reasons"], ns.points[0]["verdict"]["reasons"]]


def test_the_report_never_classifies(unresolved_maps, tmp_path, monkeypatch):
    """Building a report runs no verdict, no classifier: every regime shown is stored."""
    import gearbif.analysis.verdict as verdict

    def must_not_run(*a, **k):
        raise AssertionError("the report computed a verdict")

    for name in ("classify_operating_point", "assess", "decide"):
        monkeypatch.setattr(verdict, name, must_not_run)
    build_report(list(unresolved_maps), tmp_path / "r.html")


def test_coexisting_attractors_are_listed_with_their_own_evidence(tmp_path):
    from gearbif.analysis.verdict import VerdictOptions

    sweep = frequency_sweep("masoumi2015-rotational", 1650.0, 1900.0, 3, "both", progress=False,
                            verdict=VerdictOptions(transient_periods=100, record_periods=20))
    merged = sweep.coexisting_attractors()
    assert merged and all(c["coexisting"] for c in merged)
    rep = build_report([sweep], tmp_path / "r.html")
    text = _text(rep.path)
    assert "coexisting attractors and disagreeing chains" in text
    for c in merged:
        for a in c["attractors"]:
            assert f"{c['mesh_frequency_hz']:.6g} {c['torque']:.6g} coexisting {a['directions'][0]} " \
                   f"{a['label']}" in text
            assert " ".join(a["reasons"]) in text
    doc = json.loads(Path(rep.json_path).read_text())
    assert doc["sweeps"][0]["coexisting_attractors"] == merged


def test_one_colour_per_regime_key():
    from gearbif.plotting.report_regimes import ORDER, regime_colour

    keys = [("periodic", k) for k in range(1, 6)] + [(r, None) for r in ORDER if r != "periodic"]
    colours = [regime_colour(k) for k in keys]
    assert len(set(colours)) == len(colours)          # period 1 and period 2 included
    assert regime_colour(("periodic", 9)) == regime_colour(("periodic", 5))
