"""Cached kernels whose cache follows every source they compile in.

numba's on-disk cache of a function is keyed on its own bytecode and its own
file's time stamp: the integrator :func:`gearbif.kernels.rk.integrate` compiles
in the event location and stage arithmetic of other modules, and would keep
running their old code after an edit. :func:`cached_kernel`
compiles like ``njit(cache=True)`` but adds to the cache key a SHA-256 of the
source of every module of this package (:data:`KERNEL_SOURCE_HASH`), so an
edit of any kernel source makes every cached entry point recompile once.

The key is extended through numba's cache class (``FunctionCache._index_key``);
:func:`cache_key_is_extended` says whether that succeeded for a dispatcher, and
the tests check it, so that a numba version with a different cache layout is
noticed instead of silently running stale code.

A cached kernel may take callables. Compiled for *function-pointer* types
(numba first-class functions, :class:`gearbif.kernels.gear_integrate.FunctionPointer`),
such a specialisation
is cached like any other: the callables' code is not part of it, only their
signatures. Compiled for *dispatcher* types (a jitted function passed as such,
inlined into the kernel), it is not cached: numba would key the cache on
dispatcher objects that a new process does not share (every lookup misses) and
pickle them into the index, which fails once one no longer exists.
"""

import hashlib
from pathlib import Path

from numba import njit, types
from numba.core import sigutils
from numba.core.caching import FunctionCache

_HERE = Path(__file__).resolve().parent


def _kernel_source_hash() -> str:
    h = hashlib.sha256()
    for path in sorted(_HERE.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


#: SHA-256 over the sources of all modules of :mod:`gearbif.kernels`.
KERNEL_SOURCE_HASH = _kernel_source_hash()


def _has_dispatcher(typ) -> bool:
    """True when a numba type is, or (in a tuple) holds, a dispatcher type."""
    if isinstance(typ, types.Dispatcher):
        return True
    return isinstance(typ, types.BaseTuple) and any(_has_dispatcher(t) for t in typ.types)


def takes_dispatchers(sig) -> bool:
    """True when a signature (argument types, or a Signature) has a dispatcher argument."""
    args, _ = sigutils.normalize_signature(sig)
    return any(_has_dispatcher(t) for t in args)


class _SourceHashedCache(FunctionCache):
    """numba's function cache with the kernel-source hash in every index key.

    Signatures with dispatcher types are neither looked up nor saved (module docstring).
    """

    def _index_key(self, sig, codegen):
        return super()._index_key(sig, codegen) + (KERNEL_SOURCE_HASH,)

    def load_overload(self, sig, target_context):
        if takes_dispatchers(sig):
            return None
        return super().load_overload(sig, target_context)

    def save_overload(self, sig, data):
        if not takes_dispatchers(sig):
            super().save_overload(sig, data)


def cached_kernel(fn=None, **options):
    """``njit(cache=True, **options)`` with the cache keyed on the kernel sources as well.

    Use as ``@cached_kernel`` or ``@cached_kernel(fastmath=...)``.
    """
    if fn is None:
        return lambda f: cached_kernel(f, **options)
    dispatcher = njit(cache=True, **options)(fn)
    dispatcher._cache = _SourceHashedCache(dispatcher.py_func)
    return dispatcher


def cache_key_is_extended(dispatcher) -> bool:
    """True when ``dispatcher``'s on-disk cache includes :data:`KERNEL_SOURCE_HASH`."""
    return isinstance(getattr(dispatcher, "_cache", None), _SourceHashedCache)


def disk_cache(dispatcher) -> FunctionCache | None:
    """``dispatcher``'s on-disk cache, None when it has none."""
    cache = getattr(dispatcher, "_cache", None)
    return cache if isinstance(cache, FunctionCache) else None


def _cache_index(dispatcher) -> dict:
    """The keys of ``dispatcher``'s on-disk cache index (empty without one, or on any error)."""
    cache = disk_cache(dispatcher)
    if cache is None:
        return {}
    try:
        return cache._cache_file._load_index()
    except Exception:      # a numba without this layout: as if nothing were cached
        return {}


def has_current_entry(dispatcher) -> bool:
    """True when ``dispatcher``'s on-disk cache holds any specialisation of the present sources.

    Reads the cache index only; False for a dispatcher without an on-disk cache or
    on any error. Tells a cold start (nothing compiled for these sources) before
    the argument types of the first call are known.
    """
    return any(isinstance(key, tuple) and key and key[-1] == KERNEL_SOURCE_HASH
               for key in _cache_index(dispatcher))


def is_cached(dispatcher, arg_types) -> bool:
    """True when ``dispatcher``'s on-disk cache holds a specialisation for ``arg_types``.

    Reads the cache index only (what ``dispatcher.compile`` would look up
    first); False for a dispatcher without an on-disk cache or on any error.
    """
    cache = disk_cache(dispatcher)
    if cache is None:
        return False
    try:
        key = cache._index_key(tuple(arg_types), dispatcher.targetctx.codegen())
    except Exception:      # a numba without this layout: compile as usual
        return False
    return key in _cache_index(dispatcher)
