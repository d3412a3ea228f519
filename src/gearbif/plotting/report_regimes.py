"""Regimes in the report: one colour per regime key, and tables of the stored verdicts.

The report never classifies: every regime it shows is a verdict stored by the
pipeline (:mod:`gearbif.analysis.verdict`) in a sweep, a map point or an
example. Regimes are keyed ``(regime, period)``: ``("periodic", k)``,
``("quasiperiodic", None)``, ``("chaotic", None)``, ``("not_settled", None)``,
``("undetermined", None)``, plus ``("failed", None)`` for a failed point and
``("unclassified", None)`` for a result that carries no verdict. Each key has
one colour (:func:`regime_colour`) used by the sweep strips, the map and the
tables alike; ``not_settled`` and ``undetermined`` also have a hatch
(:data:`REGIME_HATCHES`) so that the map shows them apart from every decided
regime. The symmetry of a verdict is shown beside its regime (tables) and by a
marker on the map.
"""

from __future__ import annotations

from matplotlib.patches import Patch

from ..sweeps.verdicts import attractor_text, verdict_label
from .report_sections import Para, Table, fmt, fmt_si

PERIOD_COLOURS = {1: "#08519c", 2: "#6baed6", 3: "#17becf", 4: "#2ca25f", 5: "#a1d99b"}
"""Periodic regimes by period k (k >= 5 share the last colour); 1 and 2 clearly apart."""
REGIME_COLOURS = {"quasiperiodic": "#fd8d3c", "chaotic": "#d7191c", "not_settled": "#bdbdbd",
                  "undetermined": "#ffe066", "failed": "#252525", "unclassified": "#ffffff"}
REGIME_HATCHES = {"not_settled": "////", "undetermined": "xxx"}
"""Regimes that are no verdict about an attractor: hatched on the map and in its legend."""
SYMMETRY_MARKERS = {"symmetry broken": ("x", "symmetry broken"),
                    "weakly broken": ("+", "symmetry weakly broken")}
ORDER = ["periodic", "quasiperiodic", "chaotic", "not_settled", "undetermined", "failed",
         "unclassified"]
UNRESOLVED = ("undetermined", "not_settled")


def regime_key(regime, period=None) -> tuple:
    """Normalised ``(regime, period)`` key (period only for periodic responses)."""
    if regime is None:
        return ("unclassified", None)
    if regime == "periodic":
        return ("periodic", int(period) if period is not None else None)
    return (str(regime), None)


def verdict_regime_key(verdict: dict | None, status: str = "ok") -> tuple:
    """The key of a stored verdict (``failed`` when its point failed, ``unclassified`` without one)."""
    if status != "ok":
        return ("failed", None)
    if verdict is None:
        return ("unclassified", None)
    return regime_key(verdict.get("regime"), verdict.get("period"))


def regime_label(key: tuple) -> str:
    regime, period = key
    if regime == "periodic":
        return "periodic" if period is None else f"period {period}"
    if regime == "unclassified":
        return "no verdict"
    return regime.replace("_", " ")


def regime_colour(key: tuple) -> str:
    regime, period = key
    if regime == "periodic":
        return PERIOD_COLOURS[min(max(period or 1, 1), 5)]
    return REGIME_COLOURS.get(regime, REGIME_COLOURS["unclassified"])


def sort_key(key: tuple):
    return (ORDER.index(key[0]) if key[0] in ORDER else 99, key[1] or 0)


def regime_legend(keys) -> list:
    """Legend patches of the regimes in ``keys`` (periods >= 5 share one entry; hatched
    entries for not settled and undetermined)."""
    uniq = sorted({("periodic", 5) if k[0] == "periodic" and (k[1] or 1) >= 5 else k for k in keys},
                  key=sort_key)
    return [Patch(facecolor=regime_colour(k), edgecolor="0.3", linewidth=0.5,
                  hatch=REGIME_HATCHES.get(k[0]),
                  label="period ≥ 5" if k == ("periodic", 5) else regime_label(k)) for k in uniq]


