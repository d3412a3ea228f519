"""The main job's examples (:mod:`gearbif.pipeline`, step 5): their tasks, files and figures.

Each example is the recorded response a sweep verdict kept (or, for a point
resumed from an earlier run, its verdict computed again: :func:`example_task`);
:func:`collect_jobs` saves them before it waits for the continuation, and
:func:`draw_examples_ahead` starts the report's figures of the saved files on
the workers meanwhile.
"""

from __future__ import annotations

import sys

import numpy as np


def example_task(case_toml: str, f_hz: float, torque: float, start, verdict: dict) -> dict:
    """The verdict of a sweep point again, from its start state: (stored form, recorded response)."""
    from .analysis.verdict import VerdictOptions, classify_operating_point
    from .model.casefile import loads_case
    from .model.gear_model import build_model
    from .sweeps.verdicts import verdict_record

    model = build_model(loads_case(case_toml, "run case"))
    v = classify_operating_point(model, f_hz, torque=torque,
                                 options=VerdictOptions.from_dict(verdict),
                                 initial_state=None if start is None else
                                 (np.asarray(start[0], float), np.asarray(start[1], float)))
    record, timing = verdict_record(v)
    return {"verdict": record, "seconds": timing.get("wall_seconds"), "simulation": v.record,
            "status": v.status, "computed_again": True}


def example_label(key) -> str:
    """File-name label of a verdict key: ``period2``, ``chaotic_symmetry_broken``."""
    base = f"period{key[1]}" if key[0] == "periodic" else key[0]
    sym = key[2] if len(key) > 2 else None
    return base if sym in (None, "not applicable") else f"{base}_{sym.replace(' ', '_')}"


def draw_examples_ahead(entries, case_toml, out, executor) -> dict:
    """Start the report's figures of the saved examples ``entries`` on ``executor``.

    Each example as the report will read it (its file, its entry's verdict and
    source); the futures are ``build_report(..., drawn=...)``'s.
    """
    from .io import load_result
    from .model.casefile import loads_case
    from .plotting.report import RegimeExample, example_source
    from .plotting.report_parts import draw_examples_ahead as draw_figures_ahead
    from .sweeps.fields import jsonable

    examples = [RegimeExample(load_result(out / e["file"]), jsonable(e["verdict"]),
                              example_source(e)) for e in entries]
    return draw_figures_ahead(examples, loads_case(case_toml, "run case"), executor)


def collect_jobs(jobs, reps, case, out, cmd, notes, files, progress, on_examples=None):
    """Wait for the examples and save them, call ``on_examples(entries)``, then the continuation.

    The examples come first (those kept from the sweep are done already), so
    that ``on_examples`` can start on them while the continuation runs.
    Returns (the examples' entries with their simulations, the branch or None).
    """
    from tqdm import tqdm

    from .io import save_result
    from .sweeps.fields import jsonable

    examples, branch = [], None
    bar = tqdm(total=len(jobs), desc="continuation/examples", unit="job", leave=False,
               disable=not (progress and sys.stderr.isatty()))
    files["examples"] = []

    def take(name):
        try:
            return jobs[name].result()
        except Exception as exc:  # noqa: BLE001 - one failed piece leaves the rest
            notes.append(f"{name}: failed ({type(exc).__name__}: {exc})")
            return None
        finally:
            bar.update(1)

    for name in [n for n in jobs if n.startswith("example")]:
        res = take(name)
        if res is None:
            continue
        r = reps[int(name[len("example"):])]
        sim, verdict = res["simulation"], res["verdict"]
        where = f"{r['origin']} ({r['mesh_frequency_hz']:g} Hz)"
        if jsonable(r["verdict"]) != verdict:   # the same inputs must give the same verdict
            notes.append(f"example at {where}: its verdict again differs from the sweep's "
                         f"({verdict['regime']} instead of {r['verdict']['regime']})")
        if sim is None:
            notes.append(f"example at {where}: the verdict failed ({res['status']})")
            continue
        rel = f"examples/{len(examples) + 1:02d}_{example_label(r['key'])}_{r['mesh_frequency_hz']:.6g}Hz.npz"
        # a failed record is kept with its status (the report says it failed)
        save_result(sim, out / rel, case=case, command_line=cmd, allow_failed=True)
        entry = {"file": rel, "verdict": verdict, "seconds": res["seconds"],
                 "computed_again": res["computed_again"],
                 "selected_from": {"point": r["origin"], "verdict": list(r["key"])}}
        files["examples"].append(entry)
        examples.append({**entry, "simulation": sim})
    if on_examples is not None:
        on_examples(files["examples"])
    if "continuation" in jobs:
        branch = take("continuation")
    bar.close()
    return examples, branch
