"""Worker processes that exit when the process that started the pool dies.

A ``ProcessPoolExecutor`` worker blocks on its call queue; when the main
process is killed (``kill -9``, an out-of-memory kill) nothing tells it to
stop, so it -- and the multiprocessing resource tracker, which waits for every
holder of its pipe -- would run on. Every pool of gearbif therefore starts its
workers with :func:`die_with_parent` as (part of) their initializer:

* on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` makes the kernel kill the
  worker the moment its parent process exits, even while it is inside a
  numba kernel that holds the GIL;
* everywhere, a daemon thread polls every :data:`POLL_SECONDS` whether the
  parent is still the one that started the worker (``os.getppid()``) and
  whether the pool's owner (``owner_pid``: the main process, which is not the
  parent of a forkserver worker) is alive, and ends the process with
  ``os._exit`` if not.

A forkserver worker's parent is the fork server. The fork server would only
exit once every process holding its "alive" pipe is gone -- and every worker
holds it -- so it is made to die with the main process itself:
:mod:`gearbif.sweeps._forkserver_guard`, preloaded by the fork server, arms
the parent-death signal there (no thread: the fork server forks). The chain
main -> fork server -> worker then dies link by link.

Limit: where ``PR_SET_PDEATHSIG`` does not exist, only the watchdog remains,
and a worker that is inside a long compiled kernel (which holds the GIL) exits
when the kernel returns.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

POLL_SECONDS = 0.5
"""Watchdog period [s] (how long an orphaned worker may outlive its pool's owner)."""
_PR_SET_PDEATHSIG = 1


def _set_parent_death_signal() -> bool:
    """Ask the Linux kernel to SIGKILL this process when its parent exits (False elsewhere)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    except OSError:  # e.g. Windows: os.kill(pid, 0) is not a probe there
        return True
    return True


def _watch(parent_pid: int, owner_pid: int | None, period: float) -> None:
    while True:
        time.sleep(period)
        if os.getppid() != parent_pid or (owner_pid is not None and not _alive(owner_pid)):
            os._exit(1)


def die_with_parent(owner_pid: int | None = None, period: float = POLL_SECONDS,
                    watchdog: bool = True) -> None:
    """Make this (worker) process exit when its parent or ``owner_pid`` dies.

    Call it first thing in a pool worker (an ``initializer``). ``owner_pid``
    is the pid of the process that created the pool (``os.getpid()`` there).
    If the parent is already gone when this runs, the process exits at once.
    ``watchdog=False``: only the kernel's parent-death signal, no thread (for
    a process that forks).
    """
    parent = os.getppid()
    _set_parent_death_signal()
    if os.getppid() != parent or (owner_pid is not None and not _alive(owner_pid)):
        os._exit(1)   # the parent died before the death signal was armed
    if watchdog:
        threading.Thread(target=_watch, args=(parent, owner_pid, period), daemon=True,
                         name="gearbif-parent-watchdog").start()


def guarded_initializer(owner_pid: int, initializer=None, initargs=()) -> None:
    """Pool initializer: :func:`die_with_parent`, then the pool's own initializer.

    Workers also ignore :class:`~gearbif.model.case.CaseWarning`: they read the
    case again, and the main process has already said its warnings, once.
    """
    import warnings

    from gearbif.model.case import CaseWarning

    die_with_parent(owner_pid)
    warnings.simplefilter("ignore", CaseWarning)
    if initializer is not None:
        initializer(*initargs)
