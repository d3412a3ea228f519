"""Immutable description of a planetary gear case (what a case file holds).

A :class:`Case` is pure data in SI units. It is produced by
:func:`gearbif.model.casefile.load_case` (TOML) or built in Python, and turned
into the flat arrays the kernels use by :func:`gearbif.model.assembly.build_model`.

Coordinates
-----------
Every body has three degrees of freedom in the fixed frame, in the order of the
paper's Table 7: sun, ring, planet 1..N, carrier, each ``(x, y, theta)``.
Inside the model the rotation is carried as the arc length ``u = r * theta``
(metres; ``r`` the base radius, for the carrier its radius), so that the mass
matrix is ``diag(m, m, I / r**2)`` in kilograms throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # stiffness_table imports CaseError from here
    from .stiffness_table import StiffnessTable

BODY_NAMES = ("sun", "ring", "planet", "carrier")
AXES = ("x", "y", "theta")


class CaseError(ValueError):
    """A case (file or object) is invalid; the message names the field."""


class CaseWarning(UserWarning):
    """A case is valid but probably not what was meant (the message names the fields)."""


def equally_spaced_angles_deg(planets: int) -> tuple[float, ...]:
    """Planet angles psi_n = 360 (n - 1) / N [deg], n = 1..N (the default arrangement)."""
    return tuple(360.0 * n / planets for n in range(planets))


@dataclass(frozen=True)
class Body:
    """A rigid gear body with its bearing to ground (planets: to the carrier).

    Parameters
    ----------
    mass : float
        Mass m [kg].
    inertia_over_r2 : float
        Moment of inertia divided by the squared radius, I / r^2 [kg].
    radius : float
        Base radius r_b [m]; for the carrier the carrier radius r_c (centre
        distance sun-planet).
    bearing_stiffness : float
        Translational bearing stiffness, x and y [N/m].
    torsional_stiffness : float
        Torsional bearing stiffness [N m/rad] (planets: ignored, must be 0).
    bearing_damping : float
        Translational bearing damper [N s/m], added to the damping model.
    torsional_damping : float
        Torsional bearing damper [N m s/rad].
    """

    mass: float
    inertia_over_r2: float
    radius: float
    bearing_stiffness: float = 0.0
    torsional_stiffness: float = 0.0
    bearing_damping: float = 0.0
    torsional_damping: float = 0.0

    @property
    def inertia(self) -> float:
        """Moment of inertia I = (I/r^2) r^2 [kg m^2]."""
        return self.inertia_over_r2 * self.radius**2


@dataclass(frozen=True)
class Mesh:
    """One family of meshes (sun-planet or ring-planet), identical for all planets.

    The stiffness of the mesh of planet n is the Fourier series (ERRATA item 5)

    .. math::
        k_n(t) = \\bar k + \\sum_{h=1}^{H} a_h \\cos(h(\\omega_m t - 2\\pi\\gamma_n))
                 + b_h \\sin(h(\\omega_m t - 2\\pi\\gamma_n))

    and the mesh force is ``k_n(t) g(Delta - e_n(t))`` with the dead zone ``g``
    of half-width ``half_backlash`` and the static transmission error ``e_n``
    (a Fourier series with the same phasing, zero by default).

    Parameters
    ----------
    pressure_angle_deg : float
        Working pressure angle [deg].
    mean_stiffness : float
        Mean mesh stiffness k-bar [N/m].
    cos, sin : tuple of float
        Harmonic coefficients a_h, b_h, h = 1..H [N/m] (same length).
    half_backlash : float
        Half backlash b [m] (0: no dead zone, a linear time-varying mesh).
    phase : tuple of float or None
        Mesh phase gamma_n per planet [fraction of a mesh period]; None = in phase.
    damping : float
        Explicit viscous mesh damper c along the line of action [N s/m].
    error_mean : float
        Mean static transmission error [m].
    error_cos, error_sin : tuple of float
        Static transmission error harmonics [m].
    stiffness_table : StiffnessTable or None
        Load-dependent stiffness (:mod:`gearbif.model.stiffness_table`): the
        coefficients over the sun torque. When given, the model evaluates the
        table at the torque it runs at and ``mean_stiffness``, ``cos``, ``sin``
        are only the values at the case torque (filled in by the case-file
        reader; a case changed in Python may hold stale values there, the model
        never reads them).
    """

    pressure_angle_deg: float
    mean_stiffness: float
    cos: tuple[float, ...] = ()
    sin: tuple[float, ...] = ()
    half_backlash: float = 0.0
    phase: tuple[float, ...] | None = None
    damping: float = 0.0
    error_mean: float = 0.0
    error_cos: tuple[float, ...] = ()
    error_sin: tuple[float, ...] = ()
    stiffness_table: "StiffnessTable | None" = None

    @property
    def has_transmission_error(self) -> bool:
        """True when any transmission error coefficient is non-zero."""
        return self.error_mean != 0 or any(v != 0 for v in self.error_cos) \
            or any(v != 0 for v in self.error_sin)

    @property
    def harmonics(self) -> int:
        """Number of stiffness harmonics H."""
        return len(self.cos)


@dataclass(frozen=True)
class Damping:
    """Damping model.

    ``kind`` is ``"modal"`` (ratios per mode ascending, the last repeating;
    C = M Phi diag(2 zeta_i omega_i) Phi^T M with mass-normalised Phi of the
    linearised model), ``"rayleigh"`` (C = alpha M + beta K) or ``"none"``.
    ``mesh_damping`` is ``"always"`` (the paper) or ``"contact"``: the mesh
    dampers (explicit ``Mesh.damping`` and the beta*k-bar part of Rayleigh
    damping) act only while the teeth are in contact. A modal matrix has no mesh
    part and always acts.
    """

    kind: str = "none"
    modal_ratios: tuple[float, ...] = ()
    rayleigh_alpha: float = 0.0
    rayleigh_beta: float = 0.0
    mesh_damping: str = "always"


@dataclass(frozen=True)
class Case:
    """A complete planetary gear case in SI units."""

    name: str
    planets: int
    sun: Body
    ring: Body
    carrier: Body
    planet: Body
    sun_planet: Mesh
    ring_planet: Mesh
    damping: Damping = field(default_factory=Damping)
    sun_torque: float = 0.0
    planet_angles_deg: tuple[float, ...] | None = None
    locked: tuple[str, ...] = ()
    condense_above_hz: float | None = None
    description: str = ""
    sun_teeth: int | None = None
    planet_teeth: int | None = None
    ring_teeth: int | None = None

    def angles_deg(self) -> tuple[float, ...]:
        """Planet position angles psi_n [deg] (default: equally spaced from 0)."""
        if self.planet_angles_deg is not None:
            return tuple(self.planet_angles_deg)
        return equally_spaced_angles_deg(self.planets)

    def with_(self, **changes) -> "Case":
        """A copy with some fields replaced (``dataclasses.replace``)."""
        return replace(self, **changes)

    def dof_names(self) -> tuple[str, ...]:
        """Names of all 3N+9 coordinates in Table 7 order, e.g. ``planet2.y``."""
        bodies = ["sun", "ring"] + [f"planet{n + 1}" for n in range(self.planets)] + ["carrier"]
        return tuple(f"{b}.{a}" for b in bodies for a in AXES)
