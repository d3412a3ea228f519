"""The limits of valid input: what the model can represent and the integrators can compute.

Every bound here is a refusal with a one-line :class:`CaseError` naming the
field, the value and the allowed range. They follow three rules.

Physical ranges of case-file values
    Each range reaches at least three orders of magnitude beyond any gear set
    built (radii of micro-gears to mill girth gears, masses of a milligram to
    ten thousand tonnes, stiffnesses far above steel blocks), so no real case is
    refused, while every product the model forms (k x, k / m, T / r, m r^2,
    k_t / r^2) stays below about 1e40, far from the overflow of double precision
    (1.8e308). See :data:`RANGES`.
Small displacements
    The mesh deflections (paper Eq. 3) are linearised about the nominal
    geometry, so every displacement from it (static or initial) must stay below
    :data:`DISPLACEMENT_FRACTION` (10 %) of the smallest radius of the case;
    initial velocities below that length times the fastest rate of the model
    (the kinetic energy of the stiffest mode at that amplitude).
What the explicit integrators resolve
    Double precision carries 16 digits: a relative tolerance below
    :data:`RTOL_MIN` = 100 machine epsilons (2.2e-14, the floor scipy's
    ``solve_ivp`` also applies) buys no accuracy (measured on the paper's
    rotational model over 20 mesh periods: the error stops falling at 3e-13
    with DOP853 and 2.5e-12 with DP5 from rtol 1e-13 on) while the step count
    grows until the run never ends (DOP853 reaches 3e6 steps in 2 mesh periods
    at rtol 1e-18). The steps per mesh period grow like f_fast / f_m (measured:
    2 to 6 steps per mesh period per unit of f_fast / f_m on the paper's models,
    f_fast the fastest rate of the linearised model), so the mesh frequency must
    lie within :data:`FREQUENCY_RATIO` (1e4) of f_fast: below, one mesh period
    costs 2e4 to 6e4 steps and more; above, the mesh excitation moves the gear by
    about (f_fast / f_m)^2 < 1e-8 of its static deflection, the default
    tolerance (and at 1e300 Hz, 1 / f_m^2 underflows to 0).

Memory is estimated before anything is allocated (:func:`model_memory_bytes`;
the simulation output in :class:`gearbif.integrate.result.SimulationOptions`).
"""

from __future__ import annotations

import math
import numbers
import re

import numpy as np

from .case import CaseError

# --------------------------------------------------------------------------- case-file ranges
#: (low, high, unit) of every kind of case-file value; ``low`` is inclusive
#: unless the value must be positive (then the checker says so).
RANGES: dict[str, tuple[float, float, str]] = {
    "length": (1e-5, 1e2, "m"),                  # radii: 10 µm to 100 m
    "mass": (1e-6, 1e7, "kg"),                   # masses and I / r^2
    "stiffness": (0.0, 1e14, "N/m"),             # bearings
    "mesh_stiffness": (1e3, 1e14, "N/m"),        # mean mesh stiffness
    "harmonic": (-1e14, 1e14, "N/m"),            # stiffness harmonics a_h, b_h
    "torsional_stiffness": (0.0, 1e14, "N m/rad"),
    "damping": (0.0, 1e11, "N s/m"),             # above critical for 1e14 N/m on 1e7 kg
    "torsional_damping": (0.0, 1e11, "N m s/rad"),
    "rayleigh_alpha": (0.0, 1e6, "1/s"),
    "rayleigh_beta": (0.0, 1e-1, "s"),
    "backlash": (0.0, 1e-2, "m"),                # half backlash: 10 mm
    "error": (-1e-2, 1e-2, "m"),                 # static transmission error
    "torque": (0.0, 1e9, "N m"),                 # sun torque (no reverse drive, see check_torque)
    "table_torque": (0.0, 1e9, "N m"),
    "angle": (-720.0, 720.0, "deg"),             # planet position angles
    "cutoff_frequency": (1.0, 1e9, "Hz"),        # modes condensed above it
}

MAX_PLANETS = 100
"""Planets per case: real gear sets carry 3 to about 12; 100 planets build in 2 s."""

MAX_TEETH = 100_000
"""Tooth counts (a 10 m ring gear at a 0.3 mm module)."""

MAX_HARMONICS = 1000
"""Fourier harmonics per series (each costs work in every right-hand side)."""

MAX_NESTING = 32
"""Arrays and inline tables nested in a case file (a case needs at most 5)."""

MODEL_MATRIX_COPIES = 16
"""Peak memory of :func:`build_model` in n x n float64 matrices, n = 3N + 9
(measured with tracemalloc: 11.4 to 12.7 for 30 to 150 planets; 22 for 3
planets, where the fixed overheads count, 60 kB)."""

DISPLACEMENT_FRACTION = 0.1
"""Displacements from the nominal geometry: at most this fraction of the smallest radius."""

