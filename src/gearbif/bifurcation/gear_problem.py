"""The continuation problem of period-k gear orbits (scaled, with monitors and grazing tests).

:class:`GearOrbitProblem` is the gear's :class:`~gearbif.bifurcation.orbit_problem.OrbitProblem`:
the flow map over k mesh periods in mesh frequency or sun torque, and the monitor of every
branch point: Floquet multipliers, the RMS of ``sun.u`` (mean removed) over the orbit, and
the grazing margins per mesh, ``min (D - b)/b`` and ``min (D + b)/b``
(:mod:`gearbif.periodic.grazing`), the engine's test functions.

The monitor's integrations are shared where the results do not change: the margins'
refinement brackets of the last orbit are sampled with the coarse samples
(``options.reuse_margin_brackets``), and the corrector's residual at an iterate it expects
to converge is integrated with the monitor's samples (``options.monitor_with_residual``,
:meth:`GearOrbitProblem.final_residual`), so that the monitor at the solution integrates
nothing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..model.case import CaseError
from ..periodic import (FlowCounters, GearFlowMap, PeriodicOrbit, grazing_margins,
                        orbit_samples, orbit_samples_and_margins)
from ..periodic.grazing import sample_grid, sampled_orbit
from .orbit_problem import OrbitProblem

if TYPE_CHECKING:
    from .orbit_branch import OrbitContinuationOptions

__all__ = ["GearOrbitProblem", "PARAMETERS"]

PARAMETERS = ("mesh_frequency", "torque")


class GearOrbitProblem(OrbitProblem):
    """The scaled continuation problem of period-k gear orbits (see module docstring).

    The generic part (scaled residual, monodromy Jacobian, multipliers, the
    collapse watch of period-doubled branches) is
    :class:`~gearbif.bifurcation.orbit_problem.OrbitProblem`; this class adds
    the gear flow map, the RMS of ``sun.u`` and the grazing margins.
    """

    def __init__(self, model, period_k: int, parameter: str, fixed_value: float, p_ref: float,
                 options: OrbitContinuationOptions):
        if parameter not in PARAMETERS:
            raise CaseError(f"parameter: must be one of {PARAMETERS}, got {parameter!r}")
        other = "torque" if parameter == "mesh_frequency" else "mesh_frequency"
        self.model = model
        self.parameter = parameter
        self.fixed = {other: float(fixed_value)}
        self.options = options
        flowmap = GearFlowMap(model, period_k, parameter, self.fixed, rtol=options.rtol,
                              monodromy_rtol=options.monodromy_rtol,
                              var_basis=options.var_basis)
        super().__init__(flowmap, p_ref, name=f"period-{int(period_k)} gear orbits",
                         residual_with_monodromy=options.jacobian_update == "newton",
                         dfdp_difference=options.dfdp_difference)
        b = np.asarray(model.arrays.b)
        self.backlash_meshes = [m for m in range(model.n_mesh) if b[m] > 0]
        names = model.mesh_names
        grazing = tuple([f"grazing:contact_loss:{names[m]}" for m in self.backlash_meshes]
                        + [f"grazing:back_contact:{names[m]}" for m in self.backlash_meshes])
        self.test_names = grazing if options.grazing else ()
        self.grazing_names = grazing
        self._refined: tuple = ()           # brackets of the last margins (a hint, see grazing)
        self.margin_passes = [0, 0]         # margins evaluated, of which with a second pass
        self.monitor_flows = FlowCounters()  # the monitor's integrations
        self._sampled = None                 # (key, grid, flow) of the last final residual

    def spawn_problem(self, period_k: int) -> "GearOrbitProblem":
        """The same gear problem for period-``period_k`` orbits (same scaling and options)."""
        return GearOrbitProblem(self.model, period_k, self.parameter,
                                next(iter(self.fixed.values())), self.p_ref, self.options)

    # physical <-> scaled
    def frequency_and_torque(self, p_scaled: float) -> tuple[float, float]:
        p = self.physical(p_scaled)
        if self.parameter == "mesh_frequency":
            return p, self.fixed["torque"]
        return self.fixed["mesh_frequency"], p

    def _margins_hint(self, gm=None) -> tuple:
        """The brackets to sample with the coarse samples (:mod:`gearbif.periodic.grazing`):
        those the last margins resampled and the three on either side (the minima drift
        by up to two samples per branch step on the translational case); () unless
        ``options.reuse_margin_brackets``. With ``gm``: record its brackets first."""
        if gm is not None:
            self.margin_passes[0] += 1
            self.margin_passes[1] += int(gm.second_pass)
            self._refined = gm.refined
        if not self.options.reuse_margin_brackets:
            return ()
        n = 200 * self.period_k          # coarse samples of the margins per orbit
        return tuple(sorted({(i + d) % n for i in self._refined for d in range(-3, 4)}))

    def final_residual(self, u, lam) -> np.ndarray:
        """The residual from a flow sampled for the monitor at (u, lam), which then reads the
        samples instead of integrating the orbit again (``options.monitor_with_residual``;
        :func:`~gearbif.periodic.grazing.sampled_orbit`: the same samples)."""
        if self.residual_with_monodromy or not (self.options.monitor_with_residual
                                                and self.options.grazing and self.backlash_meshes):
            return self.residual(u, lam)
        x, pp = self.state(u), self.physical(lam)
        grid = sample_grid(self.period_k, self.options.samples_per_period, 200,
                           self._margins_hint())
        x_end, info, fr = self.flowmap.sampled(x, pp, grid.tau)
        if not info.ok:
            raise FloatingPointError(f"flow map failed: {info.message}")
        self.system.store(x, pp, x_end, info)
        self._sampled = ((x.tobytes(), pp), grid, fr)
        return (x_end - x) / self.scale

    def _samples_and_margins(self, orbit: PeriodicOrbit, with_samples: bool):
        """(samples or None, margins) of the orbit, from the flow of its final residual if
        that was sampled (:meth:`final_residual`), else integrated here."""
        key = (np.ascontiguousarray(orbit.x0, dtype=float).tobytes(), float(orbit.p))
        if self._sampled is not None and self._sampled[0] == key:
            _, grid, fr = self._sampled
            out = sampled_orbit(self.model, orbit, grid, fr, counters=self.monitor_flows)
        elif with_samples:
            out = orbit_samples_and_margins(self.model, orbit, self.options.samples_per_period,
                                            refine_hint=self._margins_hint(),
                                            counters=self.monitor_flows)
        else:
            out = None, grazing_margins(self.model, orbit, refine_hint=self._margins_hint(),
                                        counters=self.monitor_flows)
        self._margins_hint(out[1])
        return out

    def extra_monitor(self, u, p, orbit: PeriodicOrbit, out: dict) -> None:
        if self.options.grazing and self.backlash_meshes:
            samples, gm = self._samples_and_margins(orbit, True)
            out["rms"] = samples.rms("sun.u")
            out["margins"] = gm.test_functions()
        else:
            out["rms"] = orbit_samples(self.model, orbit, self.options.samples_per_period,
                                       counters=self.monitor_flows).rms("sun.u")

    def extra_probe_monitor(self, u, p, orbit: PeriodicOrbit, out: dict) -> None:
        if self.options.grazing and self.backlash_meshes:
            out["margins"] = self._samples_and_margins(orbit, False)[1].test_functions()

    def cost(self) -> dict:
        """:meth:`OrbitProblem.cost` with the monitor's integrations (orbit samples and
        grazing margins: their count, right-hand sides and steps) and the margins'
        evaluations, of which with a second integration."""
        mf = self.monitor_flows
        return {**super().cost(), "monitor_integrations": mf.flow_evaluations,
                "monitor_rhs_evaluations": mf.rhs_evaluations, "monitor_steps": mf.steps,
                "margin_evaluations": self.margin_passes[0],
                "margin_second_passes": self.margin_passes[1]}

    def test_functions(self, u, p, info) -> np.ndarray:
        return np.asarray(info["margins"], dtype=float)

    def describe(self, u, p) -> str:
        """What the orbit was doing (for stop reasons)."""
        try:
            info = self.monitor(u, p)
        except Exception as exc:  # the orbit itself may be the problem
            return f"the orbit could not be evaluated ({exc})"
        parts = []
        mu = np.asarray(info["multipliers"])
        near_one = np.min(np.abs(mu - 1.0))
        if near_one < 1e-2:
            parts.append(f"a Floquet multiplier is near +1 (|mu - 1| = {near_one:.2e}, "
                         f"a fold or branch point)")
        if "margins" in info and len(info["margins"]):
            mg = np.asarray(info["margins"])
            j = int(np.argmin(np.abs(mg)))
            if abs(mg[j]) < 1e-2:
                parts.append(f"near grazing ({self.grazing_names[j]}, margin {mg[j]:.2e} b)")
        return "; ".join(parts) if parts else "regular orbit"
