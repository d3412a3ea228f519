"""Brute-force sweeps with continuation: frequency and torque sweeps, parallel branches.

The names below are imported on first use (:mod:`gearbif._lazy`): reading or
writing a sweep result (:mod:`gearbif.sweeps.result`) does not load the sweep
pipeline, its verdicts and scipy.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "SweepBranch": ".result",
    "SweepResult": ".result",
    "coordinate_unit": ".result",
    "velocity_coordinate": ".result",
    "SweepSpec": ".sweep",
    "frequency_sweep": ".sweep",
    "frequency_sweep_spec": ".sweep",
    "run_sweep": ".sweep",
    "torque_sweep": ".sweep",
    "torque_sweep_spec": ".sweep",
    "parallel_sweeps": ".parallel",
}

lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
