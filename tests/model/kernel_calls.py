"""Calls of the gear kernels on one state, for the kernel tests of this folder."""

import numpy as np

from gearbif.kernels import gear as gk


def kernel_mode(args, tau, y, nm):
    mode = np.empty(nm, dtype=np.int64)
    gk.gear_mode_from_state(float(tau), np.ascontiguousarray(y), args, mode)
    return mode


def kernel_rhs(args, tau, y, mode):
    out = np.empty_like(y)
    gk.gear_rhs(float(tau), np.ascontiguousarray(y), mode, args, out)
    return out


def kernel_jac(args, tau, y, mode):
    out = np.empty((y.size, y.size))
    gk.gear_jacobian(float(tau), np.ascontiguousarray(y), mode, args, out)
    return out
