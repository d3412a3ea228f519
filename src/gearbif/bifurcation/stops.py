"""Why a gear branch or curve stopped, in physical units and naming the option to change.

The generic engine records its stop machine-readably (``Branch.stop``: kind,
steps, the scaled parameter p, the limiting option); it knows no gears. This
module turns that record into the gear layer's terms, e.g.

    ``reached max_steps=40 at p=0.8532672826``
    -> ``stopped after 40 steps at 4693.27 Hz (raise options.max_steps)``

and the command line names its own flag instead (``raise --max-steps``) by
passing ``names={"max_steps": "--max-steps"}`` to :func:`describe_stop`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

OPTION_NAMES = {"max_steps": "options.max_steps"}
"""How :func:`describe_stop` names the options a user can change (Python API)."""

BOUND_KINDS = ("bound", "bound_not_converged", "bound_tangent_failed")


def physical_stop(stop: Mapping, frequency_and_torque: Callable[[float], tuple[float, float]],
                  parameter: str) -> dict:
    """The engine's stop record with the scaled parameter replaced by physical values.

    Parameters
    ----------
    stop : mapping
        ``Branch.stop`` of the engine.
    frequency_and_torque : callable
        Scaled parameter -> (mesh frequency [Hz], torque [N m]) of the point.
    parameter : ``"mesh_frequency"`` or ``"torque"``
        Which of the two was continued.

    Returns
    -------
    dict
        ``kind``, ``steps``, ``detail``, ``state``, ``parameter``, and where
        known ``mesh_frequency_hz``, ``torque`` (the last point), ``option``
        and ``option_value`` (the limiting option), ``bound_mesh_frequency_hz``
        / ``bound_torque`` (the end of the range reached).
    """
    out = {"kind": stop.get("kind", "unknown"), "steps": int(stop.get("steps", 0)),
           "detail": str(stop.get("detail", "")), "state": str(stop.get("state", "")),
           "parameter": parameter}
    if stop.get("p") is not None:
        out["mesh_frequency_hz"], out["torque"] = map(float, frequency_and_torque(stop["p"]))
    if "option" in stop:
        out["option"], out["option_value"] = stop["option"], stop.get("value")
    if out["kind"] in BOUND_KINDS and stop.get("value") is not None:
        f, t = frequency_and_torque(stop["value"])
        out["bound_mesh_frequency_hz"], out["bound_torque"] = float(f), float(t)
    return out


def _where(stop: Mapping, prefix: str = "") -> str:
    f, t = stop.get(f"{prefix}mesh_frequency_hz"), stop.get(f"{prefix}torque")
    if f is None:
        return "the start"
    if stop.get("parameter") == "torque":
        return f"{t:.6g} N m ({f:.6g} Hz)"
    return f"{f:.6g} Hz"


def describe_stop(stop: Mapping, names: Mapping[str, str] | None = None) -> str:
    """One line saying why a branch stopped and, where it helps, what to change.

    ``stop`` is a :func:`physical_stop` record (or one with ``kind`` and
    ``detail`` only, e.g. ``start_failed``); ``names`` maps option names
    (``max_steps``) to what the caller calls them (``--max-steps``).
    """
    called = {**OPTION_NAMES, **(names or {})}
    kind, steps, detail = stop.get("kind"), stop.get("steps", 0), stop.get("detail", "")
    where = _where(stop)
    state = f"; the orbit: {stop['state']}" if stop.get("state") else ""
    if kind == "max_steps":
        return f"stopped after {steps} steps at {where} (raise {called['max_steps']})"
    if kind == "bound":
        return f"reached the end of the range at {where} after {steps} steps"
    if kind == "bound_not_converged":
        return (f"the point at the end of the range, {_where(stop, 'bound_')}, did not converge "
                f"({detail}); stopped at {where} after {steps} steps")
    if kind == "corrector_failed":
        return (f"the corrector failed after {steps} steps at {where}, even with the smallest "
                f"step ({stop.get('option_value', 0):.3g} in scaled arclength): {detail}{state}")
    if kind == "initial_not_converged":
        return f"the start point at {where} did not converge: {detail}{state}"
    if kind == "loop":
        return f"the branch closed into a loop after {steps} steps (back at its start)"
    if kind == "progress_stop":
        return f"stopped by the progress callback at {where} after {steps} steps"
    if kind in ("start_failed", "collapsed"):
        return detail
    return f"failed after {steps} steps at {where}: {detail}"
