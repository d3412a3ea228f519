"""Every option of every command has help; numeric options say their unit (or what they count)
and every default is stated; the map's documented defaults are those of MapOptions."""

from __future__ import annotations

import argparse
import re

import pytest

from gearbif.cli.main import build_parser

PHYSICAL_UNITS = ("[Hz]", "[N m]", "[rpm]", "[m]", "[s]", "[1/s]")
DIMENSIONLESS = ("dimensionless",)
COUNTS = ("mesh periods", "steps", "points", "processes", "samples", "exponents", "mode shapes",
          "period doublings")
"""What an integer option may count (its help must name one)."""


def _leaves(parser: argparse.ArgumentParser, name: str = "gearbif"):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, subparser in action.choices.items():
                yield from _leaves(subparser, f"{name} {sub}")


def _options():
    for name, parser in _leaves(build_parser()):
        formatter = parser._get_formatter()
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            flag = "/".join(action.option_strings) or action.dest
            text = formatter._expand_help(action) if action.help else ""
            yield f"{name} {flag}", action, text


OPTIONS = list(_options())


def test_the_walk_sees_every_command():
    names = {n for n, _ in _leaves(build_parser())}
    assert {"gearbif lyapunov", "gearbif classify", "gearbif map", "gearbif case show",
            "gearbif case reference", "gearbif continue", "gearbif sweep"} <= names
    assert len(OPTIONS) > 100


@pytest.mark.parametrize("where, action, text", OPTIONS, ids=[o[0] for o in OPTIONS])
def test_every_option_has_help(where, action, text):
    assert text.strip(), f"{where}: no help"


def _numeric(action) -> bool:
    return action.type in (int, float) or (action.metavar or "").endswith(":N")


@pytest.mark.parametrize("where, action, text",
                         [o for o in OPTIONS if _numeric(o[1])],
                         ids=[o[0] for o in OPTIONS if _numeric(o[1])])
def test_numeric_options_name_their_unit_or_what_they_count(where, action, text):
    if action.type is int:
        assert any(word in text for word in COUNTS), f"{where}: says not what it counts: {text}"
    else:
        assert any(u in text for u in PHYSICAL_UNITS + DIMENSIONLESS), \
            f"{where}: no unit in {text!r}"


def _normal(text: str) -> str:
    return re.sub(r"e([+-])0*(\d)", r"e\1\2", text).replace("e+", "e")


@pytest.mark.parametrize("where, action, text", OPTIONS, ids=[o[0] for o in OPTIONS])
def test_every_default_is_stated_with_its_value(where, action, text):
    default = action.default
    if action.required or default in (None, False, argparse.SUPPRESS):
        return
    shown = f"{default:g}" if isinstance(default, float) else str(default)
    assert "default" in text and _normal(shown) in _normal(text), \
        f"{where}: default {default!r} not stated in {text!r}"


def test_map_documents_the_defaults_of_map_options():
    from gearbif.maps.point import MapOptions

    defaults = MapOptions().verdict
    texts = {where.split()[-1]: text for where, _, text in OPTIONS if where.startswith("gearbif map ")}
    for flag, field in (("--transient", "transient_periods"), ("--periods", "record_periods"),
                        ("--samples-per-period", "samples_per_period"), ("--rtol", "rtol"),
                        ("--max-periods", "max_periods")):
        value = getattr(defaults, field)
        shown = f"{value:g}" if isinstance(value, float) else str(value)
        assert f"(default {_normal(shown)}" in _normal(texts[flag]), (flag, texts[flag])


def test_workers_means_the_same_for_sweep_map_and_run():
    texts = {where: text for where, _, text in OPTIONS if where.endswith("--workers")}
    assert set(texts) == {"gearbif sweep --workers", "gearbif map --workers",
                          "gearbif run --workers"}
    for text in texts.values():
        assert text.startswith("processes computing at once (default: the cores available; "
                               "1: in this process")


def test_map_torque_help_says_what_is_allowed():
    text = next(t for w, _, t in OPTIONS if w == "gearbif map --torque")
    assert ">= 0" in text and "reverse drive is not supported" in text and "-500" not in text


def test_workers_1_computes_in_this_process_for_map_and_sweep(cli, tmp_path):
    import json

    common = ["--transient", "2", "--periods", "3", "--no-progress", "--json", "--workers", "1"]
    status, out, err = cli.run("map", "masoumi2015-rotational", "--mesh-frequency", "1800",
                               "--torque", "1130", "--max-periods", "100",
                               "--out", str(tmp_path / "m"), *common)
    assert status == 0, err
    assert json.loads(out)["counters"]["executor"] == "in-process"
    status, out, err = cli.run("sweep", "masoumi2015-rotational", "--from", "1700", "--to", "1800",
                               "--points", "2", "--direction", "both", *common)
    assert status == 0, err
    for command in (["map", "masoumi2015-rotational", "--mesh-frequency", "1800", "--torque",
                     "1130", "--out", str(tmp_path / "m0")],
                    ["sweep", "masoumi2015-rotational", "--from", "1700", "--to", "1800",
                     "--points", "2"]):
        err = cli.refused(*command, "--workers", "0")
        assert "--workers: must be an integer >= 1 (1: in this process), got 0" in err
    assert not (tmp_path / "m0").exists()


def test_one_spelling_of_micrometres_in_the_sources():
    """Output strings say µm (U+00B5 micro sign), never um or the Greek mu (U+03BC) + m."""
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "src" / "gearbif"
    bad = []
    for path in src.rglob("*"):
        if path.suffix not in (".py", ".toml"):
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"\d um\b|\[um\]|\u03bcm", line):
                bad.append(f"{path.name}:{n}: {line.strip()}")
    assert bad == []


def test_lyapunov_prints_the_periods_it_averaged(cli):
    status, out, err = cli.run("lyapunov", "masoumi2015-rotational", "--mesh-frequency", "1800",
                               "--transient", "5", "--periods", "4", "--exponents", "2")
    assert status == 0, err
    assert "averaged over 4 mesh periods (0.002222 s) after 5 transient periods" in out
