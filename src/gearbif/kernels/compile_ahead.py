"""Compile cached kernels in a second process while this one compiles the others.

A cold start (empty numba cache) of a gear command compiles the integrator
:func:`gearbif.kernels.rk.integrate` and, independently of it, the gear
callables and the Runge-Kutta pair that reach it as function pointers
(:mod:`gearbif.kernels.gear_integrate`). numba compiles under one global lock,
so in one process these run one after the other. The integrator needs only
the callables' *signatures*, not their code: it is handed, as argument types,
to a second interpreter (a :class:`CompileHelper`), which compiles it into the
on-disk cache while this process compiles the callables; the caller's own
``compile`` then loads the result from the cache. On a machine with two cores
the cold start is then about the longer of the two instead of their sum
(``benchmarks/bench_cold_start.py``).

The helper takes any number of kernels, one after the other
(:meth:`CompileHelper.submit`), and says when each is done; the caller hands
it more as soon as it is idle (:meth:`CompileHelper.idle`), so that both
cores stay busy until the last kernel is compiled
(:func:`gearbif.kernels.gear_integrate._prepare`). It is started *warm*
(:func:`warm_up`, from the command line before a command parses its case):
it imports numba and the kernels' modules and sets up numba's compiler while
the command is still reading its input, which takes a second off the
integrator's path.

Nothing depends on the helper succeeding: when it fails, is slow or cannot
write the cache, the caller's ``compile`` compiles in this process as before.
No helper is started when the kernel is already cached or compiled here, when
numba's JIT is disabled, or when ``GEARBIF_COMPILE_AHEAD=0``. The helper
compiles what this process would otherwise compile itself, so the total work
is the same; only its order changes.
"""

from __future__ import annotations

import atexit
import os
import pickle
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass

from .caching import disk_cache, has_current_entry, is_cached

#: Environment switch: ``0`` turns compiling ahead off (for this process and its children).
ENV_SWITCH = "GEARBIF_COMPILE_AHEAD"

#: Longest wait for the second process [s]; after it, this process compiles by itself.
WAIT_SECONDS = 600.0

#: What a helper imports while it waits for its first kernel.
WARM_MODULES = ("gearbif.kernels.gear_integrate",)

# The helper: import, set up numba's compiler (one tiny uncached function), then compile
# each (module, qualified name, argument types) read from stdin and answer "number ok" on
# stdout (numbered from 0 in the order received), until stdin ends.
_CHILD = """\
import importlib, pickle, sys
for name in sys.argv[1:]:
    importlib.import_module(name)
from numba import njit
njit(lambda x: x + 1)(1)
inp, out = sys.stdin.buffer, sys.stdout.buffer
number = -1
while True:
    try:
        module, qualname, arg_types = pickle.load(inp)
    except EOFError:
        break
    number += 1
    try:
        obj = importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
        obj.compile(arg_types)
        ok = 1
    except Exception:
        ok = 0
    out.write(b"%d %d\\n" % (number, ok))
    out.flush()
"""


def enabled() -> bool:
    """True unless ``GEARBIF_COMPILE_AHEAD=0`` or numba's JIT is disabled."""
    if os.environ.get(ENV_SWITCH, "1").strip() == "0":
        return False
    from numba.core import config
    return not config.DISABLE_JIT


def _reachable(dispatcher) -> tuple[str, str] | None:
    """(module, qualified name) under which a fresh interpreter finds ``dispatcher``, or None."""
    fn = dispatcher.py_func
    module, qualname = fn.__module__, fn.__qualname__
    obj = sys.modules.get(module)
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
    return (module, qualname) if obj is dispatcher else None


def job_payload(dispatcher, arg_types: tuple) -> bytes | None:
    """What a helper reads to compile ``dispatcher`` for ``arg_types``; None when it cannot.

    It cannot when the kernel has no on-disk cache (what the helper compiled would
    never reach this process), is not reachable by module and name from a fresh
    interpreter, or its argument types do not pickle.
    """
    where = _reachable(dispatcher)
    if where is None or disk_cache(dispatcher) is None:
        return None
    try:
        return pickle.dumps((*where, tuple(arg_types)), protocol=-1)
    except (pickle.PicklingError, TypeError, AttributeError):
        return None