FREQUENCY_RATIO = 1e4
"""The mesh frequency must lie in [f_fast / FREQUENCY_RATIO, f_fast * FREQUENCY_RATIO]."""

RTOL_MIN = 100 * float(np.finfo(float).eps)
"""Smallest relative tolerance (100 machine epsilons, 2.2e-14)."""

GEOMETRY_RTOL = 1e-3
"""Relative tolerance of the mesh geometry r_c cos(alpha_s) = r_bs + r_bp and
r_c cos(alpha_r) = r_br - r_bp before a case is warned about.

Gear data are printed with 3 to 5 significant digits: the paper's case (r_c =
88.9 mm, base diameters to 0.01 mm, pressure angles to 0.01 deg) satisfies both
to 1.3e-5 and 2.9e-5, and rounding a radius to 3 significant digits moves a side
by up to 5.6e-4. A difference above 1e-3 is more than rounding: 0.13 deg of the
sun-planet pressure angle (0.16 deg ring-planet) or 0.08 mm on 80 mm.
"""


def fmt(value: float) -> str:
    """A number for a message: ``%g`` with four significant digits."""
    return f"{value:.4g}"


def describe_bytes(n: float) -> str:
    """``n`` bytes in the largest unit that keeps it >= 1 (e.g. ``86 TB``)."""
    for unit, size in (("EB", 1e18), ("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6),
                       ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} bytes"


def check_range(value: float, path: str, kind: str, positive: bool = False) -> float:
    """``value`` if it lies in ``RANGES[kind]`` (and is > 0 with ``positive``), else CaseError.

    The message is ``path: out of range, got VALUE (allowed LOW to HIGH UNIT)``.
    """
    lo, hi, unit = RANGES[kind]
    low_ok = value > lo if positive and lo == 0.0 else value >= lo
    if not (low_ok and value <= hi):
        low = f"more than {fmt(lo)}" if positive and lo == 0.0 else fmt(lo)
        raise CaseError(f"{path}: out of range, got {fmt(value)} {unit} "
                        f"(allowed {low} to {fmt(hi)} {unit})")
    return value


REVERSE_DRIVE = ("reverse drive is not supported: the static equilibrium and the mesh-force "
                 "measures assume loaded drive flanks")
"""Why a negative torque is refused (:func:`check_torque`)."""


def check_torque(value: float, path: str) -> float:
    """A sun torque in [0, 1e9] N m: ``path: must be >= 0 N m, got -500 (reverse drive ...)``."""
    if not (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and math.isfinite(value)):
        raise CaseError(f"{path}: must be a finite number of N m, got {value!r}")
    if value < 0:
        raise CaseError(f"{path}: must be >= 0 N m, got {fmt(value)} ({REVERSE_DRIVE})")
    return check_range(float(value), path, "torque")


def check_count(value: int, path: str, most: int, what: str, why: str = "") -> int:
    """``value`` if ``value <= most``, else ``path: too many WHAT, got VALUE (allowed at most ...)``."""
    if value > most:
        raise CaseError(f"{path}: too many {what}, got {value} (allowed at most {most}"
                        + (f"; {why}" if why else "") + ")")
    return value


# --------------------------------------------------------------------------- text
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f]")


def check_printable(text: str, path: str, multiline: bool = False) -> str:
    """Refuse characters that act on a terminal instead of printing.

    A name (``multiline=False``) must be printable as a whole
    (``str.isprintable``: no control, format, e.g. bidirectional overrides, or
    line-separator characters); a description may also hold tabs and line ends
    but no other control character. The message shows the text escaped.
    """
    if multiline:
        bad = _CONTROL.search(text)
        where = bad.start() if bad else -1
    else:
        where = next((i for i, ch in enumerate(text) if not ch.isprintable()), -1)
    if where >= 0:
        shown = text if len(text) <= 40 else text[:37] + "..."
        raise CaseError(f"{path}: must hold printable characters only, got {shown!r} "
                        f"(character {where + 1} is {text[where]!r})")
    return text


def toml_nesting_depth(text: str) -> tuple[int, int]:
    """(deepest nesting of arrays/inline tables, line where it is reached) of TOML ``text``.

    Strings and comments are skipped; table headers count as one or two levels.
    Used to refuse a pathological file before the recursive parser sees it.
    """
    token = re.compile(r'"""(?:\\.|[^\\])*?"""{1,3}|\'\'\'.*?\'\'\'{1,3}|"(?:\\.|[^"\\\n])*"'
                       r"|'[^'\n]*'|#[^\n]*|[\[\]{}]|\n", re.S)
    depth = deepest = 0
    line = where = 1
    for m in token.finditer(text):
        t = m.group()
        if t == "\n":
            line += 1
        elif t in "[{":
            depth += 1
            if depth > deepest:
                deepest, where = depth, line
        elif t in "]}":
            depth = max(depth - 1, 0)
        else:
            line += t.count("\n")
    return deepest, where


