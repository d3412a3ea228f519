"""The integrators compared by the benchmarks, all driven by the same gear kernel.

Every integrator advances the kernel state ``y = [z, dz/dtau]`` of a built
:class:`~gearbif.model.gear_model.GearModel` from ``tau0`` to ``tau1`` (mesh
cycles) and returns ``(y_end, seconds, info)``:

* ``dp5``       -- gearbif's numba Dormand-Prince 5(4) with located contact events
                   (:func:`gearbif.integrate.gear_flow`);
* ``Radau``, ``LSODA`` -- :func:`scipy.integrate.solve_ivp` (analytic Jacobian);
* ``odeint``    -- :func:`scipy.integrate.odeint` (ODEPACK LSODA, analytic Jacobian);
* ``nb-lsoda``, ``nb-dop853`` -- numbalsoda's LSODA and DOP853 on a ``numba.cfunc``
                   right-hand side.

The baselines see the contact state as a function of the state (derived from
the deflections inside every right-hand-side call, the same kernel
:func:`gearbif.kernels.gear.gear_rhs`). Their Python callables are compiled with
the model arrays frozen in (no per-call argument typing: ~1 us per call), so
the comparison measures the integrators, not call overhead; compilation happens
before the timed runs.

Times are process CPU seconds (``time.process_time``; the benchmark pins BLAS to
one thread), so that a loaded machine does not inflate them; wall seconds are
kept in ``info["wall"]``.
"""

from __future__ import annotations

import time

import numpy as np
from numba import carray, cfunc, njit, types

from gearbif.integrate.flow import default_atol, gear_flow
from gearbif.kernels import gear as gk

def clock():
    """(cpu, wall) seconds."""
    return time.process_time(), time.perf_counter()


def since(c0):
    """(cpu, wall) seconds elapsed since ``c0 = clock()``."""
    c, w = clock()
    return c - c0[0], w - c0[1]


ALL = ("dp5", "dop853", "transition", "Radau", "LSODA", "odeint", "nb-lsoda", "nb-dop853")


def have_numbalsoda() -> bool:
    try:
        import numbalsoda  # noqa: F401
    except ImportError:
        return False
    return True


