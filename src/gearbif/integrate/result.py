"""Simulation options and results."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..model.case import CaseError

CONTACT_NAMES = {1: "drive", 0: "separated", -1: "back"}
CONTACT_UNKNOWN = 2   # contact code of the samples a failed run did not compute (no state)


class FailedRunError(CaseError):
    """A measure, file or plot was asked of a run that failed; the message names its status.

    A :class:`~gearbif.model.case.CaseError` (so a ValueError): one line, the
    command line reports it with its own exit status (a numerical failure is
    not bad input).
    """


class RunStatus:
    """``success`` of a result with a ``status`` ("ok" or the failure), and its refusal."""

    status: str

    @property
    def success(self) -> bool:
        return self.status == "ok"

    def require_success(self, what: str) -> None:
        """Raise :class:`FailedRunError` ``"<what>: the run failed: <status>"`` unless ok."""
        if not self.success:
            raise FailedRunError(f"{what}: the run failed: {self.status}")


class SampledRun(RunStatus):
    """A run sampled at ``t`` whose first ``computed_samples`` samples are computed.

    A successful run computed every sample. A failed run computed the samples
    up to where it stopped; the others hold NaN (contact code
    :data:`CONTACT_UNKNOWN`). Measures (RMS, contact fractions, Poincare
    samples, plots) refuse a failed run with :class:`FailedRunError`, or use
    only the computed part when called with ``computed_only=True``.
    """

    t: np.ndarray
    computed_samples: int

    @property
    def computed(self) -> slice:
        """Index of the computed samples (``result.q[result.computed]``): all of a successful run."""
        return slice(0, int(self.computed_samples))

    def valid_samples(self, what: str, computed_only: bool = False) -> slice:
        """The samples a measure ``what`` may use.

        All samples of a successful run; of a failed run the computed prefix
        if ``computed_only``, else :class:`FailedRunError` naming the status
        (also when nothing was computed).
        """
        if self.success:
            return slice(None)
        k, n = int(self.computed_samples), int(np.shape(self.t)[0])
        if not computed_only:
            raise FailedRunError(f"{what}: the run failed: {self.status}; {k} of {n} samples "
                                 f"were computed (computed_only=True uses them)")
        if k == 0:
            raise FailedRunError(f"{what}: the run failed before its first sample: {self.status}")
        return self.computed


MAX_RECORDED_SAMPLES = 10**7
"""Recorded samples per simulation (periods x samples_per_period)."""

MAX_EVENTS = 10**7
"""Capacity of the event log (24 bytes per event, allocated up front)."""

MAX_OUTPUT_BYTES = 4 * 2**30
"""Memory budget of the output arrays of one simulation (4 GiB)."""


@dataclass(frozen=True)
class SimulationOptions:
    """How to integrate.

    Parameters
    ----------
    transient_periods : int
        Mesh periods integrated and discarded before recording (paper: 950).
    periods : int
        Mesh periods recorded (paper: 50).
    samples_per_period : int
        Output samples per mesh period (paper: 100); the first sample of each
        period is the stroboscopic (Poincare) sample. At most
        :data:`MAX_RECORDED_SAMPLES` samples in all (``periods *
        samples_per_period``), and at most :data:`MAX_OUTPUT_BYTES` of output
        arrays for the model (:meth:`check_output_memory`).
    rtol : float
        Relative tolerance of the local error, in [2.2e-14, 1) (100 machine
        epsilons: below, double precision buys no accuracy and the step count
        grows without bound, :data:`gearbif.model.limits.RTOL_MIN`).
    atol : float or None
        Absolute tolerance on displacements [m] (velocities use the same value
        in the kernel's time unit, metres per mesh cycle). None: rtol times
        the static mesh deflection (:func:`gearbif.integrate.flow.default_atol`).
    method : str
        ``"dop853"`` (numba Dormand-Prince 8(5,3), default: 3-4x fewer
        evaluations than dp5 on the paper's full model at rtol <= 1e-8),
        ``"dp5"`` (numba Dormand-Prince 5(4)), both with located contact events;
        ``"transition"`` (full models: transition matrices of each contact state
        over a grid of the mesh period, exact for the stiff bearing and ring
        modes, with dop853 at ``rtol`` over every sub-interval where the contact
        state may change, :mod:`gearbif.integrate.transition`; for long runs:
        its tables cost about as much as 100-200 periods of dop853 when the
        run stays in a few contact states, more on a chaotic attractor that
        visits many); or a
        scipy ``solve_ivp`` method name (``"Radau"``, ``"LSODA"``, ``"RK45"``,
        ``"DOP853"``, ``"BDF"``) as a cross-check.
    max_steps : int
        Step limit of the whole run.
    max_events : int
        Capacity of the recorded-part event log (at most :data:`MAX_EVENTS`).
    """

    transient_periods: int = 950
    periods: int = 50
    samples_per_period: int = 100
    rtol: float = 1e-8
    atol: float | None = None
    method: str = "dop853"
    max_steps: int = 100_000_000
    max_events: int = 200_000

    def __post_init__(self):
        from ..model.limits import check_rtol, describe_bytes

        for name in ("transient_periods", "periods", "samples_per_period", "max_steps", "max_events"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 0:
                raise CaseError(f"options.{name}: must be a non-negative integer, got {v!r}")
        if self.periods < 1:
            raise CaseError(f"options.periods: must be at least 1, got {self.periods}")
        if self.samples_per_period < 1:
            raise CaseError(f"options.samples_per_period: must be at least 1, got {self.samples_per_period}")
        samples = int(self.periods) * int(self.samples_per_period)
        if samples > MAX_RECORDED_SAMPLES:
            raise CaseError(
                f"options.periods x options.samples_per_period: too many recorded samples, got "
                f"{self.periods} x {self.samples_per_period} = {samples:.3g} (allowed at most "
                f"{MAX_RECORDED_SAMPLES:.0e}; the output arrays would need at least "
                f"{describe_bytes(samples * output_bytes_per_sample(1, 2))})")
        if self.max_events > MAX_EVENTS:
            raise CaseError(f"options.max_events: too large, got {self.max_events} (allowed at "
                            f"most {MAX_EVENTS:.0e}; the event log is allocated up front, "
                            f"{describe_bytes(24 * self.max_events)} here)")
        check_rtol(self.rtol, "options.rtol")
        if self.atol is not None and not (np.isfinite(self.atol) and self.atol > 0):
            raise CaseError(f"options.atol: must be a positive number, got {self.atol}")

    def to_dict(self) -> dict:
        return asdict(self)

    def output_bytes(self, n_coordinates: int, n_meshes: int) -> int:
        """Memory of the output arrays of one run [bytes] (:func:`output_bytes_per_sample`)."""
        samples = int(self.periods) * int(self.samples_per_period)
        return samples * output_bytes_per_sample(n_coordinates, n_meshes) + 24 * int(self.max_events)

    def check_output_memory(self, n_coordinates: int, n_meshes: int) -> None:
        """CaseError when :meth:`output_bytes` exceeds :data:`MAX_OUTPUT_BYTES`, with the estimate."""
        from ..model.case import CaseError
        from ..model.limits import describe_bytes

        need = self.output_bytes(n_coordinates, n_meshes)
        if need > MAX_OUTPUT_BYTES:
            raise CaseError(
                f"options.periods x options.samples_per_period: the output arrays would need "
                f"{describe_bytes(need)}, got {self.periods} x {self.samples_per_period} samples "
                f"of {n_coordinates} coordinates and {n_meshes} meshes (allowed at most "
                f"{describe_bytes(MAX_OUTPUT_BYTES)}; record fewer periods or samples)")


def output_bytes_per_sample(n_coordinates: int, n_meshes: int) -> int:
    """Bytes per recorded sample of a simulation with n coordinates and m meshes.

    Kernel output: the state (2n float64) and the contact mode (m int64); the
    result: time and sample times (2 float64), q and v (2n float64), mesh
    deflection, force and stiffness (3m float64) and contact (m int8):
    16 + 32 n + 33 m.
    """
    return 16 + 32 * int(n_coordinates) + 33 * int(n_meshes)


@dataclass(frozen=True)
class ContactEvent:
    """A located contact change of one mesh."""

    time: float          # s
    mesh: int
    mesh_name: str
    before: str          # "drive" | "separated" | "back"
    after: str


@dataclass(frozen=True)
class SimulationResult(SampledRun):
    """Recorded part of a simulation, in SI units.

    Attributes
    ----------
    t : (k,) time [s] (t = 0 at the start of the transient).
    q, v : (k, n) absolute displacements [m] and velocities [m/s] of the free
        coordinates (rotations as arc length u = r theta).
    dof_names : names of the free coordinates (``sun.theta`` is carried as r*theta).
    mesh_deflection, mesh_force : (k, nm) Delta [m] and elastic mesh force k g [N].
    contact : (k, nm) int8 contact state (+1 drive, 0 separated, -1 back side;
        2 = unknown: a sample a failed run did not compute).
    events : located contact changes during the recorded part.
    final_q, final_v : state at the end [SI], for continuing a sweep (of a
        failed run: the state where it stopped).
    final_mode : contact state at the end.
    status : "ok" or what failed and where, e.g. ``"maximum number of steps
        reached at t = 0.0612 s (mesh period 123 of 1000, in the transient)"``;
        success is ``status == "ok"``.
    computed_samples : how many leading samples were computed: all of them
        when the run succeeded. The samples of a failed run after that are NaN
        (``q``, ``v``, mesh quantities) and contact code 2; :attr:`computed`
        indexes the computed part.
    counters : cost counters (rhs evaluations, steps, rejected steps, events, seconds).

    Measures of the record (:meth:`rms`, :meth:`peak_to_peak`,
    :meth:`contact_fractions`, :meth:`stroboscopic`) refuse a failed run with
    :class:`FailedRunError` (one line naming the status); with
    ``computed_only=True`` they measure the computed part instead (which may
    be no whole number of periods). :meth:`coordinate` returns the raw
    column, NaN where nothing was computed.
    """

    case_name: str
    mesh_frequency_hz: float
    torque: float
    options: SimulationOptions
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    dof_names: tuple[str, ...]
    radii: np.ndarray
    mesh_names: tuple[str, ...]
    mesh_deflection: np.ndarray
    mesh_force: np.ndarray
    contact: np.ndarray
    events: tuple[ContactEvent, ...]
    final_q: np.ndarray
    final_v: np.ndarray
    final_mode: np.ndarray
    status: str
    computed_samples: int
    counters: dict = field(default_factory=dict)

    @property
    def samples_per_period(self) -> int:
        return self.options.samples_per_period

    def stroboscopic(self, every: int = 1, computed_only: bool = False) -> np.ndarray:
        """States [q, v] once per ``every`` mesh periods, (periods/every, 2n).

        The first sample of every ``every``-th mesh period; ``computed_only``:
        see the class docstring.
        """
        rows = self.valid_samples("stroboscopic samples", computed_only)
        s = self.options.samples_per_period * every
        return np.concatenate([self.q[rows][::s], self.v[rows][::s]], axis=1)

    def coordinate(self, name: str) -> np.ndarray:
        """A recorded quantity by name.

        ``sun.x`` (m), ``sun.u`` (r*theta, m), ``sun.theta`` (rad),
        ``sun.u_dot`` / ``sun.x_dot`` (m/s), ``mesh:sun-planet1`` (Delta, m),
        ``force:ring-planet2`` (N).
        """
        return select_quantity(name, self.dof_names, self.radii, self.mesh_names,
                               self.q, self.v, self.mesh_deflection, self.mesh_force)

    def rms(self, name: str = "sun.u", computed_only: bool = False) -> float:
        """RMS with the mean removed over the recorded periods (paper Fig. 4).

        :math:`\\sqrt{\\langle (x - \\langle x \\rangle)^2 \\rangle}` over the samples;
        ``computed_only``: see the class docstring.
        """
        return rms_about_mean(self.coordinate(name)[self.valid_samples(f"rms of {name}", computed_only)])

    def peak_to_peak(self, name: str = "sun.u", computed_only: bool = False) -> float:
        """max(x) - min(x) over the recorded samples (``computed_only``: see the class docstring)."""
        x = self.coordinate(name)[self.valid_samples(f"peak-to-peak of {name}", computed_only)]
        return float(x.max() - x.min())

    def contact_fractions(self, computed_only: bool = False) -> dict[str, dict[str, float]]:
        """Fraction of the recorded samples each mesh spends in each contact state.

        ``computed_only``: see the class docstring.
        """
        rows = self.valid_samples("contact fractions", computed_only)
        out = {}
        for m, name in enumerate(self.mesh_names):
            c = self.contact[rows, m]
            out[name] = {CONTACT_NAMES[s]: float(np.mean(c == s)) for s in (1, 0, -1)}
        return out


def rms_about_mean(x: np.ndarray) -> float:
    """:math:`\\sqrt{\\langle (x - \\langle x \\rangle)^2 \\rangle}` (RMS with the mean removed)."""
    return float(np.sqrt(np.mean((x - x.mean()) ** 2)))


def select_quantity(name, dof_names, radii, mesh_names, q, v, defl, force) -> np.ndarray:
    """Shared selector behind :meth:`SimulationResult.coordinate` (see there)."""
    if name.startswith("mesh:") or name.startswith("force:"):
        kind, mesh = name.split(":", 1)
        if mesh not in mesh_names:
            raise CaseError(f"coordinate: unknown mesh '{mesh}' (meshes: {', '.join(mesh_names)})")
        j = mesh_names.index(mesh)
        return (defl if kind == "mesh" else force)[:, j]
    base, _, axis = name.rpartition(".")
    rate = axis.endswith("_dot")
    axis = axis[:-4] if rate else axis
    key = f"{base}.{'theta' if axis in ('u', 'theta') else axis}"
    if key not in dof_names:
        raise CaseError(f"coordinate: unknown or locked coordinate '{name}' "
                        f"(free: {', '.join(dof_names)}; also mesh:NAME, force:NAME)")
    i = dof_names.index(key)
    x = (v if rate else q)[:, i]
    if axis == "theta":
        x = x / radii[i]
    return x
