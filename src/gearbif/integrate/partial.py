"""Raw output of an integrator run; what a failed run computed, and where it stopped.

A kernel run that fails (maximum number of steps, step too small, non-finite
or diverged state, event log overflow: any negative kernel status) returns at
the time :math:`\\tau_{end}` it reached. It has filled the output samples with
:math:`\\tau_j \\le \\tau_{end}` (dense output of accepted steps) and left the
rest of its output buffers as allocated, i.e. uninitialised memory. The
helpers here keep the computed prefix and mark the rest (NaN states, contact
code :data:`~gearbif.integrate.result.CONTACT_UNKNOWN`), so that no stale
memory ever reaches a result, and say where the run stopped.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .result import CONTACT_UNKNOWN


class RawRun(NamedTuple):
    """What an integrator run (numba kernel or scipy) of ``simulate`` returns, in kernel units.

    ``y_out``, ``mode_out`` are the samples at ``tau_out`` (rows after
    ``tau_reached`` of a failed run are not computed and are marked by
    :func:`mark_uncomputed`); ``events`` the (tau, index, sign) log; ``ok`` and
    ``message`` the outcome ("ok" or what failed); ``tau_reached`` where the
    run ended.
    """

    y_out: np.ndarray
    mode_out: np.ndarray
    events: tuple
    y_end: np.ndarray
    mode_end: np.ndarray
    ok: bool
    message: str
    tau_reached: float
    counters: dict


def computed_count(tau_out: np.ndarray, complete: bool, tau_reached: float) -> int:
    """Number of leading samples of ``tau_out`` (sorted) a run computed.

    Parameters
    ----------
    tau_out : (k,) sorted sample times.
    complete : bool
        The run reached its end time (every sample is computed).
    tau_reached : float
        Where an incomplete run stopped; samples with ``tau_j <= tau_reached``
        were computed.
    """
    if complete:
        return int(tau_out.shape[0])
    if not math.isfinite(tau_reached):
        return 0
    return int(np.searchsorted(tau_out, tau_reached, side="right"))


def mark_uncomputed(y_out: np.ndarray, mode_out: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``y_out`` and ``mode_out`` with the rows from ``count`` on set to NaN and CONTACT_UNKNOWN.

    Changes the arrays in place (they are the run's own buffers) and returns them.
    """
    y_out[count:] = np.nan
    mode_out[count:] = CONTACT_UNKNOWN
    return y_out, mode_out


def stopped_at(message: str, tau_reached: float, mesh_frequency_hz: float, periods: int,
               transient_periods: int = 0) -> str:
    """Status text of a failed run: what happened and where.

    ``tau_reached`` is in mesh cycles from the start of the run (t = tau / f_m);
    ``periods`` the mesh periods of the whole run, of which the first
    ``transient_periods`` are the discarded transient. E.g. ``"maximum number
    of steps reached at t = 0.0612 s (mesh period 123 of 1000, in the
    transient)"``.
    """
    if not math.isfinite(tau_reached):
        return f"{message} (time reached not finite)"
    period = min(max(int(math.floor(tau_reached)) + 1, 1), int(periods))
    where = f"mesh period {period} of {int(periods)}"
    if transient_periods > 0:
        where += (", in the transient" if tau_reached < transient_periods else
                  f", recorded period {period - transient_periods} of {periods - transient_periods}")
    return f"{message} at t = {tau_reached / mesh_frequency_hz:.6g} s ({where})"