class Problem:
    """One gear model at one mesh frequency, with frozen compiled right-hand sides."""

    def __init__(self, model, f_hz: float, torque: float | None = None):
        self.model = model
        self.f_hz = float(f_hz)
        self.args = model.args(f_hz, torque)
        self.n2 = 2 * model.n
        self.y0 = model.equilibrium_state(torque)
        self._rhs = None
        self._cfuncs = None

    def atol(self, rtol: float) -> float:
        """The absolute tolerance every integrator uses with ``rtol`` (gearbif's default)."""
        return default_atol(self.model, rtol)

    # -- compiled callables with the model frozen in ------------------------------
    def _build(self):
        G = self.model.arrays
        (minv, kb, kb_ptr, kb_col, kb_val, c, f0, ft, t_ref, idx, w, dref, b, kbar, kc, ks, ebar,
         ec, es, cs, slow, fast, fpos, m_shapes, m_stiffness, m_damping,
         m_mesh) = tuple(np.ascontiguousarray(a) for a in G)
        par = self.args[1].copy()
        nh = self.args[2].shape[0]
        nm = self.model.n_mesh
        n2 = self.n2

        @njit
        def rhs_into(t, y, out, work, mode):
            GG = gk.GearArrays(minv, kb, kb_ptr, kb_col, kb_val, c, f0, ft, t_ref, idx, w, dref,
                               b, kbar, kc, ks, ebar, ec, es, cs, slow, fast, fpos, m_shapes,
                               m_stiffness, m_damping, m_mesh)
            a = (GG, par, work)
            gk.gear_mode_from_state(t, y, a, mode)
            gk.gear_rhs(t, y, mode, a, out)

        @njit
        def jac_into(t, y, out, work, mode):
            GG = gk.GearArrays(minv, kb, kb_ptr, kb_col, kb_val, c, f0, ft, t_ref, idx, w, dref,
                               b, kbar, kc, ks, ebar, ec, es, cs, slow, fast, fpos, m_shapes,
                               m_stiffness, m_damping, m_mesh)
            a = (GG, par, work)
            gk.gear_mode_from_state(t, y, a, mode)
            gk.gear_jacobian(t, y, mode, a, out)

        work = np.zeros(nh)
        mode = np.zeros(nm, dtype=np.int64)

        def fun(t, y):
            out = np.empty(n2)
            rhs_into(t, y, out, work, mode)
            return out

        def jac(t, y):
            out = np.empty((n2, n2))
            jac_into(t, y, out, work, mode)
            return out

        y = np.zeros(n2)
        fun(0.0, y)
        jac(0.0, y)
        self._rhs = (fun, jac, rhs_into)

    def scipy_callables(self):
        if self._rhs is None:
            self._build()
        return self._rhs[0], self._rhs[1]

    def cfunc_address(self):
        """Address of a numbalsoda ``(t, u, du, p)`` cfunc; ``p`` holds [work, mode, call counter]."""
        if self._cfuncs is None:
            if self._rhs is None:
                self._build()
            rhs_into = self._rhs[2]
            n2 = self.n2
            nh = self.args[2].shape[0]
            nm = self.model.n_mesh
            sig = types.void(types.double, types.CPointer(types.double),
                             types.CPointer(types.double), types.CPointer(types.double))

            @cfunc(sig)
            def rhs_c(t, u, du, p):
                y = carray(u, (n2,))
                out = carray(du, (n2,))
                data = carray(p, (nh + nm + 1,))
                rhs_into(t, y, out, data[:nh], data[nh:nh + nm])
                data[nh + nm] += 1.0          # evaluation counter

            self._cfuncs = rhs_c
            self._data = np.zeros(nh + nm + 1)
        return self._cfuncs.address, self._data


# -- runners ------------------------------------------------------------------------

def run(name: str, prob: Problem, y0, tau0: float, tau1: float, rtol: float):
    """Integrate with integrator ``name``; returns (y_end, seconds, info dict)."""
    return RUNNERS[name](prob, np.ascontiguousarray(y0, dtype=float), float(tau0), float(tau1),
                         float(rtol))


def _kernel(method):
    def runner(prob, y0, tau0, tau1, rtol):
        t = clock()
        fl = gear_flow(prob.model, prob.args, y0, tau0, tau1, rtol=rtol, atol=prob.atol(rtol),
                       max_events=0, method=method)
        sec, wall = since(t)
        c = fl.counters
        return fl.y_end, sec, {"wall": wall, "ok": fl.ok, "nfev": int(c[0]), "steps": int(c[2]),
                               "rejected": int(c[3]), "events": int(c[4])}
    return runner


_dp5 = _kernel("dp5")


def _transition(prob, y0, tau0, tau1, rtol):
    """gearbif's transition-matrix path: a fresh flow each run (its tables are in the time)."""
    from gearbif.integrate.transition import TransitionFlow, grid_points, table_rtol_for

    t = clock()
    flow = TransitionFlow(prob.model, prob.args, grid_points(prob.f_hz),
                          table_rtol=table_rtol_for(rtol))
    fl = flow.run(y0, tau0, tau1, rtol=rtol, atol=prob.atol(rtol), max_events=0)
    sec, wall = since(t)
    c = fl.counters
    return fl.y_end, sec, {"wall": wall, "ok": fl.ok, "nfev": int(c[0]), "steps": int(c[2]),
                           "rejected": int(c[3]), "events": int(c[4]),
                           **flow.stats.counters(flow.grid)}


def _solve_ivp(method):
    def runner(prob, y0, tau0, tau1, rtol):
        from scipy.integrate import solve_ivp

        fun, jac = prob.scipy_callables()
        t = clock()
        sol = solve_ivp(fun, (tau0, tau1), y0, method=method, rtol=rtol, atol=prob.atol(rtol),
                        jac=jac)
        sec, wall = since(t)
        return sol.y[:, -1].copy(), sec, {"wall": wall, "ok": bool(sol.success), "nfev": int(sol.nfev),
                                          "njev": int(sol.njev), "steps": int(sol.t.size - 1)}
    return runner