# --------------------------------------------------------------------------- memory
def model_memory_bytes(planets: int) -> float:
    """Estimated peak memory of :func:`gearbif.model.gear_model.build_model` [bytes].

    The assembly, the eigen-solution and the damping hold about
    :data:`MODEL_MATRIX_COPIES` dense n x n float64 matrices, n = 3N + 9.
    """
    n = 3 * planets + 9
    return MODEL_MATRIX_COPIES * 8.0 * n * n


def check_planets(planets: int, path: str) -> int:
    """At most :data:`MAX_PLANETS`, the message giving the memory the model would need."""
    return check_count(planets, path, MAX_PLANETS, "planets",
                       f"the model's matrices alone would need about "
                       f"{describe_bytes(model_memory_bytes(planets))}")


# --------------------------------------------------------------------------- stiffness
def fourier_minimum(mean: float, cos, sin) -> tuple[float, float]:
    """Minimum over one period of k(tau) = mean + sum_h a_h cos(2 pi h tau) + b_h sin(2 pi h tau).

    The series is evaluated by FFT on M = 64 (H + 1) equally spaced points (64
    samples per period of the highest harmonic), then every local minimum among
    the eight lowest grid minima is refined by Newton's method on k'(tau) = 0,
    kept when it stays within one grid spacing and lowers k (quadratic
    convergence to the exact minimum of the trigonometric polynomial).

    Returns
    -------
    tau_min : float
        Where the minimum is [mesh cycles, in [0, 1)].
    k_min : float
        The minimum [N/m].
    """
    a = np.asarray(cos, dtype=float)
    b = np.asarray(sin, dtype=float)
    H = a.size
    if H == 0:
        return 0.0, float(mean)
    M = 64 * (H + 1)
    spectrum = np.zeros(M, dtype=complex)
    spectrum[1:H + 1] = a - 1j * b
    values = mean + M * np.fft.ifft(spectrum).real      # k(j / M), j = 0..M-1
    w = 2.0 * np.pi * np.arange(1, H + 1)

    def derivatives(tau: float) -> tuple[float, float, float]:
        c, s = np.cos(w * tau), np.sin(w * tau)
        return (float(mean + c @ a + s @ b), float((c * w) @ b - (s * w) @ a),
                float(-(c * w**2) @ a - (s * w**2) @ b))

    local = np.flatnonzero((values <= np.roll(values, 1)) & (values <= np.roll(values, -1)))
    j_best = int(np.argmin(values))
    best_tau, best_k = j_best / M, float(values[j_best])
    for j in local[np.argsort(values[local])][:8]:
        tau = start = j / M
        for _ in range(20):
            k, d1, d2 = derivatives(tau)
            if not d2 > 0:
                break
            tau -= d1 / d2
            if abs(d1 / d2) < 1e-15 or abs(tau - start) > 1.0 / M:
                break
        if abs(tau - start) <= 1.0 / M:
            k = derivatives(tau)[0]
            if k < best_k:
                best_tau, best_k = tau % 1.0, k
    return float(best_tau), float(best_k)


def check_stiffness_positive(mean: float, cos, sin, path: str, where: str = "") -> None:
    """CaseError when the mesh stiffness k(tau) is not positive over the whole mesh cycle."""
    tau, k_min = fourier_minimum(mean, cos, sin)
    if not k_min > 0:
        raise CaseError(f"{path}: the mesh stiffness must stay positive over the mesh cycle, "
                        f"got a minimum of {fmt(k_min)} N/m at tau = {tau:.4f}{where} "
                        f"(mean {fmt(mean)} N/m; lower the harmonics)")


# --------------------------------------------------------------------------- integration
def check_rtol(value, path: str) -> float:
    """A relative tolerance in [RTOL_MIN, 1), else ``path: ... (allowed 2.2e-14 <= rtol < 1)``."""
    number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (number and math.isfinite(value) and RTOL_MIN <= value < 1):
        problem = ("below what double precision can deliver" if number and 0 < value < RTOL_MIN
                   else "must be a relative tolerance")
        raise CaseError(f"{path}: {problem}, got {value!r} (allowed {RTOL_MIN:.2g} <= rtol < 1; "
                        f"the lower limit is 100 machine epsilons)")
    return float(value)


def mesh_frequency_range(fastest_rate_hz: float) -> tuple[float, float]:
    """(lowest, highest) mesh frequency [Hz] a model of that fastest rate can be run at."""
    return fastest_rate_hz / FREQUENCY_RATIO, fastest_rate_hz * FREQUENCY_RATIO


def displacement_limit(case) -> float:
    """Largest displacement from the nominal geometry of ``case`` [m]: 10 % of its smallest radius."""
    return DISPLACEMENT_FRACTION * float(min(b.radius for b in (case.sun, case.ring, case.planet,
                                                                  case.carrier)))
