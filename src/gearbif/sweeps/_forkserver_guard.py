"""Preloaded by the fork server of :func:`gearbif.sweeps.parallel_sweeps` only: on import the
fork server arms the parent-death signal, so it dies with the main process and takes its
workers with it (see :mod:`gearbif.sweeps.worker_guard`). Not for import anywhere else."""

from gearbif.sweeps.worker_guard import die_with_parent

die_with_parent(watchdog=False)
