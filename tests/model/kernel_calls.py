"""Calls of the gear kernels on one state, for the kernel tests of this folder.

They call the kernels of the model's kind (:func:`gearbif.kernels.gear.kernels_for`),
the ones the integrator receives; :func:`dispatched` checks on the same state that
the ``gear_*`` kernels, which branch at run time, give the same values.
"""

import numpy as np

from gearbif.kernels import gear as gk


def kernel_mode(args, tau, y, nm):
    mode = np.empty(nm, dtype=np.int64)
    gk.kernels_for(args).mode_from_state(float(tau), np.ascontiguousarray(y), args, mode)
    return mode


def kernel_rhs(args, tau, y, mode):
    out = np.empty_like(y)
    gk.kernels_for(args).rhs(float(tau), np.ascontiguousarray(y), mode, args, out)
    return out


def kernel_jac(args, tau, y, mode):
    out = np.empty((y.size, y.size))
    gk.kernels_for(args).jvp(float(tau), np.ascontiguousarray(y), mode, args, np.eye(y.size),
                             out)
    return out


def dispatched(args, tau, y, mode):
    """(rhs, dense Jacobian) of the run-time branching kernels gear_rhs / gear_jacobian."""
    y = np.ascontiguousarray(y)
    f = np.empty_like(y)
    J = np.empty((y.size, y.size))
    gk.gear_rhs(float(tau), y, mode, args, f)
    gk.gear_jacobian(float(tau), y, mode, args, J)
    return f, J
