"""The description of a user system: source of its functions, named parameters, events.

Pure description, validated on construction (bad input raises
:class:`gearbif.model.case.CaseError` naming the field); nothing is compiled
here (:mod:`gearbif.systems.compiled` does that). See :mod:`gearbif.systems`
for the meaning of every field.
"""

from __future__ import annotations

import ast
import inspect
import math
import textwrap
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..model.case import CaseError

__all__ = ["System", "Event", "FunctionSource", "FD_JVP_STEP"]

#: relative step epsilon of the finite-difference Jacobian product and event gradients
FD_JVP_STEP = 6e-6


@dataclass(frozen=True)
class FunctionSource:
    """The source of one user function: its text, its name and its argument names."""

    text: str
    name: str
    args: tuple[str, ...]


def function_source(value: Any, field_name: str, arities: tuple[int, ...]) -> FunctionSource:
    """Parse a function given as source text or as a Python function (whose source is read).

    The text must define exactly one top-level function taking one of ``arities``
    positional arguments (no defaults, no keywords, no decorators).
    """
    if callable(value) and not isinstance(value, str):
        try:
            text = inspect.getsource(value)
        except (OSError, TypeError) as exc:
            raise CaseError(f"{field_name}: the source of {value!r} is not available ({exc}); "
                            f"give the function's source text instead") from None
    elif isinstance(value, str):
        text = value
    else:
        raise CaseError(f"{field_name}: must be a function or its source text, "
                        f"got {type(value).__name__}")
    text = textwrap.dedent(text).strip("\n") + "\n"
    try:
        tree = ast.parse(text)
    except SyntaxError as exc:
        raise CaseError(f"{field_name}: not valid Python ({exc.msg}, line {exc.lineno})") from None
    defs = [node for node in tree.body if isinstance(node, ast.FunctionDef)]
    if len(tree.body) != 1 or len(defs) != 1:
        raise CaseError(f"{field_name}: the source must define exactly one function and nothing "
                        f"else")
    fn = defs[0]
    if fn.decorator_list:
        raise CaseError(f"{field_name}: remove the decorators of '{fn.name}' "
                        f"(gearbif compiles it)")
    a = fn.args
    if a.vararg or a.kwarg or a.kwonlyargs or a.defaults or a.posonlyargs:
        raise CaseError(f"{field_name}: '{fn.name}' must take plain positional arguments only")
    names = tuple(arg.arg for arg in a.args)
    if len(names) not in arities:
        want = " or ".join(str(k) for k in arities)
        raise CaseError(f"{field_name}: '{fn.name}' takes {len(names)} arguments, "
                        f"expected {want}")
    return FunctionSource(text, fn.name, names)


def _check_name(name: Any, field_name: str) -> str:
    if not (isinstance(name, str) and name.isidentifier()):
        raise CaseError(f"{field_name}: must be an identifier, got {name!r}")
    return name


@dataclass(frozen=True)
class Event:
    """An event surface h(t, y; p) = 0, with an optional reset map (see :mod:`gearbif.systems`).

    Parameters
    ----------
    name : str
    function : source text or function ``h(t, y, p) -> float``.
    direction : {0, 1, -1}
        Which crossings fire: any, rising, falling.
    reset : source text or function ``reset(t, y, p, out)``, optional
        State jump y+ = R(y-) (impact).
    gradient : source text or function ``grad(t, y, p, out)``, optional
        ``out[:n] = dh/dy``, ``out[n] = dh/dt`` (default: central differences).
    reset_jacobian : source text or function ``rj(t, y, p, out)``, optional
        (n, n) Jacobian of R (default: central differences).
    """

    name: str
    function: Any
    direction: int = 0
    reset: Any = None
    gradient: Any = None
    reset_jacobian: Any = None
    sources: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_name(self.name, "event.name")
        where = f"events.{self.name}"
        if self.direction not in (0, 1, -1) or isinstance(self.direction, bool):
            raise CaseError(f"{where}.direction: must be 0, 1 or -1, got {self.direction!r}")
        src = {"function": function_source(self.function, f"{where}.function", (3,))}
        if self.reset is not None:
            if self.direction == 0:
                raise CaseError(f"{where}.direction: a reset event needs direction +1 or -1 "
                                f"(the side from which the constraint is reached)")
            src["reset"] = function_source(self.reset, f"{where}.reset", (4,))
        elif self.reset_jacobian is not None:
            raise CaseError(f"{where}.reset_jacobian: given without a reset")
        if self.gradient is not None:
            src["gradient"] = function_source(self.gradient, f"{where}.gradient", (4,))
        if self.reset_jacobian is not None:
            src["reset_jacobian"] = function_source(self.reset_jacobian,
                                                    f"{where}.reset_jacobian", (4,))
        object.__setattr__(self, "sources", src)

    @property
    def has_reset(self) -> bool:
        return self.reset is not None


