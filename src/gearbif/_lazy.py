"""Lazy package exports: ``from gearbif import simulate`` without importing numba up front.

A package lists what it exports and from which submodule; the submodule is
imported on first access (PEP 562 module ``__getattr__``). The command line
starts in a fraction of a second because importing :mod:`gearbif`,
:mod:`gearbif.model` or :mod:`gearbif.integrate` loads neither the numba kernels
nor scipy until something that needs them is used.
"""

from __future__ import annotations

import importlib
import sys
import types


class _LazyPackage(types.ModuleType):
    """A package whose exports are imported on first access.

    Importing a submodule binds it as an attribute of its package; where the
    submodule has the name of an export (``gearbif.integrate.simulate`` and the
    function ``simulate``) the export keeps the name, as an eager
    ``from .simulate import simulate`` would.
    """

    _lazy_exports: dict[str, str] = {}

    def __getattr__(self, name: str):
        exports = self.__dict__.get("_lazy_exports", {})
        if name not in exports:
            raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(exports[name], self.__name__), name)
        super().__setattr__(name, value)
        return value

    def __setattr__(self, name: str, value) -> None:
        exports = self.__dict__.get("_lazy_exports", {})
        if isinstance(value, types.ModuleType) and name in exports \
                and value.__name__ == f"{self.__name__}.{name}" and hasattr(value, name):
            value = getattr(value, name)
        super().__setattr__(name, value)

    def __dir__(self):
        return sorted(set(self.__dict__) | set(self.__dict__.get("_lazy_exports", {})))


def lazy_exports(package: str, exports: dict[str, str]) -> None:
    """Make ``package`` (its ``__name__``) export ``name -> submodule`` (relative) lazily."""
    module = sys.modules[package]
    module.__class__ = _LazyPackage
    module.__dict__["_lazy_exports"] = dict(exports)
