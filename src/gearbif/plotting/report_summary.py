"""The first screen of the report: which regimes occur, where, and why; special points; jumps.

:func:`summary_section` gathers the stored verdicts of every sweep and map
point (nothing is classified here) into one row per verdict label (regime,
period, symmetry) with

- where it occurs: the mesh-frequency intervals [Hz] (runs of neighbouring
  grid frequencies with that verdict), the sun speed [rpm] of their ends
  (ring fixed: :math:`n_s = 60 f_m (z_s + z_r) / (z_s z_r)`, when the case has
  tooth numbers) and the torques [N m];
- its evidence in physical words: the largest Lyapunov exponent
  :math:`\\lambda_1` [1/s] with its error, or the largest Floquet multiplier
  of a periodic orbit; the sun-bearing imbalance relative to the nominal mesh
  force :math:`F_{nom}` (below :data:`~gearbif.analysis.verdict.SYMMETRY_SYMMETRIC`
  it is at solver noise, the response symmetric); the meshes that lose
  contact or touch the back flank, with the largest fraction of time.

Then the special points of the continuation branches (folds, grazing, period
doublings, Neimark--Sacker, branch points, each with its multiplier) and the
hysteresis intervals of the sweeps as up-jump and down-jump frequencies.
"""

from __future__ import annotations

import math

import numpy as np

from .report_regimes import regime_colour, sort_key, verdict_regime_key
from .report_sections import Para, Section, Table, fmt, mesh_names

SYMMETRIC_NOISE = 1e-6
"""Imbalance / F_nom below which a response is symmetric (the verdict's threshold)."""


def _intervals(values, grid) -> list[tuple[float, float]]:
    """Runs of ``values`` that are neighbours on the sorted ``grid``: [(first, last), ...]."""
    grid = sorted(set(float(g) for g in grid))
    index = {g: i for i, g in enumerate(grid)}
    idx = sorted({index[float(v)] for v in values})
    runs, start = [], None
    for k, i in enumerate(idx):
        if start is None:
            start = i
        if k + 1 == len(idx) or idx[k + 1] != i + 1:
            runs.append((grid[start], grid[i]))
            start = None
    return runs


def _interval_text(runs, to_rpm=None) -> tuple[str, str]:
    """("1000–3000, 4500"-style text in Hz, the same in rpm (whole numbers) or "—")."""
    def one(a, b, f, spec):
        return format(f(a), spec) if a == b else f"{format(f(a), spec)}–{format(f(b), spec)}"

    hz = ", ".join(one(a, b, lambda x: x, ".6g") for a, b in runs)
    rpm = "—" if to_rpm is None else ", ".join(one(a, b, to_rpm, ".0f") for a, b in runs)
    return hz, rpm


def mesh_groups(fractions: dict) -> str:
    """{mesh: fraction} as "sun-planet1–3 (≤ 31 % of the time)", one entry per kind of mesh."""
    kinds = {}
    for mesh, x in fractions.items():
        kinds.setdefault(mesh.rstrip("0123456789"), []).append((mesh, x))
    return ", ".join(f"{mesh_names([m for m, _ in items])} (≤ {100 * max(x for _, x in items):.2g} "
                     "% of the time)" for _, items in sorted(kinds.items()))


def _range(values, unit: str, digits: int = 3) -> str:
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    if not v:
        return ""
    lo, hi = min(v), max(v)
    if math.isclose(lo, hi, rel_tol=1e-3, abs_tol=1e-300):
        return f"{lo:.{digits}g} {unit}".strip()
    return f"{lo:.{digits}g} … {hi:.{digits}g} {unit}".strip()


def _contact_words(points) -> str:
    """Meshes that lose contact / touch the back flank, with the largest fraction of time."""
    loss, back = {}, {}
    for p in points:
        for mesh, fr in (((p["verdict"].get("measures") or {}).get("contact")) or {}).items():
            for store, key in ((loss, "separated"), (back, "back")):
                x = fr.get(key)
                if x is not None and x > 0:
                    store[mesh] = max(store.get(mesh, 0.0), float(x))
    parts = []
    for store, words in ((loss, "contact loss"), (back, "back-side contact")):
        if store:
            parts.append(f"{words} on {mesh_groups(store)}")
    return "; ".join(parts) if parts else "all meshes in drive-side contact throughout"