class CompileHelper:
    """A second interpreter that compiles cached kernels on request, one after the other.

    Start it with :meth:`start`; :meth:`submit` hands it a kernel and its
    argument types and returns a job number; :meth:`wait` waits for a job (or
    all), :meth:`idle` says, without waiting, whether it has finished all it
    was given. :meth:`close` lets it end after its current kernel,
    :meth:`cancel` stops it at once.
    """

    def __init__(self, process: subprocess.Popen):
        self.process = process
        self._submitted = 0
        self._results: dict[int, bool] = {}
        self._ended = False
        self._changed = threading.Condition()
        # answers are read by a thread of their own (a pipe cannot be polled everywhere)
        self._reader = threading.Thread(target=self._read_answers, args=(process.stdout,),
                                        name="gearbif-compile-answers", daemon=True)
        self._reader.start()

    @classmethod
    def start(cls, env: dict | None = None,
              warm: tuple[str, ...] = WARM_MODULES) -> CompileHelper | None:
        """A new helper importing ``warm``; ``env`` its environment (default: this one's).

        Compiling ahead is off in the helper itself. None when it cannot be started.
        """
        env = dict(os.environ if env is None else env)
        env[ENV_SWITCH] = "0"
        try:
            process = subprocess.Popen([sys.executable, "-c", _CHILD, *warm],
                                       stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                       stderr=subprocess.DEVNULL, env=env)
        except OSError:
            return None
        return cls(process)

    @property
    def alive(self) -> bool:
        """True while the helper process runs and takes kernels."""
        return self.process is not None and self.process.poll() is None

    def submit(self, dispatcher, arg_types: tuple) -> int | None:
        """Hand over ``dispatcher`` for ``arg_types`` (numba types); its job number, or None.

        None when the helper has ended or the kernel cannot be handed over (see
        :func:`job_payload`).
        """
        return self.submit_payload(job_payload(dispatcher, arg_types))

    def submit_payload(self, payload: bytes | None) -> int | None:
        """:meth:`submit` of a kernel already made a :func:`job_payload`."""
        if payload is None or not self.alive:
            return None
        with self._changed:
            try:
                self.process.stdin.write(payload)
                self.process.stdin.flush()
            except (OSError, ValueError):
                return None
            self._submitted += 1
            return self._submitted - 1

    def _read_answers(self, stream) -> None:
        """The answer thread: record each "number ok" line until the helper's output ends."""
        try:
            for line in stream:
                parts = line.split()
                if len(parts) == 2 and parts[0].isdigit():
                    with self._changed:
                        self._results[int(parts[0])] = parts[1] == b"1"
                        self._changed.notify_all()
        except (OSError, ValueError):      # the pipe closed under it (cancel)
            pass
        with self._changed:
            self._ended = True
            self._changed.notify_all()

    def idle(self) -> bool:
        """True when every kernel handed over is done (or the helper has ended); no waiting."""
        if self.process is None:
            return True
        with self._changed:
            return self._ended or len(self._results) >= self._submitted

    def wait(self, job: int | None = None, timeout: float = WAIT_SECONDS) -> bool:
        """Wait for job ``job`` (None: every job handed over); True when it compiled.

        After ``timeout`` seconds, or interrupted while waiting (Ctrl-C), the
        helper is stopped and the answer is False.
        """
        if self.process is None:
            return False
        deadline = time.monotonic() + timeout
        try:
            with self._changed:
                jobs = range(self._submitted) if job is None else (job,)
                while not self._ended and any(j not in self._results for j in jobs):
                    left = deadline - time.monotonic()
                    if left <= 0.0:
                        break
                    self._changed.wait(left)
                done = all(j in self._results for j in jobs)
                ok = all(self._results.get(j, False) for j in jobs)
        except BaseException:
            self.cancel()
            raise
        if not done and not self._ended:        # timed out
            self.cancel()
            return False
        return ok

    def close(self) -> None:
        """Let the helper end once its current kernel is compiled (no more are taken)."""
        if self.process is not None:
            try:
                self.process.stdin.close()
            except OSError:
                pass

    def end_if_idle(self, timeout: float = 5.0) -> bool:
        """Close a helper that compiled something and is idle, and wait for it to end.

        True when it ended so; False (nothing done) when it is busy, was never
        handed a kernel, or did not end within ``timeout`` seconds.
        """
        if self.process is None or not self._submitted or not self.idle():
            return False
        self.close()
        try:
            self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return False
        self._end_answers()
        return True

    def _end_answers(self) -> None:
        """After the process ended: let the answer thread finish, close its pipe."""
        self._reader.join(timeout=5.0)
        self.process.stdout.close()
        self.process = None

    def cancel(self) -> None:
        """Stop the helper now (this process then compiles by itself)."""
        if self.process is not None:
            self.process.kill()
            self.process.wait()
            self.close()
            self._end_answers()


_SHARED: list[CompileHelper] = []


def _close_shared() -> None:
    """At exit: an idle helper that compiled something ends and is waited for (its CPU
    time is then this process's children's); one still busy, or never used, is stopped."""
    for helper in _SHARED:
        if helper.process is not None and not helper.end_if_idle():
            helper.cancel()


atexit.register(_close_shared)