def _odeint(prob, y0, tau0, tau1, rtol):
    from scipy.integrate import odeint

    fun, jac = prob.scipy_callables()
    t = clock()
    ys, info = odeint(fun, y0, np.array([tau0, tau1]), Dfun=jac, rtol=rtol,
                      atol=prob.atol(rtol), tfirst=True, full_output=True,
                      mxstep=2**31 - 1)
    sec, wall = since(t)
    return ys[-1].copy(), sec, {"wall": wall, "ok": info["message"].startswith("Integration successful"),
                                "nfev": int(info["nfe"][-1]), "njev": int(info["nje"][-1]),
                                "steps": int(info["nst"][-1])}


def _numbalsoda(kind):
    def runner(prob, y0, tau0, tau1, rtol):
        import numbalsoda

        addr, data = prob.cfunc_address()
        solver = numbalsoda.lsoda if kind == "lsoda" else numbalsoda.dop853
        t_eval = np.array([tau0, tau1])
        data[-1] = 0.0
        t = clock()
        usol, ok = solver(addr, y0, t_eval, data=data, rtol=rtol, atol=prob.atol(rtol),
                          mxstep=2**31 - 1)
        sec, wall = since(t)
        return usol[-1].copy(), sec, {"wall": wall, "ok": bool(ok), "nfev": int(data[-1])}
    return runner


RUNNERS = {"dp5": _dp5, "dop853": _kernel("dop853"), "transition": _transition, "Radau": _solve_ivp("Radau"), "LSODA": _solve_ivp("LSODA"),
           "odeint": _odeint, "nb-lsoda": _numbalsoda("lsoda"), "nb-dop853": _numbalsoda("dop853")}


def state_error(y, y_ref) -> float:
    """max(|dz|_inf / |z_ref|_inf, |dz'|_inf / |z'_ref|_inf): relative error of positions and velocities."""
    n = y_ref.size // 2
    ez = np.max(np.abs(y[:n] - y_ref[:n])) / np.max(np.abs(y_ref[:n]))
    ev = np.max(np.abs(y[n:] - y_ref[n:])) / np.max(np.abs(y_ref[n:]))
    return float(max(ez, ev))


@njit(cache=True)
def _rhs_loop(t0, y, mode, args, out, reps):
    acc = 0.0
    n = y.shape[0]
    for r in range(reps):
        t = t0 + 1e-3 * r
        y[r % n] += 1e-12
        gk.gear_rhs(t, y, mode, args, out)
        acc += out[n - 1]
    return acc


@njit(cache=True)
def _rhs_events_loop(t0, y, mode, args, out, g, reps):
    acc = 0.0
    n = y.shape[0]
    for r in range(reps):
        t = t0 + 1e-3 * r
        y[r % n] += 1e-12
        gk.gear_events(t, y, mode, args, g)
        acc += g[0]
    return acc


def rhs_cost(prob: Problem, y, reps: int = 2_000_000) -> tuple[float, float]:
    """Seconds per gear_rhs and per gear_events evaluation, measured in a jitted loop."""
    y = np.array(y, dtype=float)
    mode = np.ones(prob.model.n_mesh, dtype=np.int64)
    out = np.empty(prob.n2)
    g = np.empty(2 * prob.model.n_mesh)
    _rhs_loop(0.1, y, mode, prob.args, out, 10)
    _rhs_events_loop(0.1, y, mode, prob.args, out, g, 10)
    t = time.process_time()
    _rhs_loop(0.1, y, mode, prob.args, out, reps)
    t_rhs = (time.process_time() - t) / reps
    t = time.process_time()
    _rhs_events_loop(0.1, y, mode, prob.args, out, g, reps)
    t_ev = (time.process_time() - t) / reps
    return t_rhs, t_ev
