"""Examples in the report: the recorded response of a verdict, with the verdict's evidence.

Each example is a :class:`~gearbif.plotting.report.RegimeExample`: a
simulation (a verdict's recorded response) and the stored verdict. One example
per distinct verdict (regime, period, symmetry) is shown with its figures
(time history, phase portrait, spectrum, Poincaré section, bearing force
orbits) and why the verdict says so; an example without a verdict is shown
without a regime (nothing is classified here).
"""

from __future__ import annotations

import re

from ..model.case import CaseError
from . import report_regimes as rr
from . import report_sections as rs


def _why(verdict: dict) -> str:
    """The verdict's reasons, contradictions and unstable orbits, one per line."""
    lines = [f"rule {verdict.get('rule')}, confidence {rs.fmt(verdict.get('confidence'), 2)}"]
    lines += [f"reason: {r}" for r in verdict.get("reasons") or []]
    lines += [f"contradiction: {c}" for c in verdict.get("contradictions") or []]
    for o in verdict.get("unstable_orbits") or []:
        lines.append(f"unstable period-{o.get('period')} orbit, max |mu| = "
                     f"{rs.fmt(o.get('max_multiplier'))}")
    budget = verdict.get("budget") or {}
    lines.append("budget used: " + ", ".join(f"{k} {v}" for k, v in budget.items()))
    return "\n".join(lines)


def example_figures(sim, label: str, model) -> tuple[list, dict | None, str | None]:
    """The figures of one shown example: (blocks, the imbalance's dict or None, a note or None)."""
    blocks = []
    slug = re.sub(r"\W+", "_", label)
    blocks.append(rs.example_figure(sim, f"example_{slug}", label))
    imb_dict = note = None
    try:
        from ..analysis.imbalance import imbalance  # ImportError while it does not exist

        if model is None:
            raise CaseError("no case to compute the bearing forces with")
        imb = imbalance(sim, model)
        blocks.append(rs.imbalance_figure(imb, sim, f"imbalance_{slug}", label))
        imb_dict = imb.to_dict()
    except ImportError:
        note = ("Bearing force orbits (imbalance) are left out: gearbif.analysis.imbalance "
                "is not available in this installation.")
    except Exception as exc:  # noqa: BLE001 - the rest of the example stays
        note = f"Bearing force orbits (imbalance) are left out ({type(exc).__name__}: {exc})."
    return blocks, imb_dict, note


def _order_key(ex):
    key = rr.verdict_regime_key(ex.verdict, "ok" if ex.simulation.success else "failed")
    return rr.sort_key(key), str((ex.verdict or {}).get("symmetry"))


def shown_examples(examples) -> list[tuple[int, str]]:
    """(index, label) of the example shown for each distinct verdict, in the report's order."""
    from ..sweeps.verdicts import verdict_key

    shown = {}
    for i, ex in enumerate(examples):
        v = ex.verdict
        key = ("failed",) if not ex.simulation.success else ("none",) if v is None else verdict_key(v)
        shown.setdefault(key, i)
    ordered = sorted(shown.values(), key=lambda i: _order_key(examples[i]))
    return [(i, rr.swatch(examples[i].verdict, "ok" if examples[i].simulation.success
                          else examples[i].simulation.status)[0]) for i in ordered]


def examples_section(examples, model, doc: dict, figures=None) -> rs.Section | None:
    """One example per distinct verdict: table of all, figures and evidence of each shown one.

    ``figures``: ``{index: example_figures(...)}`` of shown examples drawn elsewhere
    (the report's executor, :func:`shown_examples`); the others are drawn here.
    """
    from ..io import simulation_summary

    if not examples:
        return None
    sec = rs.Section("Regimes and example responses", "regimes")
    shown = dict(shown_examples(examples))
    rows, doc["examples"], figures = [], [], dict(figures or {})
    for i, ex in enumerate(examples):
        sim, v = ex.simulation, ex.verdict
        status = "ok" if sim.success else sim.status
        lyap = (v or {}).get("lyapunov") or {}
        lam, err = lyap.get("exponent"), lyap.get("error")
        first = i in shown
        rows.append([rr.swatch(v, status), rs.fmt((v or {}).get("confidence"), 2),
                     str((v or {}).get("rule") or "—"), rs.fmt(sim.mesh_frequency_hz, 6),
                     rs.fmt(sim.torque, 6), rs.fmt_si(sim.rms("sun.u"), "m") if sim.success else "—",
                     "—" if lam is None else f"{lam:.4g} ± {rs.fmt(err, 2)}",
                     rs.fmt(lyap.get("per_period"), 3),
                     rs.fmt(((v or {}).get("budget") or {}).get("evidence_periods")),
                     "yes" if first else "", ex.source or "—"])
        doc["examples"].append({"source": ex.source, "verdict": v, "shown": first,
                                "summary": simulation_summary(sim)})
    sec.blocks.append(rs.Para(
        f"{len(shown)} distinct verdict(s) among {len(examples)} example(s); one of each is "
        "shown below. Each regime is the stored verdict of the point (Newton shooting with "
        "Floquet multipliers, λ₁ with its standard error, section geometry, 0-1 test, spectrum, "
        "by the documented priority); the figures show the verdict's recorded response."))
    sec.blocks.append(rs.Table(["verdict", "confidence", "rule", "f_m [Hz]", "T [N m]",
                                "RMS sun u", "λ₁ [1/s]", "λ₁·T_m", "evidence periods", "shown",
                                "source"], rows, "Examples and their verdicts"))
    imb_note = None
    for i, label in shown.items():
        ex = examples[i]
        sim, v = ex.simulation, ex.verdict
        sec.blocks.append(rs.Para(f"Example: {label} at f_m = {sim.mesh_frequency_hz:.6g} Hz, "
                                  f"T = {sim.torque:.6g} N m ({ex.source or 'in memory'}).", ))
        if not sim.success:
            sec.blocks.append(rs.Para(f"The simulation failed: {sim.status}", note=True))
            continue
        blocks, imb, note = figures[i] if i in figures else example_figures(sim, label, model)
        sec.blocks += blocks
        if imb is not None:
            doc["examples"][i]["imbalance"] = imb
        imb_note = note or imb_note
        if v is not None:
            sec.blocks.append(rs.Details(f"Why {label}: the verdict's evidence", _why(v)))
        else:
            sec.blocks.append(rs.Para("This simulation was given without a verdict: its regime is "
                                      "not shown (the report does not classify).", note=True))
    if imb_note:
        sec.blocks.append(rs.Para(imb_note, note=True))
    return sec