@dataclass(frozen=True)
class System:
    """A user-defined ODE system (see :mod:`gearbif.systems` for every field).

    Parameters
    ----------
    name : str
    rhs : source text or function ``rhs(t, y, p, out)`` / ``rhs(t, y, mode, p, out)``.
    parameters : dict ``{name: default value}`` (user units, ordered).
    state : tuple of str, optional
        Names of the state components; its length is the dimension n. Default:
        ``n`` must then be given.
    n : int, optional
        State dimension (when ``state`` is not given).
    jvp : source text or function, optional
        ``jvp(t, y, p, V, out)`` / ``jvp(t, y, mode, p, V, out)``.
    events : sequence of Event
    forcing_frequency : str, optional
        Name of the angular forcing frequency parameter: T = 2 pi / p[name].
    forcing_period : float or callable ``params dict -> T``, optional
    units : dict ``{parameter: unit}``, optional
    """

    name: str
    rhs: Any
    parameters: dict
    state: tuple = ()
    n: int = 0
    jvp: Any = None
    events: tuple = ()
    forcing_frequency: str | None = None
    forcing_period: float | Callable | None = None
    units: dict = field(default_factory=dict)
    sources: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_name(self.name, "name")
        if not isinstance(self.parameters, dict) or not self.parameters:
            raise CaseError("parameters: must be a non-empty dict {name: value}")
        params = {}
        for k, v in self.parameters.items():
            _check_name(k, "parameters")
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(v):
                raise CaseError(f"parameters.{k}: must be a finite number, got {v!r}")
            params[k] = float(v)
        object.__setattr__(self, "parameters", params)
        state = tuple(self.state)
        for s in state:
            _check_name(s, "state")
        if len(set(state)) != len(state):
            raise CaseError(f"state: names must be unique, got {state!r}")
        n = len(state) if state else self.n
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise CaseError(f"n: must be a positive integer (or give state names), got {n!r}")
        if state and self.n and self.n != len(state):
            raise CaseError(f"n: {self.n} disagrees with the {len(state)} state names")
        object.__setattr__(self, "state", state or tuple(f"y{i}" for i in range(n)))
        object.__setattr__(self, "n", int(n))
        src = {"rhs": function_source(self.rhs, "rhs", (4, 5))}
        if self.jvp is not None:
            src["jvp"] = function_source(self.jvp, "jvp", (5, 6))
        object.__setattr__(self, "sources", src)
        events = tuple(self.events)
        for e in events:
            if not isinstance(e, Event):
                raise CaseError(f"events: must be Event objects, got {type(e).__name__}")
        names = [e.name for e in events]
        if len(set(names)) != len(names):
            raise CaseError(f"events: names must be unique, got {names!r}")
        object.__setattr__(self, "events", events)
        if self.forcing_frequency is not None:
            if self.forcing_frequency not in params:
                raise CaseError(f"forcing_frequency: '{self.forcing_frequency}' is not a "
                                f"parameter (one of {', '.join(params)})")
            if self.forcing_period is not None:
                raise CaseError("forcing_period: give forcing_frequency or forcing_period, "
                                "not both")
        elif self.forcing_period is not None and not callable(self.forcing_period):
            T = self.forcing_period
            if isinstance(T, bool) or not isinstance(T, (int, float)) \
                    or not (math.isfinite(T) and T > 0):
                raise CaseError(f"forcing_period: must be a positive number or a callable, "
                                f"got {T!r}")
        units = dict(self.units or {})
        for k, u in units.items():
            if k not in params:
                raise CaseError(f"units.{k}: not a parameter (one of {', '.join(params)})")
            if not isinstance(u, str):
                raise CaseError(f"units.{k}: must be a string, got {u!r}")
        object.__setattr__(self, "units", units)

    # ------------------------------------------------------------ parameters
    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(self.parameters)

    @property
    def autonomous(self) -> bool:
        """No forcing period: the system is autonomous (limit cycles, equilibria)."""
        return self.forcing_frequency is None and self.forcing_period is None

    @property
    def mode_dependent(self) -> bool:
        """The vector field reads the discrete mode (``rhs(t, y, mode, p, out)``)."""
        return len(self.sources["rhs"].args) == 5

    def index(self, name: str) -> int:
        """Position of parameter ``name`` in ``p``."""
        try:
            return self.parameter_names.index(name)
        except ValueError:
            raise CaseError(f"parameter: '{name}' is not a parameter of {self.name} "
                            f"(one of {', '.join(self.parameters)})") from None

    def params(self, values: dict | None = None, **overrides) -> np.ndarray:
        """The float64 parameter array p (defaults with ``values``/``overrides`` applied)."""
        merged = {**(values or {}), **overrides}
        p = np.array([self.parameters[k] for k in self.parameters], dtype=np.float64)
        for k, v in merged.items():
            i = self.index(k)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(v):
                raise CaseError(f"parameters.{k}: must be a finite number, got {v!r}")
            p[i] = float(v)
        return p

    def as_dict(self, p: np.ndarray) -> dict:
        """``{name: value}`` of a parameter array."""
        return {k: float(v) for k, v in zip(self.parameter_names, np.asarray(p, dtype=float))}

    def period(self, p: np.ndarray) -> float:
        """The forcing period T(p) (CaseError for an autonomous system or a bad value)."""
        if self.forcing_frequency is not None:
            w = float(p[self.index(self.forcing_frequency)])
            T = 2.0 * math.pi / w if w != 0 else math.inf
        elif callable(self.forcing_period):
            T = float(self.forcing_period(self.as_dict(p)))
        elif self.forcing_period is not None:
            T = float(self.forcing_period)
        else:
            raise CaseError(f"forcing_period: {self.name} is autonomous (no forcing period)")
        if not (math.isfinite(T) and T > 0):
            raise CaseError(f"forcing_period: must be positive and finite, got {T} at "
                            f"{self.as_dict(p)}")
        return T
