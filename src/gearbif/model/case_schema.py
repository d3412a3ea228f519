"""Every table and key of a case file: type, unit, default, allowed range and meaning.

This is the one declaration of the case-file format. The reader
(:mod:`gearbif.model.casefile`) accepts exactly these keys, checks each value
with its :class:`~gearbif.model.case_values.ValueKind` and fills in its
default; the reference ``docs/CASE_FILE.md`` is generated from it
(``python -m gearbif.model.casefile_doc`` or ``gearbif case reference``) and
``gearbif case show`` writes each key's unit as a comment. Rules that tie
several keys together (one phase per planet, ``stiffness_table`` replacing
``mean_stiffness``, ...) are enforced by the reader and stated in the notes of
their table here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import limits
from .case_values import (Array, ArrayOrWord, Boolean, Choice, Integer, Number, Patterns,
                          TableKind, Text, ValueKind, Zero)

REQUIRED = type("Required", (), {"__repr__": lambda self: "REQUIRED"})()
"""Default of a key that must be given."""

PHASE_FROM_TEETH = "from_teeth"
"""``phase = "from_teeth"``: the Parker-Lin phases of the tooth counts and planet angles."""

DAMPING_KINDS = ("none", "modal", "rayleigh")
MESH_DAMPING = ("always", "contact")
MAX_MODAL_RATIOS = 3 * limits.MAX_PLANETS + 9
"""Modal damping ratios: at most one per coordinate of the largest model."""


@dataclass(frozen=True)
class Key:
    """One key of a table.

    Attributes
    ----------
    name : str
    value : ValueKind
        Checks the value and describes its type, unit and allowed range.
    meaning : str
        What it is (Markdown, for the reference).
    default : Any
        The value used when the key is absent (:data:`REQUIRED`: it must be given).
    default_text : str or None
        The default in words, where the value alone does not say it (None:
        the default value itself).
    comment : str
        Extra words after the unit in the comments of ``gearbif case show``.
    """

    name: str
    value: ValueKind
    meaning: str
    default: Any = REQUIRED
    default_text: str | None = None
    comment: str = ""

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    @property
    def unit(self) -> str:
        return self.value.unit

    def describe_default(self) -> str:
        """The default for the reference."""
        if self.default_text is not None:
            return self.default_text
        if self.required:
            return "required"
        d = self.default
        if isinstance(d, bool):
            return f"`{str(d).lower()}`"
        if isinstance(d, str):
            return f'`"{d}"`' if d else "empty"
        if isinstance(d, tuple):
            return "`[]`" if not d else f"`{list(d)}`"
        if isinstance(d, float):
            return f"`{d:g}`"
        return f"`{d}`"

    def unit_comment(self) -> str:
        """The comment ``gearbif case show`` writes after the key ('' for none)."""
        return ", ".join(p for p in (self.unit, self.comment) if p)


@dataclass(frozen=True)
class Table:
    """A table of a case file, for one or several paths with the same keys.

    ``required``: the table must be present. ``notes``: rules across keys
    (Markdown). ``hints``: the explanation given for a known wrong key.
    """

    paths: tuple[str, ...]
    meaning: str
    keys: tuple[Key, ...]
    required: bool = True
    notes: tuple[str, ...] = ()
    hints: tuple[tuple[str, str], ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(k.name for k in self.keys)

    def key(self, name: str) -> Key:
        for k in self.keys:
            if k.name == name:
                return k
        raise KeyError(f"{self.paths[0]}: no key {name!r} in the schema")

    @property
    def hint_map(self) -> dict[str, str]:
        return dict(self.hints)


# --------------------------------------------------------------------------- value kinds
_MASS = Number("mass", "positive")
_LENGTH = Number("length", "positive")
_FRACTION = Number(interval=(0.0, 1.0, True, False), wanted="a number in [0, 1)")
_HARMONICS = Array(Number("harmonic"), limits.MAX_HARMONICS, "harmonics")
_ERRORS = Array(Number("error"), limits.MAX_HARMONICS, "harmonics")
_TEETH = Integer(limits.MAX_TEETH,
                 lambda v, path: limits.check_count(v, path, limits.MAX_TEETH, "teeth"))
_BEARING = ("bearing_stiffness", "torsional_stiffness", "bearing_damping", "torsional_damping")


def _body_keys(body: str) -> tuple[Key, ...]:
    carrier, planet = body == "carrier", body == "planet"
    radius = Key("radius", _LENGTH,
                 "Carrier radius r_c: the centre distance sun-planet (the reference radius of "
                 "the carrier rotation, u_c = r_c θ_c).",
                 comment="centre distance") if carrier else \
        Key("base_radius", _LENGTH,
            f"Base radius r_b of the {body}: rotations are carried as arc lengths u = r_b θ.")
    where = "to the carrier, x and y" if planet else "to ground, x and y"
    if planet:
        torsion = (Key("torsional_stiffness", Zero("planets have no torsional bearing, k_pu = 0",
                                                   "N m/rad"),
                       "Planets turn freely on their pins: 0 or absent.", 0.0),
                   Key("torsional_damping", Zero("planets have no torsional bearing, k_pu = 0",
                                                 "N m s/rad"),
                       "0 or absent (no torsional bearing).", 0.0))
    else:
        torsion = (Key("torsional_stiffness", Number("torsional_stiffness", "nonnegative"),
                       f"Torsional bearing stiffness of the {body} to ground (acts on u as "
                       f"k_t / r²).", 0.0),
                   Key("torsional_damping", Number("torsional_damping", "nonnegative"),
                       f"Torsional bearing damper of the {body}, added to the damping model.",
                       0.0))
    inertia_of = "r_c" if carrier else "r_b"
    return (
        Key("mass", _MASS, f"Mass m of the {body}" + (" (each planet)." if planet else ".")),
        Key("inertia_over_r2", _MASS,
            f"Moment of inertia over the squared radius, I / {inertia_of}² (the mass of the "
            f"rotation coordinate u).", comment=f"I / {inertia_of}^2"),
        radius,
        Key("bearing_stiffness", Number("stiffness", "nonnegative"),
            f"Translational bearing stiffness, {where}.", 0.0),
        torsion[0],
        Key("bearing_damping", Number("damping", "nonnegative"),
            f"Translational bearing damper ({where}), added to the damping model.", 0.0),
        torsion[1],
    )


def _body_table(body: str) -> Table:
    if body == "carrier":
        hints = (("base_radius", "the carrier has 'radius'"),)
    else:
        hints = (("radius", f"the {body} has 'base_radius'; only the carrier has 'radius'"),)
    meaning = {"sun": "The sun gear (input).", "ring": "The ring gear.",
               "carrier": "The carrier (planet pins).",
               "planet": "Every planet (all planets are identical)."}[body]
    return Table((f"bodies.{body}",), meaning, _body_keys(body), hints=hints)


# --------------------------------------------------------------------------- the tables
TOP = Table(
    ("",), "The top level of the file.",
    (Key("name", Text(), "Name of the case (in results, reports and provenance)."),
     Key("description", Text(multiline=True),
         "Free text; its first line is the summary `gearbif cases` prints.", ""),
     Key("gearbox", TableKind("gearbox"), "Number of planets, their angles, tooth counts."),
     Key("bodies", TableKind("bodies"), "Masses, inertias, radii and bearings."),
     Key("meshes", TableKind("meshes"), "Mesh stiffness, backlash, phasing, errors."),
     Key("damping", TableKind("damping"), "The damping model.", None, "no damping"),
     Key("load", TableKind("load"), "The sun torque.", None, "no load"),
     Key("constraints", TableKind("constraints"),
         "Locked coordinates, quasi-static condensation.", None,
         "nothing locked or condensed")))

GEARBOX = Table(
    ("gearbox",), "The planetary arrangement.",
    (Key("planets", Integer(limits.MAX_PLANETS, limits.check_planets), "Number of planets N."),
     Key("planet_angles_deg", Array(Number("angle"), limits.MAX_PLANETS, "entries"),
         "Planet position angles ψ_n, counter-clockwise from planet 1, one per planet, "
         "distinct modulo 360°.", None, "equally spaced: ψ_n = 360° (n − 1) / N"),
     Key("sun_teeth", _TEETH, "Tooth count Z_s of the sun.", None, "not given"),
     Key("planet_teeth", _TEETH, "Tooth count Z_p of each planet.", None, "not given"),
     Key("ring_teeth", _TEETH, "Tooth count Z_r of the ring.", None, "not given")),
    notes=("The tooth counts are needed only to convert sun speeds to mesh frequencies "
           "(`gearbif map --rpm`: f_m = rpm / 60 · Z_s Z_r / (Z_s + Z_r)) and for "
           "`phase = \"from_teeth\"`.",))

BODIES = Table(("bodies",), "One table per body.",
               tuple(Key(b, TableKind(f"bodies.{b}"), m) for b, m in (
                   ("sun", "The sun gear."), ("ring", "The ring gear."),
                   ("planet", "Every planet."), ("carrier", "The carrier."))),
               notes=("The base radii and the carrier radius are tied by the mesh geometry: "
                      "r_c cos α_s = r_bs + r_bp and r_c cos α_r = r_br − r_bp (α: the "
                      "pressure angles of `[meshes.*]`). A case that breaks either by more than "
                      "a relative 1e-3 is read, with a warning naming both sides.",))

MESHES = Table(("meshes",), "One table per mesh family.",
               (Key("sun_planet", TableKind("meshes.sun_planet"),
                    "The sun-planet meshes (one per planet)."),
                Key("ring_planet", TableKind("meshes.ring_planet"),
                    "The ring-planet meshes (one per planet).")))

_PHASE_NOTE = (
    "`phase = \"from_teeth\"` computes the phases of Parker & Lin (J. Mech. Des. 126, 2004) "
    "from `gearbox.sun_teeth`, `gearbox.ring_teeth` and the planet angles: sun-planet "
    "γ_sn = frac(Z_s ψ_n / 2π), ring-planet γ_rn = frac(−Z_r ψ_n / 2π) (no offset between "
    "the sun-planet and ring-planet meshes of one planet; give explicit values for one). "
    "It needs both tooth counts. `gearbif case show` writes the computed values.")

MESH = Table(
    ("meshes.sun_planet", "meshes.ring_planet"),
    "One family of meshes (the same for every planet).",
    (Key("pressure_angle_deg", Number(interval=(0.0, 90.0, False, False),
                                      wanted="a number of degrees in (0, 90)", unit_name="deg"),
         "Working pressure angle α of the mesh."),
     Key("mean_stiffness", Number("mesh_stiffness", "positive"),
         "Mean mesh stiffness k̄. Required unless `stiffness_table` is given (then absent).",
         default_text="required without `stiffness_table`"),
     Key("cos", _HARMONICS,
         "Stiffness harmonics a_h, h = 1..H: k(t) = k̄ + Σ a_h cos(h(ω_m t − 2πγ)) + "
         "b_h sin(h(ω_m t − 2πγ)). Same length as `sin`; absent with `stiffness_table`.", (),
         "`[]` (constant stiffness)", "harmonics 1..H"),
     Key("sin", _HARMONICS, "Stiffness harmonics b_h, h = 1..H (same length as `cos`).", (),
         "`[]`", "harmonics 1..H"),
     Key("half_backlash", Number("backlash", "nonnegative"),
         "Half backlash b: the dead zone g(Δ) = Δ − b (Δ ≥ b), 0 (|Δ| < b), Δ + b (Δ ≤ −b).",
         0.0, "`0` (no dead zone: a linear time-varying mesh)"),
     Key("phase", ArrayOrWord(Array(_FRACTION, limits.MAX_PLANETS, "entries"),
                              PHASE_FROM_TEETH),
         "Mesh phase γ_n of each planet's mesh: the fraction of a mesh period by which it lags "
         "the mesh of planet 1, one per planet; or `\"from_teeth\"`.", None,
         "all in phase (γ_n = 0)", "fractions of a mesh period"),
     Key("damping", Number("damping", "nonnegative"),
         "Explicit viscous mesh damper along the line of action.", 0.0),
     Key("error_mean", Number("error"), "Mean static transmission error e̅.", 0.0),
     Key("error_cos", _ERRORS,
         "Static transmission error harmonics (cos), same phasing as the stiffness; the mesh "
         "force is k(t) g(Δ − e(t)). Same length as `error_sin`.", (), "`[]`",
         "harmonics 1..He"),
     Key("error_sin", _ERRORS, "Static transmission error harmonics (sin).", (), "`[]`",
         "harmonics 1..He"),
     Key("stiffness_table", TableKind("meshes.*.stiffness_table"),
         "Load-dependent stiffness instead of `mean_stiffness`, `cos`, `sin`.", None,
         "absent (stiffness independent of the load)")),
    notes=("`cos` and `sin` must have the same length, as must `error_cos` and `error_sin`.",
           "`phase` needs one value per planet.",
           "The mesh stiffness must stay positive over the whole mesh cycle (checked on the "
           "Fourier series, every row of a stiffness table included).",
           _PHASE_NOTE))

STIFFNESS_TABLE = Table(
    ("meshes.*.stiffness_table",),
    "Mesh stiffness coefficients tabulated over the sun torque (`[meshes.sun_planet."
    "stiffness_table]`, `[meshes.ring_planet.stiffness_table]`). Each coefficient is "
    "interpolated in T: a not-a-knot cubic spline for 4 or more torques, the parabola "
    "through 3, the line through 2, a constant for 1.",
    (Key("torque", Array(Number("table_torque", "nonnegative")), "Sun torques of the rows, "
         "strictly ascending, at least one."),
     Key("mean", Array(Number("mesh_stiffness", "positive")),
         "Mean mesh stiffness k̄ at each torque (one per torque)."),
     Key("cos", Array(_HARMONICS), "Harmonics a_h at each torque: one row of H values per "
         "torque.", None, "absent (no harmonics)", "one row of harmonics per torque"),
     Key("sin", Array(_HARMONICS), "Harmonics b_h, the same shape as `cos`.", None,
         "absent (no harmonics)", "one row of harmonics per torque"),
     Key("extrapolate", Boolean(), "Allow torques outside [first, last] torque (the end "
         "polynomials are continued); without it such a torque is refused.", False)),
    required=False,
    notes=("With a table the mesh has no `mean_stiffness`, `cos` or `sin`; a case read from a "
           "file holds the values at `load.sun_torque` there.",))

DAMPING = Table(
    ("damping",), "The damping model: modal ratios, Rayleigh damping or none.",
    (Key("kind", Choice(DAMPING_KINDS), "The damping model; optional, it follows from the keys "
         "given (and must agree with them).", None, "implied: `modal` with `modal_ratios`, "
         "`rayleigh` with `rayleigh`, else `none`"),
     Key("modal_ratios", Array(_FRACTION, MAX_MODAL_RATIOS, "ratios"),
         "Modal damping ratios ζ_i of the elastic modes in ascending frequency, the last "
         "repeating for the higher modes: C = M Φ diag(2 ζ_i ω_i) Φᵀ M.", None, "absent",
         "per mode, ascending; the last repeats"),
     Key("rayleigh", TableKind("damping.rayleigh"), "Rayleigh damping C = α M + β K.", None,
         "absent"),
     Key("mesh_damping", Choice(MESH_DAMPING),
         "`\"always\"`: the mesh dampers act at all times (the paper's equations); "
         "`\"contact\"`: only while the teeth are in contact.", "always")),
    required=False,
    notes=("Give either `modal_ratios` (at least one ratio) or `rayleigh`, not both.",))

RAYLEIGH = Table(
    ("damping.rayleigh",), "Rayleigh damping C = α M + β K (may be an inline table).",
    (Key("alpha", Number("rayleigh_alpha", "nonnegative"), "Mass-proportional coefficient α."),
     Key("beta", Number("rayleigh_beta", "nonnegative"),
         "Stiffness-proportional coefficient β (with the mean mesh stiffness).")),
    required=False)

LOAD = Table(
    ("load",), "The static load.",
    (Key("sun_torque", Number("torque", "nonnegative", sign_reason=limits.REVERSE_DRIVE),
         "Sun torque T_s driving the gear set (the static equilibrium); commands take it as "
         "the default `--torque`. Reverse drive (T_s < 0) is not supported.", 0.0),),
    required=False)

CONSTRAINTS = Table(
    ("constraints",), "Coordinates held at zero (reduced models).",
    (Key("locked", Patterns(
        "`BODY.AXIS` patterns: BODY `sun`, `ring`, `carrier`, `planet` (every planet) or "
        "`planetK` (K = 1..N); AXIS `x`, `y`, `theta` or `*` (all three)"),
        "Locked degrees of freedom, e.g. `[\"ring.*\", \"planet.x\"]` (duplicates merged).",
        (), "`[]` (nothing locked)"),
     Key("condense_above_hz", Number("cutoff_frequency", "positive"),
         "Condense quasi-statically the coordinates that carry the modes above this frequency "
         "(of the linearised model, all meshes in contact): they lose their inertia and damping "
         "and follow the static balance of their rows in every contact state (Guyan reduction "
         "per contact state). Removes stiff support modes (e.g. the ring rotation at 183 kHz "
         "of the paper case) that set the explicit integrator's step. Each such mode must be "
         "carried by one coordinate; `gearbif case check` prints the condensed coordinates and "
         "the shift of the remaining natural frequencies (the reduction's error).",
         None, "absent (nothing condensed)"),),
    required=False)

TABLES: tuple[Table, ...] = (TOP, GEARBOX, BODIES, *(_body_table(b) for b in
                                                   ("sun", "ring", "planet", "carrier")),
                             MESHES, MESH, STIFFNESS_TABLE, DAMPING, RAYLEIGH, LOAD, CONSTRAINTS)
"""Every table, in the order of the reference."""

_BY_PATH = {path: table for table in TABLES for path in table.paths}


def table(path: str) -> Table:
    """The table declared for ``path`` (``"bodies.sun"``, ``"meshes.ring_planet"``, ...)."""
    if path in _BY_PATH:
        return _BY_PATH[path]
    parts = path.split(".")
    if len(parts) == 3 and parts[0] == "meshes":   # meshes.NAME.stiffness_table
        return _BY_PATH[f"meshes.*.{parts[2]}"]
    raise KeyError(f"no table {path!r} in the case-file schema")


def key_paths() -> list[str]:
    """Every key path of the schema (``gearbox.planets``, ``meshes.*.stiffness_table.torque``)."""
    out = []
    for t in TABLES:
        for path in t.paths:
            out += [f"{path}.{k.name}" if path else k.name for k in t.keys]
    return out
