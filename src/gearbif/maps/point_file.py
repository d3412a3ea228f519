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

POINT_FORMAT = "gearbif-map-point"
DIRECTIONS = ("up", "down")
STARTS = ("equilibrium", "previous")
REGIMES = ("periodic", "quasiperiodic", "chaotic", "not_settled")
"""The regimes of :func:`gearbif.analysis.classify.classify_regime` (a test checks they agree)."""
CONTACT_KINDS = ("drive", "separated", "back")
LATER_FIELDS = ("deflection_margin", "scaled_from_torque", "scale_factor")
"""Fields added after the first stores were written: missing means null."""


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


def _classification(value, rec):
    if F.mapping(value, "classification", null=True) is None:
        return
    regime = F.string(F.required(value, "regime", "classification."), "classification.regime",
                      choices=REGIMES)
    period = F.integer(value.get("period"), "classification.period", null=True, minimum=1)
    if (regime, period) != (rec["regime"], rec["period"]):
        raise F.FieldError("regime", f"must equal classification.regime/period "
                                     f"({regime!r}, {period!r}), got ({rec['regime']!r}, "
                                     f"{rec['period']!r})")
    F.number(value.get("confidence"), "classification.confidence", null=True, minimum=0.0,
             maximum=1.0)
    F.strings(value.get("rules", []), "classification.rules")
    F.mapping(value.get("evidence", {}), "classification.evidence", null=True)
    F.string(value.get("status", ""), "classification.status")


def _lyapunov(value):
    if F.mapping(value, "lyapunov", null=True) is None:
        return
    for key in ("largest", "error", "per_period"):
        F.number(value.get(key), f"lyapunov.{key}", null=True)
    F.integer(F.required(value, "periods", "lyapunov."), "lyapunov.periods", minimum=0)
    F.string(F.required(value, "status", "lyapunov."), "lyapunov.status")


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
    dict : ``rec`` (with the later fields defaulted to null).
    """
    if not isinstance(rec, dict):
        raise F.FieldError("(the record)", f"must be a JSON object, got {F.describe(rec)}")
    F.check_finite_everywhere(rec)
    for key in LATER_FIELDS:
        rec.setdefault(key, None)
    get = lambda key: F.required(rec, key)  # noqa: E731
    F.string(get("format"), "format", choices=(POINT_FORMAT,))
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
    _meshes(rec["deflection_margin"], "deflection_margin", _margin, mesh_names)
    F.string(get("regime"), "regime", null=True, choices=REGIMES)
    F.integer(get("period"), "period", null=True, minimum=1)
    _classification(get("classification"), rec)
    _lyapunov(get("lyapunov"))
    _imbalance(get("imbalance"))
    F.number(get("imbalance_rms"), "imbalance_rms", null=True, minimum=0.0)
    t0 = F.number(rec["scaled_from_torque"], "scaled_from_torque", null=True)
    lam = F.number(rec["scale_factor"], "scale_factor", null=True, positive=True)
    if (t0 is None) != (lam is None):
        raise F.FieldError("scale_factor", "must be set exactly when scaled_from_torque is, got "
                                           f"{F.describe(lam)} with {F.describe(t0)}")
    F.strings(get("notes"), "notes")
    _final_state(get("final_state"), n_free)
    F.mapping(get("cost"), "cost")
    return rec
