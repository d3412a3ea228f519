"""The gear state carried across a grid of the mesh period by transition matrices.

Inside one contact state the gear's vector field is affine in the state and
depends on time only through the mesh phase ``tau mod 1``
(:mod:`gearbif.kernels.gear_full`), so over the sub-interval
``[tau_j, tau_{j+1}]`` of a grid of G points per mesh period the exact flow is

.. math:: y(\\tau_{j+1}) = \\Phi_j\\, y(\\tau_j) + p_j ,

the same ``Phi_j`` (state-transition matrix) and ``p_j`` (response from rest)
in every period: one matrix-vector product per sub-interval, whatever the
stiffness of the bearing and ring modes inside it.
:func:`walk_grid` takes such steps while every event function (the contact
changes, :func:`gearbif.kernels.gear_full._events_full`) keeps its sign and the
cubic Hermite screen of :func:`gearbif.kernels.events.dip_suspected` excludes
a dip through zero in between; at the first sub-interval where either fails it
stops, so that the caller integrates that one with located events.
"""

import numpy as np

from .caching import cached_kernel
from .events import RATE_EPS, dip_suspected
from .gear_full import _events_full

#: walk_grid's stop reasons
WALK_DONE = 0          # reached the last grid point asked for
WALK_SCREENED = 1      # sub-interval j needs located events (a sign change or a possible dip)
WALK_OFF_GRID = 2      # a sample lies strictly inside sub-interval j
WALK_DIVERGED = 3      # the state left the divergence bound or stopped being finite
WALK_NO_TABLE = 4      # sub-interval j of this contact state has no table entry yet


@cached_kernel(fastmath={"reassoc", "contract", "nsz"})
def _propagate(Phi_j, p_j, y, out):
    """out = Phi_j y + p_j (dense)."""
    n = y.shape[0]
    for i in range(n):
        s = p_j[i]
        for k in range(n):
            s += Phi_j[i, k] * y[k]
        out[i] = s


@cached_kernel
def event_values_and_rates(t, y, mode, args, eps, g, r, ytmp, gtmp):
    """g = the event functions at (t, y); r = their tau-derivatives along the flow.

    The gear's event functions depend on the coordinates and (through a
    transmission error) on tau only, and the first half of the field is the
    velocity half of the state, so the forward difference over ``eps`` along
    ``(dz/dtau, 0)`` is exact up to round-off.
    """
    G, par, work = args
    _events_full(t, y, mode, G, par, work, g)
    n = y.shape[0] // 2
    for k in range(n):
        ytmp[k] = y[k] + eps * y[n + k]
        ytmp[n + k] = y[n + k]
    _events_full(t + eps, ytmp, mode, G, par, work, gtmp)
    for i in range(g.shape[0]):
        r[i] = (gtmp[i] - g[i]) / eps


@cached_kernel
def walk_grid(Phi, p, built, args, mode, y, j, j_end, grid, sample_pos, i_out, y_out, mode_out,
              y_bound):
    """Advance y over grid sub-intervals j, j+1, ... up to grid point j_end.

    Parameters
    ----------
    Phi, p : (G, n2, n2), (G, n2) transition matrices and rest responses of
        the present contact state, sub-interval ``j mod G``; ``built[j mod G]``
        says whether that entry has been computed.
    args, mode : the gear's arguments and contact state (not changed here).
    y : (n2,) state at grid point j (tau = j / grid), advanced in place.
    j, j_end : global grid indices, j <= j_end.
    grid : points per mesh period, G.
    sample_pos : (k,) sorted sample times in grid units (tau * grid); i_out the
        first not yet filled. Samples on a grid point are filled from the state
        there (with ``mode``); one strictly inside a sub-interval stops the walk.
    y_bound : largest |y_i| that is not a divergence.

    Returns
    -------
    j, i_out, reason, steps
        The grid point reached (y is the state there), the next sample, a
        ``WALK_*`` code and the number of sub-intervals taken.
    """
    n2 = y.shape[0]
    nev = 2 * mode.shape[0]
    h = 1.0 / grid
    eps = RATE_EPS * h
    ynew = np.empty(n2)
    ytmp = np.empty(n2)
    gtmp = np.empty(nev)
    g = np.empty(nev)
    r = np.empty(nev)
    g_new = np.empty(nev)
    r_new = np.empty(nev)
    event_values_and_rates(j * h, y, mode, args, eps, g, r, ytmp, gtmp)
    n_out = sample_pos.shape[0]
    steps = 0
    reason = WALK_DONE
    while True:
        # samples at the present grid point
        while i_out < n_out and sample_pos[i_out] <= j + 1e-9:
            for k in range(n2):
                y_out[i_out, k] = y[k]
            for k in range(mode.shape[0]):
                mode_out[i_out, k] = mode[k]
            i_out += 1
        if j >= j_end:
            break
        if i_out < n_out and sample_pos[i_out] < j + 1 - 1e-9:
            reason = WALK_OFF_GRID
            break
        jj = j % grid
        if not built[jj]:
            reason = WALK_NO_TABLE
            break
        _propagate(Phi[jj], p[jj], y, ynew)
        t1 = (j + 1) * h
        event_values_and_rates(t1, ynew, mode, args, eps, g_new, r_new, ytmp, gtmp)
        screened = False
        for i in range(nev):
            if (g[i] > 0.0) != (g_new[i] > 0.0) or g_new[i] == 0.0:
                screened = True
                break
            if dip_suspected(g[i], g_new[i], r[i], r_new[i], h):
                screened = True
                break
        if screened:
            reason = WALK_SCREENED
            break
        escaped = False
        for k in range(n2):
            v = ynew[k]
            if not (abs(v) <= y_bound):
                escaped = True
        if escaped:
            reason = WALK_DIVERGED
            break
        for k in range(n2):
            y[k] = ynew[k]
        for i in range(nev):
            g[i] = g_new[i]
            r[i] = r_new[i]
        j += 1
        steps += 1
    return j, i_out, reason, steps
