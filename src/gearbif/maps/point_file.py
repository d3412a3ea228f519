"""The map point file, field by field: what a loaded point must hold (docs/MAP_STORE.md).

A point file is written atomically by the run that computed the point, so a
file that fails these checks was damaged or edited from outside. It is refused
-- one line naming the file and the field -- rather than recomputed: its sweep
continues from its ``final_state``, so silently replacing it would leave the
later points of the sweep resting on a state that no longer exists. Deleting
the file (and the later points of its sweep) recomputes them.

:func:`check_point_record` checks everything that can be checked from the
record alone; with ``n_free`` and ``mesh_names`` (from the store's case) also
the length of the final state and the mesh names.
"""

from __future__ import annotations

from ..sweeps import fields as F
from ..sweeps.verdicts import REGIMES, SYMMETRIES, check_verdict

POINT_FORMAT = "gearbif-map-point"
POINT_FORMAT_VERSION = 2
"""Version 2: every point carries the regime verdict of the pipeline (version 1: the old
classifier's ``classification`` and a separate ``lyapunov``; not read any more)."""
DIRECTIONS = ("up", "down")
STARTS = ("equilibrium", "previous")
CONTACT_KINDS = ("drive", "separated", "back")


def _contact(value, field):
    F.keyed(value, field, F.fraction, keys=CONTACT_KINDS)


def _margin(value, field):
    F.number(value, field, null=True)


def _meshes(value, field, check, mesh_names, null=True):
    if F.keyed(value, field, check, null=null) is None:
        return
    if mesh_names is not None and set(value) != set(mesh_names):
        raise F.FieldError(field, f"must name the meshes {', '.join(mesh_names)}, "
                                  f"got {', '.join(sorted(map(str, value))) or 'none'}")


def _verdict(value, rec):
    check_verdict(value, "verdict")
    for key in ("regime", "period", "symmetry"):
        if rec[key] != value[key]:
            raise F.FieldError(key, f"must equal verdict.{key} ({value[key]!r}), got {rec[key]!r}")


def _imbalance(value):
    if F.mapping(value, "imbalance", null=True) is None:
        return
    F.string(F.required(value, "status", "imbalance."), "imbalance.status")
    for key in ("sun_rms", "sun_rms_dynamic", "sun_rms_relative"):
        F.number(value.get(key), f"imbalance.{key}", null=True, minimum=0.0)
    F.number(value.get("symmetry_index"), "imbalance.symmetry_index", null=True)


def _final_state(value, n_free):
    if F.mapping(value, "final_state", null=True) is None:
        return
    q = F.numbers(F.required(value, "q", "final_state."), "final_state.q", length=n_free)
    F.numbers(F.required(value, "v", "final_state."), "final_state.v", length=len(q))


def check_point_record(rec, n_free: int | None = None, mesh_names=None) -> dict:
    """Check every field of a loaded point record; FieldError naming the first bad one.

    Parameters
    ----------
    rec : object
        The parsed JSON of a point file.
    n_free : int, optional
        Free coordinates of the store's case (length of ``final_state.q``/``v``).
    mesh_names : sequence of str, optional
        The case's meshes (the keys of ``contact``, ``contact_loss``,
        ``deflection_margin``).

    Returns
    -------
    dict : ``rec``.
    """
    if not isinstance(rec, dict):
        raise F.FieldError("(the record)", f"must be a JSON object, got {F.describe(rec)}")
    F.check_finite_everywhere(rec)
    get = lambda key: F.required(rec, key)  # noqa: E731
    F.string(get("format"), "format", choices=(POINT_FORMAT,))
    version = rec.get("format_version", 1)
    if version != POINT_FORMAT_VERSION:
        raise F.FieldError("format_version", f"must be {POINT_FORMAT_VERSION} (a point of an "
                                             f"earlier gearbif without regime verdicts), got "
                                             f"{F.describe(version)}")
    F.integer(get("torque_index"), "torque_index", minimum=0)
    F.integer(get("frequency_index"), "frequency_index", minimum=0)
    F.string(get("direction"), "direction", choices=DIRECTIONS)
    position = F.integer(get("chain_position"), "chain_position", minimum=0)
    F.number(get("mesh_frequency_hz"), "mesh_frequency_hz", positive=True)
    F.number(get("torque"), "torque")
    F.number(get("sun_speed_rpm"), "sun_speed_rpm", null=True, positive=True)
    start = F.string(get("start"), "start", choices=STARTS)
    if position == 0 and start != "equilibrium":
        raise F.FieldError("start", f"must be 'equilibrium' for the first point of a sweep "
                                    f"(chain_position 0), got {start!r}")
    status = F.string(get("status"), "status")
    if not status:
        raise F.FieldError("status", "must be 'ok' or a failure text, got ''")
    ok = status == "ok"
    for key in ("rms", "peak_to_peak"):
        F.number(get(key), key, null=not ok, minimum=0.0)
    _meshes(get("contact"), "contact", _contact, mesh_names, null=not ok)
    _meshes(get("contact_loss"), "contact_loss", F.fraction, mesh_names, null=not ok)
    F.fraction(get("contact_loss_overall"), "contact_loss_overall", null=not ok)
    _meshes(get("deflection_margin"), "deflection_margin", _margin, mesh_names)
    F.string(get("regime"), "regime", choices=REGIMES)
    F.integer(get("period"), "period", null=True, minimum=1)
    F.string(get("symmetry"), "symmetry", choices=SYMMETRIES)
    _verdict(get("verdict"), rec)
    _imbalance(get("imbalance"))
    F.number(get("imbalance_rms"), "imbalance_rms", null=True, minimum=0.0)
    t0 = F.number(get("scaled_from_torque"), "scaled_from_torque", null=True)
    lam = F.number(get("scale_factor"), "scale_factor", null=True, positive=True)
    if (t0 is None) != (lam is None):
        raise F.FieldError("scale_factor", "must be set exactly when scaled_from_torque is, got "
                                           f"{F.describe(lam)} with {F.describe(t0)}")
    F.strings(get("notes"), "notes")
    _final_state(get("final_state"), n_free)
    F.mapping(get("cost"), "cost")
    return rec
