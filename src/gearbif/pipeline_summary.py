"""What a ``gearbif run`` says: the digest of its verdicts, the summary in ``run.json``, the text.

:func:`verdict_digest` condenses sweep or map points (counts per verdict, the
unresolved points with their reasons, coexisting attractors);
:func:`run_summary` is the ``summary`` of the run manifest; :func:`format_summary`
the short text ``gearbif run`` prints.
"""

from __future__ import annotations

import numpy as np

from .sweeps.fields import jsonable as _jsonable


def verdict_digest(points) -> dict:
    """Counts per verdict label, every undetermined / not settled point with its reason,
    and the coexisting attractors, of sweep or map point records (``run.json``)."""
    from .sweeps.verdicts import coexisting_attractors, verdict_label

    counts, unresolved = {}, []
    for p in points:
        v = p.get("verdict")
        label = "failed" if p.get("status") != "ok" or v is None else verdict_label(v)
        counts[label] = counts.get(label, 0) + 1
        if v is not None and p.get("status") == "ok" and v["regime"] in ("undetermined",
                                                                          "not_settled"):
            unresolved.append({"mesh_frequency_hz": p["mesh_frequency_hz"], "torque": p["torque"],
                               "direction": p["direction"], "regime": v["regime"],
                               "reason": (v.get("reasons") or [""])[-1],
                               "evidence_periods": (v.get("budget") or {}).get("evidence_periods")})
    return {"counts": counts, "unresolved": unresolved,
            "coexisting_attractors": coexisting_attractors(points)}


def run_summary(case, modal, sweep, lo, hi, peak, map_result, branch, examples) -> dict:
    """The ``summary`` of ``run.json``: modes, band, sweep and map digests, continuation, examples."""
    s = {"case": case.name, "modes_hz": [round(g.frequency_hz, 2) for g in modal.groups],
         "band_hz": [lo, hi], "sweep_points": len(sweep.values), "sweep_status": sweep.status,
         "primary_resonance_hz": peak,
         "max_rms": max((float(np.nanmax(b.rms)) for b in sweep.branches), default=None),
         # each band with where the sweeps jump: (last grid value before, first after) [Hz]
         "hysteresis": [{"differ_hz": [b["lo"], b["hi"]], "up_jump_hz": b["up_jump"],
                         "down_jump_hz": b["down_jump"]} for b in sweep.hysteresis_bands()],
         "sweep_verdicts": verdict_digest(sweep.points())}
    if map_result is not None:
        s["map"] = {"status": map_result.status, "points": len(map_result.points),
                    **verdict_digest(map_result.points)}
    if branch is not None:
        br = branch[0]
        kinds = {}
        for sp in br.special_points:
            kinds[sp.kind] = kinds.get(sp.kind, 0) + 1
        s["continuation"] = {"points": len(br.rms), "status": br.status,
                             "stop_reason": br.stop_reason, "special_points": kinds}
    s["examples"] = [{"mesh_frequency_hz": e["simulation"].mesh_frequency_hz,
                      "regime": e["verdict"]["regime"], "period": e["verdict"]["period"],
                      "symmetry": e["verdict"]["symmetry"], "rule": e["verdict"]["rule"],
                      "lyapunov_per_period": (e["verdict"]["lyapunov"] or {}).get("per_period"),
                      "seconds": e["seconds"]} for e in examples]
    return _jsonable(s)


def _jump_text(h: dict) -> str:
    """"up sweep jumps near 8250 Hz, down sweep near 7750 Hz" of a run summary's band."""
    def at(j):
        return "beyond the sweep" if j is None else f"near {0.5 * (j[0] + j[1]):g} Hz"
    return f"up sweep jumps {at(h['up_jump_hz'])}, down sweep {at(h['down_jump_hz'])}"


def format_summary(result) -> str:
    """The short text summary ``gearbif run`` prints."""
    s, t = result.summary, result.timings
    lines = [f"gearbif run {s['case']}: {t.get('total', 0):.0f} s (sweep, map, continuation "
             f"and examples {t.get('computation', 0):.0f} s: sweep done after "
             f"{t.get('sweep', 0):.0f} s, map after {t.get('map', 0):.0f} s; report "
             f"{t.get('report', 0):.0f} s)",
             "  modes [Hz]: " + ", ".join(f"{f:.0f}" for f in s["modes_hz"][:8])]
    if s.get("max_rms") is not None:
        lines.append(f"  sweep {s['band_hz'][0]:g}-{s['band_hz'][1]:g} Hz, {s['sweep_points']} points "
                     f"up/down: max RMS sun.u {s['max_rms'] * 1e6:.3g} µm near {s['primary_resonance_hz']:g} Hz"
                     + "".join(f"; hysteresis: {_jump_text(h)}" for h in s["hysteresis"]))
    for name, d in (("sweep verdicts", s.get("sweep_verdicts")), ("map", s.get("map"))):
        if d is None:
            continue
        lines.append(f"  {name} ({sum(d['counts'].values())} points): "
                     + ", ".join(f"{k} {v}" for k, v in sorted(d["counts"].items())))
        for u in d["unresolved"]:
            lines.append(f"    {u['regime']} at {u['mesh_frequency_hz']:g} Hz, T = {u['torque']:g} "
                         f"N m ({u['direction']}): {u['reason']}")
        for c in d["coexisting_attractors"]:
            lines.append(f"    {'coexisting attractors' if c['coexisting'] else 'up/down disagree'}"
                         f" at {c['mesh_frequency_hz']:g} Hz, T = {c['torque']:g} N m: "
                         + "; ".join(f"{'/'.join(a['directions'])} {a['label']}"
                                     for a in c["attractors"]))
    if "continuation" in s:
        c = s["continuation"]
        lines.append(f"  continuation: {c['points']} points, " +
                     (", ".join(f"{v} {k}" for k, v in c["special_points"].items()) or "no special points")
                     + f" ({c['stop_reason']})")
    for e in s["examples"]:
        lam = e["lyapunov_per_period"]
        reg = f"period {e['period']}" if e["regime"] == "periodic" else e["regime"]
        sym = "" if e["symmetry"] in (None, "not applicable") else f", {e['symmetry']}"
        lines.append(f"  example {e['mesh_frequency_hz']:g} Hz: {reg}{sym} (rule {e['rule']}"
                     + ("" if lam is None else f", lambda1 T_m = {lam:.3g}") + ")")
    for n in result.notes:
        lines.append(f"  note: {n}")
    lines.append(f"report: {result.report}")
    return "\n".join(lines)
