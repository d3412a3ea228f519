"""The assembled gear model: damping, static equilibrium and kernel arrays.

:func:`build_model` is the one entry point from a :class:`Case` to everything
the integrators need; it validates the case first (a Case built in Python, e.g.
with ``dataclasses.replace``, gets the checks of a case file). The result is
immutable; the mesh frequency and the sun torque are run-time parameters passed
to the kernels as ``par``, checked against what the model can compute
(:mod:`gearbif.model.limits`).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from ..kernels.arrays import (GearArrays, condensation_scratch_size, full_scratch_size,
                              modal_scratch_size)
from . import limits
from .assembly import LinearModel, kernel_arrays, linear_model, torque_direction
from .case import Case, CaseError
from .casefile import validate_case
from .condensation import Condensation, condense, guyan_frequencies_hz
from .modal import ModalResult, modal_analysis, modal_damping_matrix
from .stiffness_table import case_at_torque

TORQUE_CACHE_SIZE = 256
"""Per-torque models kept by a GearModel with load-dependent stiffness (LRU)."""


@dataclass(frozen=True)
class TorqueModel:
    """The parts of a :class:`GearModel` that depend on the sun torque.

    With a load-dependent mesh stiffness (:mod:`gearbif.model.stiffness_table`)
    the linearised model, its modes, the damping (modal damping is built from
    these modes; Rayleigh damping from the mean mesh stiffness) and the kernel
    stiffness coefficients change with the torque. The kernel arrays keep the
    reference state ``q_ref`` and torque of the model they belong to, so that
    kernel states are comparable across torques.
    """

    torque: float
    lin: LinearModel
    modal: ModalResult
    damping: np.ndarray
    damping_switch: np.ndarray
    arrays: GearArrays
    fastest_rate_hz: float


@dataclass(frozen=True)
class StaticEquilibrium:
    """Loaded static state: q, contact state per mesh, Newton iterations, status."""

    q: np.ndarray
    contact: np.ndarray      # (nm,) +1 drive, 0 separated, -1 back side
    mesh_force: np.ndarray   # (nm,) kbar g(Delta) [N]
    iterations: int
    status: str


@dataclass(frozen=True)
class GearModel:
    """A case assembled for simulation.

    Attributes
    ----------
    case : Case
    lin : LinearModel
        Matrices on the free coordinates.
    modal : ModalResult
        Modes of the linearised model.
    damping : np.ndarray
        Always-acting damping matrix C [N s/m].
    damping_switch : np.ndarray
        (nm,) mesh dampers that act only in contact [N s/m].
    equilibrium : StaticEquilibrium
        At ``torque_ref``; the kernel state is z = q - equilibrium.q.
    arrays : GearArrays
        Kernel data (reference state = equilibrium).
    torque_ref : float
        Torque of ``equilibrium`` and of the stiffness in ``lin``/``arrays``.
    fastest_rate_hz : float
        The fastest rate of the linearised model [Hz] (:func:`fastest_rate_hz`),
        which sets the mesh frequencies it can be run at.
    condensation : Condensation or None
        The coordinates condensed quasi-statically (``[constraints]
        condense_above_hz``, :mod:`gearbif.model.condensation`). They are not
        in the kernel state: :attr:`n` and :attr:`dof_names` are those of the
        state, ``lin`` keeps all free coordinates.

    With a load-dependent mesh stiffness (a ``Mesh.stiffness_table``),
    ``lin``, ``modal``, ``damping`` and ``arrays`` hold the values at
    ``torque_ref``; :meth:`at_torque` gives them at another torque and
    :meth:`args` / :meth:`equilibrium_state` use it.
    """

    case: Case
    lin: LinearModel
    modal: ModalResult
    damping: np.ndarray
    damping_switch: np.ndarray
    equilibrium: StaticEquilibrium
    arrays: GearArrays
    torque_ref: float
    fastest_rate_hz: float
    condensation: Condensation | None = None
    _torque_cache: dict = field(default_factory=OrderedDict, init=False, repr=False,
                                compare=False)
    _torque_lock: object = field(default_factory=threading.Lock, init=False, repr=False,
                                 compare=False)

    @property
    def torque_dependent(self) -> bool:
        """True when a mesh stiffness is tabulated over the torque (args depend on T)."""
        return any(getattr(self.case, f).stiffness_table is not None
                   for f in ("sun_planet", "ring_planet"))

    def at_torque(self, torque: float | None = None) -> TorqueModel:
        """Linear model, modes, damping and kernel arrays at ``torque`` (cached).

        Without stiffness tables (or at ``torque_ref``) these are the model's
        own attributes. Otherwise the stiffness is evaluated at ``torque`` and
        the linear model, modes and damping are rebuilt; the kernel arrays keep
        ``q_ref = equilibrium.q`` and ``torque_ref``.
        """
        t = self.case.sun_torque if torque is None else float(torque)
        limits.check_torque(t, "torque")
        if not self.torque_dependent or t == self.torque_ref:
            return TorqueModel(t, self.lin, self.modal, self.damping, self.damping_switch,
                               self.arrays, self.fastest_rate_hz)
        with self._torque_lock:
            hit = self._torque_cache.get(t)
            if hit is not None:
                self._torque_cache.move_to_end(t)
                return hit
        lin = linear_model(case_at_torque(self.case, t))
        modal = modal_analysis(lin)
        C, c_switch = damping_matrices(lin, modal)
        condensed = self.condensed_indices
        arrays = kernel_arrays(lin, C, c_switch, self.equilibrium.q, self.torque_ref, condensed)
        out = TorqueModel(t, lin, modal, C, c_switch, arrays,
                          fastest_rate_hz(lin, modal, C, c_switch, condensed))
        with self._torque_lock:
            self._torque_cache[t] = out
            while len(self._torque_cache) > TORQUE_CACHE_SIZE:
                self._torque_cache.popitem(last=False)
        return out

    def __getstate__(self):
        state = self.__dict__.copy()
        state.pop("_torque_cache", None)
        state.pop("_torque_lock", None)
        return state

    def __setstate__(self, state):
        object.__setattr__(self, "__dict__", {**state, "_torque_cache": OrderedDict(),
                                              "_torque_lock": threading.Lock()})

    @property
    def condensed_indices(self) -> tuple[int, ...]:
        """Indices (among the free coordinates) of the condensed ones; () without condensation."""
        return () if self.condensation is None else self.condensation.indices

    @property
    def state_index(self) -> np.ndarray:
        """Indices (among the free coordinates) of the coordinates in the kernel state."""
        return np.asarray(self.arrays.slow)

    @property
    def n(self) -> int:
        """Number of coordinates in the state (the state has 2n entries).

        The free coordinates less the condensed ones.
        """
        return self.lin.n - len(self.condensed_indices)

    @property
    def n_mesh(self) -> int:
        return len(self.lin.meshes)

    @property
    def mesh_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.lin.meshes)

    @property
    def dof_names(self) -> tuple[str, ...]:
        """Names of the state's coordinates (free and not condensed)."""
        if self.condensation is None:
            return self.lin.dof_names
        return tuple(self.lin.dof_names[i] for i in self.state_index)

    @property
    def q_ref(self) -> np.ndarray:
        """Reference (static equilibrium) positions of the state's coordinates [m]."""
        return self.equilibrium.q[self.state_index]

    def par(self, mesh_frequency_hz: float, torque: float | None = None) -> np.ndarray:
        """Kernel parameter vector [f_m, T], both checked.

        The torque must lie in ``limits.RANGES["torque"]`` (0 to 1e9 N m, no
        reverse drive: :func:`~gearbif.model.limits.check_torque`); the mesh frequency
        within a factor :data:`~gearbif.model.limits.FREQUENCY_RATIO` of the
        model's fastest rate at that torque (below, a mesh period costs more
        than 2e4 integration steps; above, the mesh excitation moves the gear
        by less than 1e-8 of its static deflection).
        """
        if not (np.isfinite(mesh_frequency_hz) and mesh_frequency_hz > 0):
            raise CaseError(f"mesh_frequency_hz: must be a positive finite number, got {mesh_frequency_hz}")
        t = self.case.sun_torque if torque is None else float(torque)
        limits.check_torque(t, "torque")
        f = float(mesh_frequency_hz)
        rate = self.at_torque(t).fastest_rate_hz if self.torque_dependent else self.fastest_rate_hz
        lo, hi = limits.mesh_frequency_range(rate)
        if not lo <= f <= hi:
            why = ("each mesh period would need more than 2e4 integration steps" if f < lo else
                   "the mesh excitation would move the gear by less than 1e-8 of its static "
                   "deflection")
            raise CaseError(f"mesh_frequency_hz: too {'low' if f < lo else 'high'} for this "
                            f"model, got {limits.fmt(f)} Hz (allowed {limits.fmt(lo)} to "
                            f"{limits.fmt(hi)} Hz, within a factor {limits.FREQUENCY_RATIO:g} of "
                            f"its fastest rate {limits.fmt(rate)} Hz; {why})")
        return np.array([f, t])

    def args(self, mesh_frequency_hz: float, torque: float | None = None):
        """``(arrays, par, work)`` tuple for the kernels (a fresh scratch buffer each call).

        ``arrays`` is the kernels' record of the :data:`GearArrays`
        (:func:`gearbif.kernels.gear_struct.gear_struct`: one pointer per kernel
        call instead of twenty-seven arrays; its attributes read as the named tuple's).
        With a load-dependent stiffness the arrays hold the stiffness and the
        damping at ``torque`` (same reference state q_ref); see :meth:`at_torque`.
        """
        from ..kernels.gear_struct import GearArgs, gear_struct   # numba: once kernels run

        par = self.par(mesh_frequency_hz, torque)
        arrays = self.at_torque(par[1]).arrays if self.torque_dependent else self.arrays
        nh = max(arrays.kc.shape[1], arrays.ec.shape[1], 1)
        # harmonics, then the full kernels' region (a Jacobian product's row on up to 2n + 1
        # columns, or the field's mesh forces and stiffnesses), then the scratch of the
        # condensed coordinates (gearbif.kernels.gear_condense)
        extra = condensation_scratch_size(self.lin.n, self.n, len(self.condensed_indices))
        full = full_scratch_size(nh, self.n, arrays.kbar.shape[0])
        size = full + extra
        if arrays.modal_stiffness.size:     # the modal product's rows (no condensation then)
            size = max(size, modal_scratch_size(nh, self.n, arrays.kbar.shape[0]))
        return GearArgs(gear_struct(arrays), par, np.zeros(size))

    def to_kernel_state(self, q: np.ndarray, v: np.ndarray, mesh_frequency_hz: float,
                        name: str = "initial_state") -> np.ndarray:
        """Kernel state [q - q_ref, v / f_m] from absolute q [m] and velocity v [m/s].

        The state is checked first (:meth:`check_state`; ``name`` is the field
        named in the message).
        """
        q, v = self.check_state(q, v, name)
        return np.concatenate([q - self.q_ref, v / mesh_frequency_hz])

    def state_limits(self) -> tuple[float, float]:
        """(largest displacement [m], largest velocity [m/s]) of a state the model represents.

        Displacements from the nominal geometry: 10 % of the smallest radius
        (the mesh deflections are linearised about the nominal geometry).
        Velocities: that length times 2 pi times the fastest rate, the velocity
        whose kinetic energy in the stiffest mode equals its elastic energy at
        that amplitude.
        """
        length = limits.displacement_limit(self.case)
        return length, 2.0 * np.pi * self.fastest_rate_hz * length

    def check_state(self, q, v, name: str = "initial_state") -> tuple[np.ndarray, np.ndarray]:
        """(q, v) as float arrays of the free coordinates, refused when outside the model.

        Raises
        ------
        CaseError
            Wrong shape, NaN or infinity, or a displacement or velocity beyond
            :meth:`state_limits`, naming the coordinate.
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.n,) or v.shape != (self.n,):
            raise CaseError(f"{name}: expected (q, v) with {self.n} free coordinates each, "
                            f"got shapes {q.shape} and {v.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise CaseError(f"{name}: contains NaN or inf")
        length, speed = self.state_limits()
        for what, x, most, unit in (("q", q, length, "m"), ("v", v, speed, "m/s")):
            i = int(np.argmax(np.abs(x)))
            if abs(x[i]) > most:
                rule = ("10% of the smallest radius: the model is linearised about the nominal "
                        "geometry" if what == "q" else
                        "that displacement times 2 pi times the fastest rate "
                        f"{limits.fmt(self.fastest_rate_hz)} Hz")
                raise CaseError(f"{name}.{what}[{self.dof_names[i]}]: too large, got "
                                f"{limits.fmt(x[i])} {unit} (allowed |{what}| <= "
                                f"{limits.fmt(most)} {unit}, {rule})")
        return q, v

    def from_kernel_state(self, y: np.ndarray, mesh_frequency_hz: float) -> tuple[np.ndarray, np.ndarray]:
        """(q [m], v [m/s]) from kernel states (last axis 2n)."""
        y = np.asarray(y)
        n = self.n
        return y[..., :n] + self.q_ref, y[..., n:] * mesh_frequency_hz

    def equilibrium_state(self, torque: float | None = None) -> np.ndarray:
        """Kernel state of the static equilibrium at ``torque`` (default: the case torque)."""
        t = self.case.sun_torque if torque is None else float(torque)
        if t == self.torque_ref:
            return np.zeros(2 * self.n)
        eq = static_equilibrium(self.at_torque(t).lin, t, name="torque")
        return np.concatenate([(eq.q - self.equilibrium.q)[self.state_index], np.zeros(self.n)])


def _dead_zone(d: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    g = np.where(d >= b, d - b, np.where(d <= -b, d + b, 0.0))
    g = np.where(b == 0.0, d, g)
    s = np.where((d >= b) | (b == 0.0), 1, np.where(d <= -b, -1, 0))
    return g, s


def static_equilibrium(lin: LinearModel, torque: float, max_iter: int = 50,
                       name: str = "load.sun_torque") -> StaticEquilibrium:
    """Solve K_b q + sum_m kbar_m g_m(w_m q - ebar_m) w_m = T f_T for the loaded state.

    The residual is piecewise linear; Newton's method with the contact set
    taken from the current iterate converges in a few iterations (it starts
    from all meshes in drive-side contact, the loaded state).

    Raises
    ------
    CaseError
        When the torque is negative (reverse drive is not supported,
        :func:`~gearbif.model.limits.check_torque`), when it drives a rigid-body motion (no equilibrium exists), or
        when the static displacement leaves the small-displacement model (more
        than 10 % of the smallest radius: stiffnesses or torque in wrong
        units). ``name`` is the field named in the message.
    """
    limits.check_torque(torque, name)
    case = lin.case
    kbar = np.array([m.mean_stiffness for m in lin.meshes])
    b = np.array([m.half_backlash for m in lin.meshes])
    fams = [getattr(case, m.family) for m in lin.meshes]
    ebar = np.array([f.error_mean for f in fams])
    W = lin.w
    f = torque * torque_direction(lin)
    s = np.ones(len(kbar), dtype=int)
    q = np.zeros(lin.n)
    for it in range(1, max_iter + 1):
        active = (s != 0).astype(float)
        offset = np.where(b == 0.0, 0.0, s * b)   # g = D - s b in contact
        K = lin.k_bearing + (W.T * (kbar * active)) @ W
        rhs = f + W.T @ (kbar * active * (offset + ebar))
        q_new, res, rank, sv = np.linalg.lstsq(K, rhs, rcond=None)
        if sv.size and sv[-1] <= 1e-12 * sv[0]:
            # singular: acceptable only if the load does not drive the null space
            if np.linalg.norm(K @ q_new - rhs) > 1e-9 * max(np.linalg.norm(rhs), 1e-30):
                raise CaseError(
                    f"{name}: no static equilibrium, the torque drives a rigid-body "
                    f"motion (nothing holds the rotation; lock or support a member)")
        q = q_new
        g, s_new = _dead_zone(W @ q - ebar, b)
        if np.array_equal(s_new, s):
            _check_static_displacement(lin, q, torque, name)
            return StaticEquilibrium(q, s, kbar * g, it, "converged")
        s = s_new
    raise CaseError(f"{name}: static equilibrium did not converge (contact set cycles)")


def _check_static_displacement(lin: LinearModel, q: np.ndarray, torque: float, name: str) -> None:
    most = limits.displacement_limit(lin.case)
    i = int(np.argmax(np.abs(q))) if q.size else 0
    if q.size and not abs(q[i]) <= most:
        raise CaseError(f"{name}: the static displacement of {lin.dof_names[i]} under "
                        f"{limits.fmt(torque)} N m is too large, got {limits.fmt(q[i])} m "
                        f"(allowed at most {limits.fmt(most)} m, 10% of the smallest radius: "
                        f"the model is linearised about the nominal geometry; check the units "
                        f"of the stiffnesses and the torque)")


def fastest_rate_hz(lin: LinearModel, modal: ModalResult, damping: np.ndarray,
                    damping_switch: np.ndarray, condensed: tuple[int, ...] = ()) -> float:
    """The fastest rate of the linearised model [Hz]: max(f_max, rho(M^-1 C) / 2 pi).

    ``f_max`` is the highest natural frequency, ``rho(M^-1 C)`` the largest
    eigenvalue of the mass-normalised damping (always-acting plus switched mesh
    dampers), the decay rate of an overdamped motion. Together they bound the
    spectral radius of the first-order system, which sets the step of an
    explicit integrator. With ``condensed`` coordinates: the Guyan-reduced
    frequencies and the damping of the kept coordinates.
    """
    C = damping + (lin.w.T * damping_switch) @ lin.w
    s = 1.0 / np.sqrt(lin.mass)
    Cn = 0.5 * (C + C.T) * np.outer(s, s)
    freqs = modal.frequencies_hz
    if condensed:
        keep = np.setdiff1d(np.arange(lin.n), np.asarray(condensed, dtype=int))
        Cn = Cn[np.ix_(keep, keep)]
        freqs = guyan_frequencies_hz(lin, condensed)
    rate = float(np.max(np.linalg.eigvalsh(Cn), initial=0.0))
    return max(float(np.max(freqs, initial=0.0)), rate / (2.0 * np.pi))


def damping_matrices(lin: LinearModel, modal: ModalResult) -> tuple[np.ndarray, np.ndarray]:
    """(C_always, c_switch): the always-acting damping matrix and the per-mesh switched dampers."""
    d = lin.case.damping
    fams = [getattr(lin.case, m.family) for m in lin.meshes]
    c_mesh = np.array([f.damping for f in fams])
    switch = d.mesh_damping == "contact"
    nm = len(lin.meshes)
    c_switch = np.zeros(nm)
    C = lin.c_bearing.copy()
    if d.kind == "modal":
        C += modal_damping_matrix(lin, modal, d.modal_ratios)
    elif d.kind == "rayleigh":
        C += d.rayleigh_alpha * np.diag(lin.mass) + d.rayleigh_beta * lin.k_bearing
        kbar = np.array([m.mean_stiffness for m in lin.meshes])
        if switch:
            c_switch += d.rayleigh_beta * kbar
        else:
            C += d.rayleigh_beta * (lin.w.T * kbar) @ lin.w
    elif d.kind != "none":
        raise CaseError(f"damping.kind: unknown damping model '{d.kind}'")
    if switch:
        c_switch += c_mesh
    else:
        C += (lin.w.T * c_mesh) @ lin.w
    return 0.5 * (C + C.T), c_switch


def build_model(case: Case, torque_ref: float | None = None) -> GearModel:
    """Assemble ``case``: linear model, modes, damping, static equilibrium, kernel arrays.

    The case is validated first by the case-file rules
    (:func:`gearbif.model.casefile.validate_case`) and the model holds its
    canonical form. A tabulated (load-dependent) mesh stiffness is evaluated at
    ``torque_ref`` (default: the case torque); :meth:`GearModel.args`
    re-evaluates it at the torque of each run.
    """
    if not isinstance(case, Case):
        raise CaseError(f"case: expected a Case, got {type(case).__name__}")
    case = validate_case(case)
    t_ref = case.sun_torque if torque_ref is None else float(torque_ref)
    if torque_ref is not None:
        limits.check_torque(t_ref, "torque_ref")
    lin = linear_model(case_at_torque(case, t_ref))
    modal = modal_analysis(lin)
    C, c_switch = damping_matrices(lin, modal)
    eq = static_equilibrium(lin, t_ref, name="load.sun_torque" if torque_ref is None
                            else "torque_ref")
    cond = (None if case.condense_above_hz is None else
            condense(lin, modal, case.condense_above_hz))
    condensed = () if cond is None else cond.indices
    arrays = kernel_arrays(lin, C, c_switch, eq.q, t_ref, condensed)
    return GearModel(case, lin, modal, C, c_switch, eq, arrays, t_ref,
                     fastest_rate_hz(lin, modal, C, c_switch, condensed), cond)
