"""User-defined dynamical systems: describe in plain Python, compile once, analyse like the gear.

A :class:`System` is pure description: the right-hand side as the source of a
plain Python function (or the function itself, whose source is read), named
parameters in the user's own units, optionally the Jacobian product, event
functions with discrete modes and reset maps (impacts). :func:`compile_system`
turns it into a :class:`CompiledSystem`: a generated numba module per system,
keyed by a SHA-256 of everything that enters it, written once to a per-user
cache directory so that numba's ``cache=True`` applies across processes (the
second process loads machine code instead of compiling).

API
---
>>> from gearbif.systems import System, Event, compile_system
>>> duffing = System(
...     name="duffing",
...     rhs='''
... def rhs(t, y, p, out):
...     out[0] = y[1]
...     out[1] = -p[0] * y[1] - y[0] - p[1] * y[0] ** 3 + p[2] * cos(p[3] * t)
... ''',
...     parameters={"c": 0.1, "k3": 1.0, "F": 0.2, "omega": 1.0},
...     forcing_frequency="omega")
>>> sys_ = compile_system(duffing)          # doctest: +SKIP

``System(name, rhs, parameters, *, state=None, jvp=None, events=(), forcing_frequency=None,
forcing_period=None, units=None)``

``rhs``
    ``def rhs(t, y, p, out)`` (smooth) or ``def rhs(t, y, mode, p, out)``
    (mode-dependent field): writes f(t, y; p, mode) into ``out``. ``p`` is the
    float64 array of the parameters in the order of ``parameters``; ``mode``
    the int64 array of event sides (below). The body may use ``np`` (numpy),
    ``math`` and the names ``sin cos tan exp log sqrt tanh sinh cosh atan2
    fabs copysign pi``, and must be numba-compilable (no Python objects).
``jvp`` (optional)
    ``def jvp(t, y, p, V, out)`` or ``def jvp(t, y, mode, p, V, out)``:
    ``out[:, j] = J(t, y) @ V[:, j]`` for the (n, m) matrix V. Default: the
    central difference of the field along each column,

    .. math:: J v \\approx \\frac{f(y + h v) - f(y - h v)}{2h}, \\qquad
              h = \\frac{\\epsilon (1 + \\|y\\|_\\infty)}{\\|v\\|_\\infty},
              \\quad \\epsilon = 6\\cdot10^{-6} \\approx \\epsilon_{mach}^{1/3},

    with truncation error :math:`O(h^2 \\|f'''\\|)` and rounding error
    :math:`O(\\epsilon_{mach} \\|f\\| / h)`: about 1e-10 relative for fields of
    order one, exact up to rounding (about 2e-11) for fields linear in y
    (piecewise-linear systems in each mode). ``FD_JVP_STEP`` is ε.
``parameters``
    ``{name: default value}`` in the user's units (ordered; ``p[i]`` in the
    functions is the i-th). ``units`` optionally names their units
    (``{"omega": "rad/s"}``) for output.
``forcing_frequency`` / ``forcing_period``
    A forced (non-autonomous) system has period T = 2π/p[forcing_frequency]
    (angular frequency parameter) or ``forcing_period`` (a number or a Python
    callable ``params dict -> T``). Neither: the system is autonomous.
``events``
    A sequence of :class:`Event`. The discrete ``mode`` is an int64 array with
    one entry per event: ``mode[i] = +1`` on the side h_i >= 0 of a *switching*
    event (no reset) and ``-1`` on the other side; it flips when event i fires
    (mode-dependent vector field; the variational equations get the saltation
    matrix of the field jump, :mod:`gearbif.kernels.events`). For a *reset*
    event ``mode[i]`` stays ``+1`` (the admissible side).

``Event(name, function, *, direction=0, reset=None, gradient=None, reset_jacobian=None)``

``function``
    ``def h(t, y, p)`` returning the event function (a float). Its gradient
    ``gradient`` (optional, ``def grad(t, y, p, out)``, ``out[:n] = dh/dy``,
    ``out[n] = dh/dt``) defaults to central differences with the same ε.
``direction``
    0 any crossing, +1 only rising, -1 only falling.
``reset`` (optional)
    ``def reset(t, y, p, out)``: the state jumps y+ = R(y-) when the event
    fires (an impact with restitution r: ``out[1] = -r * y[1]``). A reset
    event needs a direction (it fires when the trajectory reaches the
    constraint, -1 for h > 0 in free flight). The monodromy is mapped by
    the saltation matrix of the reset

    .. math:: S = R_y + \\frac{(f^+ - R_y f^-)\\, \\nabla h^T}{\\nabla h \\cdot f^- + h_t},

    :math:`f^- = f(t, y^-)`, :math:`f^+ = f(t, R(y^-))`, with the reset
    Jacobian :math:`R_y` from ``reset_jacobian`` (``def rj(t, y, p, out)``,
    (n, n) out) or central differences of R.

:func:`compile_system` ``(system) -> CompiledSystem``: loads (or generates
and compiles once) the numba module; ``CompiledSystem`` has ``system``,
``n``, ``n_events``, ``fields`` (the generated module: ``rhs``, ``jvp``,
``events``, ``event_grad``, ``on_event``, ``reset``, ``reset_jacobian``, numba
dispatchers of the signatures of :mod:`gearbif.kernels.user_integrate` with
``args = p``), ``integrate(...)`` (the shared cached integrator kernel on
these callables, arguments of :func:`gearbif.kernels.rk.integrate` after the
callables), ``params(values=None, **overrides) -> p`` (float64 array in user
units), ``initial_mode(t, y, p)``, ``field(t, y, p, mode=None)``,
``event_values(t, y, p)``, ``reset_events``, ``directions``, ``source_hash``
and ``module_path``.

Compile once: the integrator is one numba kernel for every system, taking the
system's functions as first-class function values
(:func:`gearbif.kernels.user_integrate.integrate_user`), compiled once per
machine; a system compiles only its own small functions, eagerly for one
signature each, cached with its generated module.

Flows, periodic orbits and branches of a compiled system:
:func:`gearbif.integrate.system_flow.system_flow`,
:class:`gearbif.periodic.system_flowmap.SystemFlowMap`,
:func:`gearbif.bifurcation.system_branch.system_orbit` (one periodic orbit by
shooting), :func:`gearbif.bifurcation.system_branch.continue_system` (branches in the
user's parameter units: ``SystemBranch.p``, ``.folds``, ``.special_points``).
Resets (impacts) are applied by the driver ``system_flow`` between kernel calls
(the reset event is terminal for the kernel), with their saltation matrix.

Cache directory
---------------
``$GEARBIF_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/gearbif`` or
``~/.cache/gearbif``; generated modules live in its ``systems/`` folder (one
package per source hash; numba's cache files in its ``__pycache__`` unless
``NUMBA_CACHE_DIR`` is set). Deleting the folder is always safe.
"""

from .description import FD_JVP_STEP, Event, System
from .compiled import CompiledSystem, cache_dir, compile_system

__all__ = ["System", "Event", "FD_JVP_STEP", "CompiledSystem", "compile_system", "cache_dir"]
