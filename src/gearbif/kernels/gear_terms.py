"""Terms of the gear vector field shared by the kernels: harmonics, series, deflections, dead zone."""

import numpy as np
from numba import njit

TWO_PI = 2.0 * np.pi


@njit(cache=True, inline="always")
def _harmonics(t, work, nh):
    """work[h] = cos(2 pi (h+1) tau), work[nh + h] = sin(2 pi (h+1) tau) (angle-addition recurrence)."""
    c1 = np.cos(TWO_PI * t)
    s1 = np.sin(TWO_PI * t)
    c, s = c1, s1
    for h in range(nh):
        work[h] = c
        work[nh + h] = s
        c, s = c * c1 - s * s1, s * c1 + c * s1


@njit(cache=True, inline="always")
def _series(mean, cc, ss, m, work, nh):
    """mean + sum_h cc[m, h] cos(2 pi (h+1) tau) + ss[m, h] sin(2 pi (h+1) tau) (harmonics in work)."""
    val = mean
    for h in range(cc.shape[1]):
        val += cc[m, h] * work[h] + ss[m, h] * work[nh + h]
    return val


@njit(cache=True, inline="always")
def _series_dt(cc, ss, m, work, nh):
    """d/dtau of the series of row m (harmonics in work)."""
    val = 0.0
    for h in range(cc.shape[1]):
        val += TWO_PI * (h + 1.0) * (ss[m, h] * work[h] - cc[m, h] * work[nh + h])
    return val


@njit(cache=True, inline="always")
def _deflection(dref, w, idx, m, z):
    """Delta_m = Delta_ref,m + w_m . z (at most six terms)."""
    d = dref[m]
    for j in range(6):
        d += w[m, j] * z[idx[m, j]]
    return d


@njit(cache=True, inline="always")
def dead_zone(d, b, s):
    """g(D) for the contact state s (b = 0: linear)."""
    if b == 0.0:
        return d
    if s > 0:
        return d - b
    if s < 0:
        return d + b
    return 0.0


# reassociation lets LLVM vectorise the dense products; no NaN/inf assumptions
FAST = {"reassoc", "contract", "nsz"}
