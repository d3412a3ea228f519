"""Bearing forces, dynamic imbalance and cyclic symmetry of a planetary gear response.

For equally spaced, in-phase planets the loaded gear is balanced: the N mesh
forces on the sun (and on the ring, and the planet bearing forces on the carrier)
add up to a pure torque, so the central bearings carry no force. A response that
keeps the cyclic symmetry (every planet doing the same thing, shifted by its mesh
phase) stays balanced; when the symmetry breaks (chaos, Masoumi et al. 2015) the
central bodies whirl and their bearings carry a dynamic imbalance force.

Bearing force
-------------
The force a central body b (sun, ring, carrier) puts on its bearing is that of
the bearing element, spring plus explicit damper, on the body's x, y:

.. math:: F_b = k_b\\, (x_b, y_b) + c_b\\, (\\dot x_b, \\dot y_b)

(``Body.bearing_stiffness`` k_b, ``Body.bearing_damping`` c_b; absolute
displacements measured from the undeflected position; a locked coordinate is 0).
Modal (or Rayleigh) damping is a matrix over all coordinates with no element
behind it, so it has no bearing-local part. Its share on the body is reported
separately as ``distributed``: the block of the distributed damping matrix
``C_d = C - C_bearing - C_mesh`` (all damping except the explicit bearing and
mesh dampers) on the body's own translational rows and columns,

.. math:: F_{b,d} = C_d[b_{xy}, b_{xy}]\\, (\\dot x_b, \\dot y_b),

and is added to the total only when ``include_distributed=True`` (default
False: the bearing element alone). For the paper's case (modal damping, no
explicit dampers) the damper part is zero and the bearing force is k_b (x_b, y_b).

Forces are reported in newtons and relative to the nominal mesh force
``F_nom = T / (N r_bs)`` (the static sun-planet force of an ideally shared load;
by the planet's torque balance also the nominal ring-planet force).

Cyclic-symmetry index
---------------------
Planet n (position psi_n, mesh phase gamma_n in mesh periods) is compared with
planet 1 after shifting time by its phase difference ``s_n = (gamma_n - gamma_1)
mod 1`` mesh periods (its excitation at tau + s_n is planet 1's at tau). For each
channel set X (sun-planet mesh force, ring-planet mesh force, and the planet's
local-frame coordinates (radial, tangential, r theta) with
radial = x cos psi + y sin psi, tangential = -x sin psi + y cos psi) the residual is

.. math::
    r_n(X) = \\frac{\\mathrm{RMS}_k \\lVert X_n(\\tau_k + s_n) - X_1(\\tau_k) \\rVert}
                  {\\mathrm{RMS}_k \\lVert X_1(\\tau_k) - \\overline{X_1} \\rVert},

over the samples k for which tau_k + s_n lies in the record (X_n between samples
by linear interpolation; an exact shift when s_n is a multiple of the sample
spacing, e.g. in-phase planets). The denominator is the response amplitude of
planet 1 (if it is zero, the RMS of X_1 itself is used). The index is
``max_n max_X r_n(X)``: zero for a cyclically symmetric response up to solver
noise, of order one when the planets do different things. It is 0 for a single
planet. A symmetric response exists only if the set is equivariant under rotation
plus time shift (equal spacing, and phases consistent with it); for other
designs the index measures that built-in asymmetry too.

Load sharing
------------
For every mesh, ``load_sharing_max = max_t F_m / F_nom`` and
``load_sharing_mean = mean_t F_m / F_nom`` (elastic mesh force k g).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.case import CaseError

CENTRAL_BODIES = ("sun", "ring", "carrier")


@dataclass(frozen=True)
class BearingForce:
    """Force of one central body on its bearing, time series and summary.

    Attributes
    ----------
    body : "sun" | "ring" | "carrier".
    stiffness, damping : bearing spring [N/m] and explicit damper [N s/m].
    spring, damper, distributed : (k, 2) x, y parts [N] (see module docstring).
    force : (k, 2) total [N] (spring + damper, + distributed if included).
    magnitude : (k,) |force| [N].
    mean : (2,) mean force vector [N].
    rms : sqrt(mean |F|^2) [N]; rms_dynamic : the same with the mean vector removed.
    peak : max |F| [N].
    nominal : nominal mesh force F_nom [N] (for the relative values).
    spectrum_frequency : (k//2+1,) [Hz]; spectrum_x, spectrum_y : single-sided
        amplitude spectra of F_x, F_y with the mean removed (rectangular window) [N].
    """

    body: str
    stiffness: float
    damping: float
    spring: np.ndarray
    damper: np.ndarray
    distributed: np.ndarray
    force: np.ndarray
    magnitude: np.ndarray
    mean: np.ndarray
    rms: float
    rms_dynamic: float
    peak: float
    nominal: float
    spectrum_frequency: np.ndarray
    spectrum_x: np.ndarray
    spectrum_y: np.ndarray

    @property
    def rms_relative(self) -> float:
        """RMS |F| / F_nom (NaN at zero torque)."""
        return self.rms / self.nominal if self.nominal > 0 else float("nan")

    @property
    def peak_relative(self) -> float:
        """max |F| / F_nom (NaN at zero torque)."""
        return self.peak / self.nominal if self.nominal > 0 else float("nan")

    def dominant_frequency(self) -> float:
        """Frequency [Hz] of the largest spectral line of F_x, F_y (0 if none)."""
        if self.spectrum_frequency.size < 2:
            return 0.0
        a = np.hypot(self.spectrum_x, self.spectrum_y)
        return float(self.spectrum_frequency[int(np.argmax(a))])

    def to_dict(self) -> dict:
        return {"body": self.body, "stiffness": self.stiffness, "damping": self.damping,
                "mean": self.mean.tolist(), "rms": self.rms, "rms_dynamic": self.rms_dynamic,
                "peak": self.peak, "rms_relative": self.rms_relative,
                "peak_relative": self.peak_relative,
                "rms_spring": _rms_vec(self.spring), "rms_damper": _rms_vec(self.damper),
                "rms_distributed": _rms_vec(self.distributed),
                "dominant_frequency_hz": self.dominant_frequency()}


@dataclass(frozen=True)
class ImbalanceResult:
    """Bearing forces, cyclic-symmetry index and load sharing of one response.

    Attributes
    ----------
    case_name, mesh_frequency_hz, torque : what was analysed.
    nominal_mesh_force : F_nom = T / (N r_bs) [N].
    bearings : {"sun"|"ring"|"carrier": BearingForce}.
    symmetry_index : max over planets and channel sets of r_n(X) (module docstring).
    symmetry_residuals : {"sun_planet"|"ring_planet"|"planet_coordinates": (N-1,) r_n}.
    phase_shifts : (N,) time shifts s_n [mesh periods] used for the comparison.
    load_sharing_max, load_sharing_mean : {mesh name: factor}.
    include_distributed : whether the distributed damping share is in the totals.
    status : "ok" or why something could not be computed.
    """

    case_name: str
    mesh_frequency_hz: float
    torque: float
    nominal_mesh_force: float
    bearings: dict
    symmetry_index: float
    symmetry_residuals: dict
    phase_shifts: np.ndarray
    load_sharing_max: dict
    load_sharing_mean: dict
    include_distributed: bool
    status: str = "ok"
    counters: dict = field(default_factory=dict)

    @property
    def sun_imbalance(self) -> float:
        """RMS sun bearing force relative to the nominal mesh force."""
        return self.bearings["sun"].rms_relative

    def to_dict(self) -> dict:
        return {"case_name": self.case_name, "mesh_frequency_hz": self.mesh_frequency_hz,
                "torque": self.torque, "nominal_mesh_force": self.nominal_mesh_force,
                "bearings": {k: b.to_dict() for k, b in self.bearings.items()},
                "symmetry_index": self.symmetry_index,
                "symmetry_residuals": {k: np.asarray(v).tolist()
                                       for k, v in self.symmetry_residuals.items()},
                "phase_shifts": self.phase_shifts.tolist(),
                "load_sharing_max": dict(self.load_sharing_max),
                "load_sharing_mean": dict(self.load_sharing_mean),
                "include_distributed": self.include_distributed, "status": self.status}


def _rms_vec(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.asarray(x) ** 2, axis=-1)))) if len(x) else 0.0


def nominal_mesh_force(model, torque: float | None = None) -> float:
    """F_nom = T / (N r_bs) [N], the ideally shared static sun-planet mesh force."""
    case = model.case
    T = case.sun_torque if torque is None else float(torque)
    return abs(T) / (case.planets * case.sun.radius)


def distributed_damping(model, torque: float | None = None) -> np.ndarray:
    """C_d = C - C_bearing - C_mesh: the damping with no element behind it (modal, Rayleigh).

    C is the always-acting damping matrix, C_bearing the explicit bearing dampers
    and C_mesh = W^T diag(c) W the explicit mesh dampers when they always act
    (``mesh_damping = "always"``; with Rayleigh damping c includes beta k-bar).
    """
    parts = model.at_torque(torque) if hasattr(model, "at_torque") else model
    lin = parts.lin
    case = model.case
    C = np.array(parts.damping, dtype=float)
    C -= lin.c_bearing
    d = case.damping
    if d.mesh_damping != "contact":
        c = np.array([getattr(case, mi.family).damping for mi in lin.meshes], dtype=float)
        if d.kind == "rayleigh":
            c = c + d.rayleigh_beta * np.array([mi.mean_stiffness for mi in lin.meshes])
        C -= (lin.w.T * c) @ lin.w
    return C


def _index(dof_names, name):
    return dof_names.index(name) if name in dof_names else None


def _column(a: np.ndarray, i):
    return a[:, i] if i is not None else np.zeros(a.shape[0])


def _amplitude_spectrum(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    k = x.shape[0]
    if k < 2 or not dt > 0:
        return np.zeros(1), np.zeros(1)
    a = np.abs(np.fft.rfft(x - x.mean())) * (2.0 / k)
    a[0] *= 0.5
    if k % 2 == 0:
        a[-1] *= 0.5
    return np.fft.rfftfreq(k, dt), a


def bearing_force(model, q: np.ndarray, v: np.ndarray, body: str, *, dt: float = 0.0,
                  torque: float | None = None, include_distributed: bool = False,
                  C_d: np.ndarray | None = None) -> BearingForce:
    """Bearing force of ``body`` from absolute states q, v (k, n) in SI units.

    ``dt`` is the sample spacing [s] for the spectrum (0: no spectrum).
    """
    if body not in CENTRAL_BODIES:
        raise CaseError(f"body: must be one of {', '.join(CENTRAL_BODIES)}, got '{body}'")
    q = np.atleast_2d(np.asarray(q, dtype=float))
    v = np.atleast_2d(np.asarray(v, dtype=float))
    names = model.dof_names
    if q.shape[1] != len(names) or v.shape != q.shape:
        raise CaseError(f"q, v: expected (k, {len(names)}) arrays, got {q.shape} and {v.shape}")
    b = getattr(model.case, body)
    ix, iy = _index(names, f"{body}.x"), _index(names, f"{body}.y")
    pos = np.stack([_column(q, ix), _column(q, iy)], axis=1)
    vel = np.stack([_column(v, ix), _column(v, iy)], axis=1)
    spring = b.bearing_stiffness * pos
    damper = b.bearing_damping * vel
    if C_d is None:
        C_d = distributed_damping(model, torque)
    blk = np.zeros((2, 2))
    if C_d.shape[0] != len(names):      # condensed coordinates: C_d is on all free ones
        keep = np.asarray(model.state_index)
        C_d = C_d[np.ix_(keep, keep)]
    for a, ia in enumerate((ix, iy)):
        for c, ic in enumerate((ix, iy)):
            if ia is not None and ic is not None:
                blk[a, c] = C_d[ia, ic]
    distributed = vel @ blk.T
    force = spring + damper + (distributed if include_distributed else 0.0)
    mag = np.hypot(force[:, 0], force[:, 1])
    mean = force.mean(axis=0)
    fx_f, fx_a = _amplitude_spectrum(force[:, 0], dt)
    _, fy_a = _amplitude_spectrum(force[:, 1], dt)
    return BearingForce(
        body=body, stiffness=float(b.bearing_stiffness), damping=float(b.bearing_damping),
        spring=spring, damper=damper, distributed=distributed, force=force, magnitude=mag,
        mean=mean, rms=_rms_vec(force), rms_dynamic=_rms_vec(force - mean),
        peak=float(mag.max()) if mag.size else 0.0, nominal=nominal_mesh_force(model, torque),
        spectrum_frequency=fx_f, spectrum_x=fx_a, spectrum_y=fy_a)


def static_bearing_forces(model, torque: float | None = None) -> dict:
    """{body: (F_x, F_y)} [N] on the central bearings at the static equilibrium."""
    n = model.n
    y = model.equilibrium_state(torque)
    q = (y[:n] + model.q_ref)[None, :]
    v = np.zeros_like(q)
    return {b: bearing_force(model, q, v, b, torque=torque).force[0] for b in CENTRAL_BODIES}


def _shifted(x: np.ndarray, shift: float) -> tuple[np.ndarray, int]:
    """x(k + shift) for the k with k + shift inside the record (linear interpolation)."""
    j = int(np.floor(shift))
    frac = shift - j
    if abs(frac) < 1e-9 or abs(frac - 1.0) < 1e-9:
        j = int(round(shift))
        k = x.shape[0] - j
        return x[j:j + k], k
    k = x.shape[0] - j - 1
    return (1.0 - frac) * x[j:j + k] + frac * x[j + 1:j + 1 + k], k


def _residual(X1: np.ndarray, Xn: np.ndarray, shift_samples: float) -> float:
    """RMS ||X_n(k + s) - X_1(k)|| / RMS ||X_1 - mean X_1|| (module docstring)."""
    xs, k = _shifted(Xn, shift_samples)
    if k < 1:
        return float("nan")
    d = xs - X1[:k]
    den = np.sqrt(np.mean(np.sum((X1 - X1.mean(axis=0)) ** 2, axis=1)))
    if not den > 0:
        den = np.sqrt(np.mean(np.sum(X1 ** 2, axis=1)))
    num = np.sqrt(np.mean(np.sum(d ** 2, axis=1)))
    if not den > 0:
        return 0.0 if num == 0 else float("inf")
    return float(num / den)


def _phases(case, family: str) -> np.ndarray:
    ph = getattr(case, family).phase
    return np.zeros(case.planets) if ph is None else np.asarray(ph, dtype=float)


def cyclic_symmetry(result, model) -> tuple[float, dict, np.ndarray]:
    """(index, residuals per channel set, time shifts s_n) of a SimulationResult."""
    case = model.case
    N = case.planets
    spp = result.options.samples_per_period
    names = model.dof_names
    psi = np.radians(np.asarray(case.angles_deg(), dtype=float))
    shifts = {fam: np.mod(_phases(case, fam) - _phases(case, fam)[0], 1.0)
              for fam in ("sun_planet", "ring_planet")}
    mesh_names = result.mesh_names
    residuals = {"sun_planet": np.zeros(max(N - 1, 0)), "ring_planet": np.zeros(max(N - 1, 0)),
                 "planet_coordinates": np.zeros(max(N - 1, 0))}

    def mesh(fam, n):
        prefix = "sun" if fam == "sun_planet" else "ring"
        return result.mesh_force[:, mesh_names.index(f"{prefix}-planet{n + 1}")][:, None]

    def local(n):
        x = _column(result.q, _index(names, f"planet{n + 1}.x"))
        y = _column(result.q, _index(names, f"planet{n + 1}.y"))
        u = _column(result.q, _index(names, f"planet{n + 1}.theta"))
        c, s = np.cos(psi[n]), np.sin(psi[n])
        return np.stack([x * c + y * s, -x * s + y * c, u], axis=1)

    for n in range(1, N):
        for fam in ("sun_planet", "ring_planet"):
            residuals[fam][n - 1] = _residual(mesh(fam, 0), mesh(fam, n), shifts[fam][n] * spp)
        residuals["planet_coordinates"][n - 1] = _residual(local(0), local(n),
                                                           shifts["sun_planet"][n] * spp)
    index = 0.0
    for r in residuals.values():
        if r.size:
            index = max(index, float(np.max(r)))
    return index, residuals, shifts["sun_planet"]


def imbalance(result, model, *, include_distributed: bool = False) -> ImbalanceResult:
    """Bearing forces, cyclic-symmetry index and load sharing of a simulated response.

    Parameters
    ----------
    result : SimulationResult
        From :func:`gearbif.simulate` (absolute q, v in SI; mesh forces).
    model : GearModel, Case or case name
        The model the result was computed with.
    include_distributed : bool
        Add the distributed (modal/Rayleigh) damping share to the bearing totals.

    Returns
    -------
    ImbalanceResult
    """
    from ..integrate.simulate import as_model

    model = as_model(model)
    if tuple(result.dof_names) != tuple(model.dof_names):
        raise CaseError("imbalance: the result's coordinates do not match the model "
                        f"({len(result.dof_names)} vs {len(model.dof_names)} free coordinates)")
    T = result.torque
    status = result.status
    if not result.success or not np.all(np.isfinite(result.q)):
        nan = float("nan")
        return ImbalanceResult(result.case_name, result.mesh_frequency_hz, T,
                               nominal_mesh_force(model, T), {}, nan, {}, np.zeros(0), {}, {},
                               include_distributed, f"simulation: {status}")
    dt = float(result.t[1] - result.t[0]) if result.t.size > 1 else 0.0
    C_d = distributed_damping(model, T)
    bearings = {b: bearing_force(model, result.q, result.v, b, dt=dt, torque=T,
                                 include_distributed=include_distributed, C_d=C_d)
                for b in CENTRAL_BODIES}
    index, residuals, shifts = cyclic_symmetry(result, model)
    F_nom = nominal_mesh_force(model, T)
    lmax = {name: float(np.max(result.mesh_force[:, j]) / F_nom)
            for j, name in enumerate(result.mesh_names)}
    lmean = {name: float(np.mean(result.mesh_force[:, j]) / F_nom)
             for j, name in enumerate(result.mesh_names)}
    return ImbalanceResult(result.case_name, result.mesh_frequency_hz, T, F_nom, bearings,
                           index, residuals, shifts, lmax, lmean, include_distributed)