def evidence_words(points) -> str:
    """The evidence of a group of points with the same verdict, in physical words."""
    vs = [p["verdict"] for p in points]
    regime = vs[0]["regime"]
    parts = []
    lam = [(v.get("lyapunov") or {}) for v in vs]
    lam = [d for d in lam if d.get("exponent") is not None]
    if lam and regime in ("chaotic", "quasiperiodic", "undetermined", "not_settled"):
        ex = [d["exponent"] for d in lam]
        err = max(float(d.get("error") or 0.0) for d in lam)
        parts.append(f"λ₁ = {_range(ex, '1/s')} (error ≤ {err:.2g} 1/s)")
    if regime == "periodic":
        mu = [(v.get("orbit") or {}).get("max_multiplier") for v in vs]
        mu = [m for m in mu if m is not None]
        if mu:
            parts.append(f"stable orbit, max |μ| = {_range(mu, '', 4)}")
    imb = [(v.get("measures") or {}).get("imbalance_relative") for v in vs
           if v.get("symmetry") not in (None, "not applicable")]   # no sun translation: no imbalance
    imb = [x for x in imb if x is not None]
    if imb:
        fnom = [(v.get("measures") or {}).get("nominal_mesh_force") for v in vs]
        fnom = [x for x in fnom if x is not None]
        noise = max(imb) < SYMMETRIC_NOISE
        f_txt = f", F_nom = {fnom[0]:.4g} N the nominal mesh force" if fnom else ""
        parts.append("sun-bearing imbalance at solver noise" + (f" (≤ {max(imb):.1g} F_nom)")
                     if noise else f"sun-bearing imbalance {_range(imb, 'F_nom')}{f_txt}")
    if regime in ("undetermined", "not_settled"):
        reasons = sorted({(v.get("reasons") or ["(no reason stored)"])[-1] for v in vs})
        parts.append("why: " + " / ".join(reasons[:2]) + (" / …" if len(reasons) > 2 else ""))
    parts.append(_contact_words([p for p in points if p["verdict"].get("measures")]))
    return "; ".join(parts)


def regime_rows(point_sets, to_rpm=None) -> list[dict]:
    """One row per verdict label over every sweep and map point (``point_sets``: (what, points))."""
    from ..sweeps.verdicts import verdict_label

    groups, grid = {}, []
    for what, points in point_sets:
        for p in points:
            if p.get("mesh_frequency_hz") is not None:
                grid.append(float(p["mesh_frequency_hz"]))
            v = p.get("verdict")
            if p.get("status", "ok") != "ok" or v is None:
                continue
            g = groups.setdefault(verdict_label(v), {"key": verdict_regime_key(v), "points": [],
                                                     "sources": {}})
            g["points"].append(p)
            g["sources"][what] = g["sources"].get(what, 0) + 1
    rows = []
    for label, g in sorted(groups.items(), key=lambda kv: (sort_key(kv[1]["key"]), kv[0])):
        pts = g["points"]
        hz, rpm = _interval_text(_intervals([p["mesh_frequency_hz"] for p in pts], grid), to_rpm)
        torques = sorted({float(p["torque"]) for p in pts})
        rows.append({"label": label, "key": g["key"], "colour": regime_colour(g["key"]),
                     "points": ", ".join(f"{n} {w}" for w, n in g["sources"].items()),
                     "mesh_frequency_hz": hz, "rpm": rpm,
                     "torque": ", ".join(f"{t:.4g}" for t in torques) if len(torques) <= 4
                     else f"{torques[0]:.4g}–{torques[-1]:.4g}",
                     "evidence": evidence_words(pts)})
    return rows


