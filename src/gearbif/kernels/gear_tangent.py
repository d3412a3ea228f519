"""One tangent vector carried in the state: f(y) and J(y) v from one callable.

The largest Lyapunov exponent (the verdicts' evidence) integrates the gear's
state y (2n entries) with one tangent vector v, ``v' = J(t, y; mode) v``. The
matrix path of :func:`gearbif.kernels.rk.integrate` carries v as a one-column
matrix beside the state: a second stage array, a second pass of stage sums
and a second callable per stage. Here v is appended to the state instead,
``z = [y, v]`` (4n entries), and one callable per stage computes both halves:

.. math:: \\dot z = \\begin{pmatrix} f(t, y) \\\\ J(t, y)\\, v \\end{pmatrix}.

The integrator controls the step on y alone (``ctrl.atol`` has 2n entries,
see :func:`gearbif.kernels.rk.integrate`), so y takes the same steps, with the
same arithmetic, as a plain flow: the trajectory is bit for bit the one of
the matrix path, and v differs from it by rounding only. The gear's event
functions and their gradients read y alone and serve as they are; at a
contact change, :func:`on_event_tangent_full` applies the saltation matrix to
v as the matrix path does (:func:`gearbif.kernels.events.apply_saltation`).
A pointer call, a stage array and a pass of stage sums less per stage, and
J v reading the harmonics and mesh stiffnesses that f has just left in
``work``, make lambda_1 0.60-0.68 times as costly on the translational paper
case (``benchmarks/bench_tangent.py``).

The kernels exist for the full model (no condensed coordinates); a condensed
model takes the matrix path.
"""

import numpy as np

from . import gear_full as gf
from .caching import cached_kernel
from .events import field_jumps, saltation_update
from .gear import event_grad_full, gear_on_event, rhs_full
from .gear_terms import FAST


@cached_kernel(fastmath=FAST)
def rhs_tangent_full(t, z, mode, args, out):
    """``out = [f(t, y), J(t, y) v]`` for ``z = [y, v]`` (full model)."""
    G, par, work = args
    n2 = z.shape[0] // 2
    gf._rhs_full(t, z[:n2], mode, G, par, work, out[:n2])
    gf._jvp_one_vector(t, mode, G, par, work, z[n2:], out[n2:], True)   # k_m(tau) as f left it


@cached_kernel
def on_event_tangent_full(i, direction, t, z, mode, args):
    """The contact change of event i (:func:`gearbif.kernels.gear.gear_on_event`), then v <- S v.

    S is the saltation matrix of the event at the state y
    (:func:`gearbif.kernels.events.saltation_update`; none where the vector
    field is continuous across the event), from the full model's compiled
    field and event gradient, as the matrix path's ``apply_saltation`` computes it.
    """
    n2 = z.shape[0] // 2
    mode_old = mode.copy()
    gear_on_event(i, direction, t, z, mode, args)
    changed = False
    for q in range(mode.shape[0]):
        if mode[q] != mode_old[q]:
            changed = True
    if not changed:
        return
    y = z[:n2].copy()     # (the compiled kernels of the plain flow, called as they are)
    fm = np.empty(n2)
    fp = np.empty(n2)
    rhs_full(t, y, mode_old, args, fm)
    rhs_full(t, y, mode, args, fp)
    if field_jumps(fm, fp):
        grad = np.empty(n2 + 1)
        event_grad_full(i, t, y, mode, args, grad)
        saltation_update(fm, fp, grad, z[n2:].reshape((n2, 1)), np.empty((n2, 1)))
