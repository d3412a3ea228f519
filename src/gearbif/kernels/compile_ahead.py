"""Compile one cached kernel in a second process while this one compiles the others.

A cold start (empty numba cache) of a gear command compiles the integrator
:func:`gearbif.kernels.rk.integrate` and, independently of it, the gear
callables and the Runge-Kutta pair that reach it as function pointers
(:mod:`gearbif.kernels.gear_integrate`). numba compiles under one global lock,
so in one process these run one after the other. The integrator needs only
the callables' *signatures*, not their code: :func:`start` hands its argument
types to a fresh interpreter, which compiles it into the on-disk cache, while
this process compiles the callables; :meth:`AheadCompilation.finish` then waits
for it, and the caller's own ``compile`` loads the result from the cache. On a
machine with two cores the cold start is then about the longer of the two
instead of their sum (``benchmarks/bench_cold_start.py``).

Nothing depends on the second process succeeding: when it fails, is slow or
cannot write the cache, the caller's ``compile`` compiles in this process as
before. It is not started when the kernel is already cached or compiled here,
when numba's JIT is disabled, or when ``GEARBIF_COMPILE_AHEAD=0``. The second
process compiles what this one would otherwise compile itself, so the total
work is the same; only its order changes.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from dataclasses import dataclass

from .caching import is_cached

#: Environment switch: ``0`` turns compiling ahead off (for this process and its children).
ENV_SWITCH = "GEARBIF_COMPILE_AHEAD"

#: Longest wait for the second process [s]; after it, this process compiles by itself.
WAIT_SECONDS = 600.0

_CHILD = (
    "import importlib, pickle, sys\n"
    "module, name, arg_types = pickle.load(sys.stdin.buffer)\n"
    "getattr(importlib.import_module(module), name).compile(arg_types)\n"
)


def enabled() -> bool:
    """True unless ``GEARBIF_COMPILE_AHEAD=0`` or numba's JIT is disabled."""
    if os.environ.get(ENV_SWITCH, "1").strip() == "0":
        return False
    from numba.core import config
    return not config.DISABLE_JIT


@dataclass
class AheadCompilation:
    """A kernel being compiled by a second process (:func:`start`)."""

    process: subprocess.Popen | None

    def finish(self, timeout: float = WAIT_SECONDS) -> bool:
        """Wait for the second process; True when it ended normally (the cache then holds the kernel).

        Interrupted while waiting (Ctrl-C), or after ``timeout`` seconds, it stops the
        second process instead.
        """
        if self.process is None:
            return False
        try:
            return self.process.wait(timeout=timeout) == 0
        except subprocess.TimeoutExpired:
            self.cancel()
            return False
        except BaseException:
            self.cancel()
            raise
        finally:
            self.process = None

    def cancel(self) -> None:
        """Stop the second process (this one then compiles by itself)."""
        if self.process is not None:
            self.process.kill()
            self.process.wait()
            self.process = None


def start(dispatcher, arg_types: tuple) -> AheadCompilation:
    """Start compiling ``dispatcher`` for ``arg_types`` (numba types) in a second process.

    Returns a handle whose :meth:`~AheadCompilation.finish` the caller awaits
    before its own ``dispatcher.compile(arg_types)``. Nothing is started
    (``process`` None) when the kernel is compiled in this process or cached
    already, or compiling ahead is off (:func:`enabled`).
    """
    arg_types = tuple(arg_types)
    if not enabled() or arg_types in dispatcher.overloads or is_cached(dispatcher, arg_types):
        return AheadCompilation(None)
    return AheadCompilation(spawn(dispatcher, arg_types))


def spawn(dispatcher, arg_types: tuple, env: dict | None = None) -> subprocess.Popen | None:
    """A fresh interpreter compiling ``dispatcher`` for ``arg_types`` into the on-disk cache.

    ``env`` is its environment (default: this one's); compiling ahead is off in it.
    None when the process cannot be started or the types cannot be handed over.
    """
    fn = dispatcher.py_func
    env = dict(os.environ if env is None else env)
    env[ENV_SWITCH] = "0"
    try:
        payload = pickle.dumps((fn.__module__, fn.__name__, tuple(arg_types)), protocol=-1)
        process = subprocess.Popen([sys.executable, "-c", _CHILD], stdin=subprocess.PIPE,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        process.stdin.write(payload)
        process.stdin.close()
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        return None
    return process