def band_words(band: dict, unit: str = "Hz") -> list[str]:
    """A hysteresis band (``SweepResult.hysteresis_bands``) as [up jump, down jump, where the
    sweeps differ, upper branch]: each jump between the two grid values it lies between."""
    def jump(j):
        return "— (not within the sweep)" if j is None else \
            f"≈ {0.5 * (j[0] + j[1]):.4g} {unit} (between {min(j):.4g} and {max(j):.4g})"
    differ = (f"{band['lo']:.4g} {unit}" if band["lo"] == band["hi"] else
              f"{band['lo']:.4g}–{band['hi']:.4g} {unit}") + f" ({band['points']} point(s))"
    up, down = band["up_jump"], band["down_jump"]
    both = "—" if up is None or down is None else \
        f"≈ {0.5 * sum(down):.4g}–{0.5 * sum(up):.4g} {unit}"
    return [jump(up), jump(down), both, differ, f"{band['upper']} sweep"]


def hysteresis_rows(sweeps) -> list[list[str]]:
    """Each hysteresis interval as the frequencies where the up and down sweeps jump."""
    return [[f"sweep {k}"] + band_words(b) for k, (s, _) in enumerate(sweeps, start=1)
            if len(s.branches) == 2 and s.parameter == "mesh_frequency_hz"
            for b in s.hysteresis_bands()]


def special_rows(special) -> list[list[str]]:
    """The special points of the continuation branches (jumps of sweeps are in the hysteresis);
    points of one kind at the same place on several meshes (grazing of every planet at once,
    by symmetry) share a row."""
    places = {}
    for p in special:
        if p["kind"].startswith("jump"):
            continue
        place = (p["kind"].replace("_", " "), fmt(p["mesh_frequency_hz"], 6), fmt(p["torque"], 5),
                 p["source"], p["detail"])
        places.setdefault(place, []).extend([p["mesh"]] if p["mesh"] else [])
    return [[kind, f, t, mesh_names(meshes) or "—", src, detail]
            for (kind, f, t, src, detail), meshes in places.items()]


def summary_section(sweeps, maps, special, case, doc: dict) -> Section:
    """The summary (first section): regimes found, special points, hysteresis (module docstring)."""
    to_rpm = None
    if case is not None and case.sun_teeth and case.ring_teeth:
        from ..maps.grid import rpm_from_mesh_frequency

        to_rpm = lambda f: rpm_from_mesh_frequency(f, case)  # noqa: E731
    sets = [("sweep", s.points()) for s, _ in sweeps if s.has_verdicts]
    sets += [("map", mr.points) for mr, _, _ in maps]
    rows = regime_rows(sets, to_rpm)
    sec = Section("Summary: regimes found", "summary")
    doc["summary"] = {"regimes": [{k: v for k, v in r.items() if k != "key"} for r in rows]}
    if rows:
        sec.blocks.append(Table(
            ["regime", "points", "mesh frequency f_m [Hz]", "sun speed [rpm]", "torque [N m]",
             "evidence"],
            [[(r["label"], r["colour"]), r["points"], r["mesh_frequency_hz"], r["rpm"], r["torque"],
              r["evidence"]] for r in rows],
            "Regimes found (the stored verdict of every sweep and map point; colours as in "
            "every figure)"))
    else:
        sec.blocks.append(Para("No sweep or map with regime verdicts was given: no regime to "
                               "summarise.", note=True))
    sp = special_rows(special)
    doc["summary"]["special_points"] = sp
    sec.blocks.append(Table(["kind", "f_m [Hz]", "T [N m]", "mesh", "on", "detail"], sp,
                            "Special points on the continuation branches") if sp else
                      Para("No special points: no continuation branch given, or none found on it."))
    hy = hysteresis_rows(sweeps)
    doc["summary"]["hysteresis"] = hy
    sec.blocks.append(Table(["sweep", "up sweep jumps at", "down sweep jumps at",
                             "two responses coexist", "up and down differ at", "upper branch"], hy,
                            "Hysteresis: the up and down sweeps jump at different frequencies")
                      if hy else Para("No hysteresis: the up and down sweeps agree within 10 % "
                                      "everywhere." if any(len(s.branches) == 2 for s, _ in sweeps)
                                      else "No up and down sweep: no hysteresis to look for."))
    return sec
