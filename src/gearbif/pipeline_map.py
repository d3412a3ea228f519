"""The main job's map (:func:`gearbif.pipeline.run_analysis`, step 3): its grid, the
chains it shares with the sweep, and running it on the job's pool."""

from __future__ import annotations


def map_grid(case, opts, lo, hi, notes):
    """The map's grid (None: no map, with a note saying why)."""
    import importlib.util

    if opts.map_points == 0 or not opts.map_torque_factors:
        return None
    if importlib.util.find_spec("gearbif.maps") is None:
        notes.append("map: gearbif.maps is not available")
        return None
    if case.sun_torque == 0:
        notes.append("map: the case torque is 0, no torques to scale; map skipped")
        return None
    from .maps import MapGrid
    from .maps.grid import range_values

    torques = tuple(sorted(float(case.sun_torque * x) for x in opts.map_torque_factors))
    n = opts.map_points
    return MapGrid(range_values(lo, hi, n), torques, f"{lo:g}:{hi:g}:{n}",
                   ",".join(f"{t:g}" for t in torques), "hz", None)


def map_options(opts):
    """The MapOptions of the job's map (its verdicts with the ``map_`` budgets of ``opts``)."""
    from .maps import MapOptions

    return MapOptions(verdict=opts.verdict_options(map_=True))


def map_chains_of_sweep(case, case_toml, model, opts, spec, grid):
    """A :class:`~gearbif.maps.SweepMapPoints` when the map's chains at the case torque are
    the sweep's branches and are computed (not scaled), else None.

    They are when the map has the sweep's frequencies (exactly), its verdict options
    are the sweep's, and the case torque is the map's reference torque (the largest,
    where the response scales with torque) or nothing is scaled.
    """
    if grid is None or spec.verdict is None:
        return None
    from .maps import SweepMapPoints
    from .maps.scaled import scaling_plan

    torque = float(case.sun_torque)
    mo = map_options(opts)
    if torque not in grid.torque or tuple(grid.mesh_frequency_hz) != tuple(spec.values) \
            or spec.fixed != torque or mo.verdict != spec.verdict:
        return None
    plan, _ = scaling_plan(model, grid, mo.torque_scaling)
    if plan is not None and plan.reference_torque != torque:
        return None      # that row is scaled from another torque's, not computed
    return SweepMapPoints(case_toml, torque, grid.mesh_frequency_hz)


def run_map(case, opts, grid, out, pool, n_workers, progress, cmd, say, given=None):
    """The job's map into ``out/map`` (resumed if there), on ``pool`` when given; None without a grid."""
    if grid is None:
        return None
    from .maps import compute_map

    mo = map_options(opts)
    torques = grid.torque
    say(f"map: {len(grid.mesh_frequency_hz)} frequencies x {len(torques)} torques "
        f"({', '.join(f'{t:g}' for t in torques)} N m), up and down, a verdict at each point "
        f"(evidence up to {mo.verdict.max_periods} periods)")
    resume = (out / "map" / "manifest.json").exists()
    return compute_map(case, grid, mo, out / "map", resume=resume,
                       workers=0 if pool is None else n_workers, scheduler=pool,
                       progress=progress, command_line=cmd, given=given)
