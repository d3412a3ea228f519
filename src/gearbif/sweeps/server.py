"""The start method of gearbif's worker pools, and starting their fork server early.

Light on purpose (the standard library only): a command imports it, and
:func:`start_early` launches the fork server, *before* it imports the sweep
pipeline, the verdicts and scipy itself. The server imports the same modules
and warms the kernels (:mod:`gearbif.sweeps._warmup`) in its own process
meanwhile, so on two cores the two start-ups overlap instead of following one
another: the server used to start only when the first pool was created, after
the command's own imports (about 3 s each on the development machine).
"""

from __future__ import annotations

import multiprocessing as mp

WARMUP_MODULE = "gearbif.sweeps._warmup"
GUARD_MODULE = "gearbif.sweeps._forkserver_guard"


def context(name: str | None = None):
    """The multiprocessing context of a worker pool: ``forkserver`` where available, else ``spawn``.

    The fork server preloads :data:`GUARD_MODULE` (it dies with this process),
    ``__main__`` and :data:`WARMUP_MODULE` (warm kernels in every worker).
    An unavailable ``name`` raises :class:`ValueError`, with the available ones.
    """
    methods = mp.get_all_start_methods()
    if name is None:
        name = "forkserver" if "forkserver" in methods else "spawn"
    if name not in methods:
        raise ValueError(f"mp_context: start method '{name}' not available here "
                         f"({', '.join(methods)})")
    ctx = mp.get_context(name)
    if name == "forkserver":
        ctx.set_forkserver_preload([GUARD_MODULE, "__main__", WARMUP_MODULE])
    return ctx


def start_early(workers: int, name: str | None = None) -> bool:
    """Launch the fork server now if a pool of ``workers`` > 1 processes will use it.

    Returns True when a fork server is running (it was started here or before).
    Does nothing (False) for one worker, for another start method, or when the
    server cannot be started (the pool then starts it itself, as before).
    """
    if workers <= 1:
        return False
    try:
        ctx = context(name)
    except ValueError:
        return False
    if ctx.get_start_method() != "forkserver":
        return False
    try:
        from multiprocessing import forkserver
        forkserver.ensure_running()
    except Exception:  # noqa: BLE001 - an optimisation only: the pool starts it otherwise
        return False
    return True
