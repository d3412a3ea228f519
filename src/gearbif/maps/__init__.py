"""Stability maps over speed x torque: grid, per-point computation, crash-safe store, runner."""

from .from_sweep import SweepMapPoints
from .grid import MapGrid, mesh_frequency_from_rpm, parse_range, rpm_from_mesh_frequency
from .point import MapOptions, compute_point, deterministic_fields
from .runner import MapResult, compute_map, read_map
from .store import MapStore, StoreError, atomic_write_json, load_points, read_manifest

__all__ = ["MapGrid", "parse_range", "mesh_frequency_from_rpm", "rpm_from_mesh_frequency",
           "MapOptions", "compute_point", "deterministic_fields", "MapResult", "compute_map",
           "read_map", "MapStore", "StoreError", "atomic_write_json", "load_points",
           "read_manifest", "SweepMapPoints"]
