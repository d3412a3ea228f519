"""Cached kernel entry points whose cache follows every source they inline.

numba's on-disk cache of a function is keyed on its own bytecode and its own
file's time stamp: a wrapper such as :func:`gearbif.kernels.gear_integrate.integrate_gear`
inlines the integrator, the steppers and the gear vector field from other
modules, and would keep running their old code after an edit. :func:`cached_kernel`
compiles like ``njit(cache=True)`` but adds to the cache key a SHA-256 of the
source of every module of this package (:data:`KERNEL_SOURCE_HASH`), so an
edit of any kernel source makes every cached entry point recompile once.

The key is extended through numba's cache class (``FunctionCache._index_key``);
:func:`cache_key_is_extended` says whether that succeeded for a dispatcher, and
the tests check it, so that a numba version with a different cache layout is
noticed instead of silently running stale code.
"""

import hashlib
from pathlib import Path

from numba import njit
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


class _SourceHashedCache(FunctionCache):
    """numba's function cache with the kernel-source hash in every index key."""

    def _index_key(self, sig, codegen):
        return super()._index_key(sig, codegen) + (KERNEL_SOURCE_HASH,)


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