def shared_helper() -> CompileHelper | None:
    """This process's helper, started when there is none running (None when it cannot be)."""
    if _SHARED and not _SHARED[0].alive:
        _SHARED.clear()
    if not _SHARED and enabled():
        helper = CompileHelper.start()
        if helper is not None:
            _SHARED.append(helper)
    return _SHARED[0] if _SHARED else None


def warm_up(dispatcher) -> bool:
    """Start this process's helper now when ``dispatcher`` has nothing for these sources in
    its cache (a cold start ahead); True when one runs.

    Called by the command line before a command reads its case, so that the helper
    has imported and set up numba by the time the first kernel's types are known.
    """
    if not enabled() or has_current_entry(dispatcher):
        return False
    return shared_helper() is not None


@dataclass
class AheadCompilation:
    """A kernel being compiled by the helper (:func:`start`)."""

    helper: CompileHelper | None
    job: int | None = None

    @property
    def process(self) -> subprocess.Popen | None:
        """The helper's process, None when nothing was handed over."""
        return None if self.helper is None or self.job is None else self.helper.process

    def finish(self, timeout: float = WAIT_SECONDS) -> bool:
        """Wait for the kernel; True when it compiled (the cache then holds it).

        Interrupted while waiting (Ctrl-C), or after ``timeout`` seconds, the helper
        is stopped instead.
        """
        if self.process is None:
            return False
        try:
            return self.helper.wait(self.job, timeout)
        finally:
            self.job = None

    def cancel(self) -> None:
        """Stop the helper (this process then compiles by itself)."""
        if self.helper is not None:
            self.helper.cancel()
        self.job = None


def start(dispatcher, arg_types: tuple, helper: CompileHelper | None = None) -> AheadCompilation:
    """Start compiling ``dispatcher`` for ``arg_types`` (numba types) in the helper.

    ``helper`` defaults to this process's (:func:`shared_helper`, started if
    needed). Returns a handle whose :meth:`~AheadCompilation.finish` the caller
    awaits before its own ``dispatcher.compile(arg_types)``. Nothing is handed
    over (``process`` None) when the kernel is compiled in this process or cached
    already, or compiling ahead is off (:func:`enabled`).
    """
    arg_types = tuple(arg_types)
    if not enabled() or arg_types in dispatcher.overloads or is_cached(dispatcher, arg_types):
        return AheadCompilation(None)
    helper = shared_helper() if helper is None else helper
    if helper is None:
        return AheadCompilation(None)
    return AheadCompilation(helper, helper.submit(dispatcher, arg_types))


#: How often [s] :func:`compile_shared` looks whether the helper is idle.
POLL_SECONDS = 0.02


@dataclass(frozen=True)
class SharedCompilation:
    """What :func:`compile_shared` did: kernels compiled here, handed to the helper, and
    whether the helper compiled all it was handed (else they compile here when called)."""

    here: int
    helper: int
    helper_ok: bool


def compile_shared(jobs, helper: CompileHelper | None,
                   timeout: float = WAIT_SECONDS) -> SharedCompilation:
    """Compile every ``(dispatcher, arg_types)`` of ``jobs``, here and in ``helper`` at once.

    This process takes the jobs from the front of the list; whenever the helper
    is idle (it may still be compiling what it was given before), a watching
    thread hands it the last job left, so both cores stay busy until the list
    is done (list scheduling). Put first what this process needs first. Returns
    once the helper has finished everything it was given (or ``timeout``
    seconds have passed: it is then stopped). Jobs already compiled here are
    skipped.
    """
    queue = deque((d, tuple(t)) for d, t in jobs if tuple(t) not in d.overloads)
    payloads = {id(job): job_payload(*job) for job in queue} if helper is not None else {}
    lock = threading.Lock()
    stop = threading.Event()
    handed = [0]

    def last_movable():
        """The last job left that the helper can take, removed from the queue (or None)."""
        with lock:
            for k in range(len(queue) - 1, -1, -1):
                if payloads.get(id(queue[k])) is not None:
                    job = queue[k]
                    del queue[k]
                    return job
        return None

    def watch():
        while not stop.is_set():
            if helper.idle():
                job = last_movable()
                if job is None:
                    return
                if helper.submit_payload(payloads[id(job)]) is None:    # the helper ended
                    with lock:
                        queue.append(job)
                    return
                handed[0] += 1
            stop.wait(POLL_SECONDS)

    watcher = None
    if helper is not None and helper.alive:
        watcher = threading.Thread(target=watch, name="gearbif-compile-share", daemon=True)
        watcher.start()
    here = 0
    try:
        while True:
            with lock:
                job = queue.popleft() if queue else None
            if job is None:
                break
            job[0].compile(job[1])
            here += 1
    finally:
        stop.set()
        if watcher is not None:
            watcher.join()
    ok = helper.wait(timeout=timeout) if helper is not None and helper.process is not None else True
    return SharedCompilation(here, handed[0], bool(ok))