def swatch(verdict: dict | None, status: str = "ok") -> tuple:
    """A table cell: (label with the symmetry, colour of the regime key)."""
    key = verdict_regime_key(verdict, status)
    text = verdict_label(verdict) if key[0] not in ("failed", "unclassified") else regime_label(key)
    return (text, regime_colour(key))


# --------------------------------------------------------------------------- tables
def counts_table(points, caption: str, columns=("up", "down")) -> Table:
    """Points per verdict (label with symmetry) and direction."""
    counts = {}
    for p in points:
        key = verdict_regime_key(p.get("verdict"), p.get("status", "ok"))
        cell = swatch(p.get("verdict"), p.get("status", "ok"))
        counts.setdefault((sort_key(key), cell), {}).setdefault(p["direction"], 0)
        counts[(sort_key(key), cell)][p["direction"]] += 1
    rows = [[cell] + [str(c.get(d, 0)) for d in columns]
            for (_, cell), c in sorted(counts.items(), key=lambda kv: (kv[0][0], kv[0][1][0]))]
    return Table(["verdict"] + list(columns), rows, caption)


def unresolved_blocks(points, what: str, unit: str = "m") -> list:
    """Each undetermined / not settled point with the reason its verdict gives."""
    rows = []
    for p in points:
        v = p.get("verdict")
        if p.get("status", "ok") != "ok" or v is None or v["regime"] not in UNRESOLVED:
            continue
        budget = v.get("budget") or {}
        rows.append([swatch(v), p["direction"], fmt(p["mesh_frequency_hz"], 6), fmt(p["torque"], 6),
                     fmt(budget.get("evidence_periods")),
                     " ".join(v.get("reasons") or []) or "(no reason stored)"])
    if not rows:
        return [Para(f"Every {what} point has a decided regime (none is undetermined or not "
                     "settled).")]
    return [Para(f"{len(rows)} {what} point(s) have no decided regime: 'undetermined' when the "
                 "evidence budget ran out before the evidence resolved the regime, 'not settled' "
                 "when the response still drifts (or sits on an orbit it is leaving) at the end "
                 "of the budget. Each is listed with the reason its verdict gives."),
            Table(["verdict", "sweep", "f_m [Hz]", "T [N m]", "evidence periods", "reason"], rows,
                  f"{what.capitalize()} points without a decided regime")]


def coexisting_blocks(merged: list, what: str, unit: str = "m") -> list:
    """Points where the up and down chains disagree: each attractor with its own evidence."""
    if not merged:
        return [Para(f"The up and down {what} chains agree at every point visited by both "
                     "(same regime, period and symmetry, RMS within 5 %).")]
    rows = []
    for c in merged:
        kind = "coexisting" if c["coexisting"] else "disagree"
        for a in c["attractors"]:
            lam = a.get("lyapunov_exponent")
            err = a.get("lyapunov_error")
            rows.append([fmt(c["mesh_frequency_hz"], 6), fmt(c["torque"], 6), kind,
                         "/".join(map(str, a["directions"])),
                         (a["label"], regime_colour(regime_key(a["regime"], a["period"]))),
                         fmt_si(a.get("rms"), unit),
                         "—" if lam is None else f"{lam:.4g} ± {fmt(err, 2)}",
                         fmt(a.get("max_multiplier")), f"{a.get('rule')} ({fmt(a.get('confidence'), 2)})",
                         " ".join(a.get("reasons") or [])])
    n = sum(1 for c in merged if c["coexisting"])
    return [Para(f"At {len(merged)} point(s) the up and down {what} chains reach different "
                 f"attractors or verdicts ({n} with two or more decided, coexisting attractors); "
                 "each is listed with its own evidence."),
            Table(["f_m [Hz]", "T [N m]", "", "chain", "verdict", "RMS", "λ₁ [1/s]", "max |μ|",
                   "rule (confidence)", "reasons"], rows,
                  f"{what.capitalize()}: coexisting attractors and disagreeing chains")]


def attractor_lines(merged: list, unit: str = "m") -> list[str]:
    """Plain-text lines of :func:`coexisting_blocks` (JSON digests, notes)."""
    return [f"{c['mesh_frequency_hz']:g} Hz, T = {c['torque']:g} N m: "
            + " | ".join(attractor_text(a, unit) for a in c["attractors"]) for c in merged]
