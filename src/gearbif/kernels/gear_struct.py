"""The gear arrays as one numba StructRef: what the kernels receive as ``args[0]``.

A :data:`~gearbif.kernels.arrays.GearArrays` named tuple holds twenty-seven arrays.
numba passes a tuple to a compiled function as its flattened members: every
call of the vector field, its Jacobian product or the event functions inside the
integrator would copy about 170 machine words (pointer, shape and strides of
each array), and every function that takes ``args`` carries them in its
signature. A StructRef is one pointer to a reference-counted record of the same
fields, read by the same attribute names (``G.kbar``, ``G.kc.shape[1]``), so the
kernels of :mod:`gearbif.kernels.gear` compile unchanged. Measured on the paper's
translational case (``benchmarks/bench_cold_start.py``): the first compilation of
the integrator is shorter and the warm integration no slower, with bit-identical
results (the arithmetic is the same).

:func:`gear_struct` builds the record from the named tuple (a cached kernel, one
call of microseconds); the Python object keeps the tuple, so its fields read as
before (``struct.kbar`` is ``arrays.kbar``), and it pickles as the tuple does.
"""

import hashlib
from collections import OrderedDict, namedtuple

from numba import njit, typeof, types
from numba.core.typing.typeof import typeof_impl
from numba.experimental import structref

from .arrays import GearArrays


@structref.register
class GearArraysStructType(types.StructRef):
    """numba type of the record: the fields of :data:`GearArrays`, in order.

    Named by a digest of the field types: numba spells out the name of a type
    whenever it builds a tuple type around it (``typeof(args)`` at every kernel
    call), and the default name lists all its array types.
    """

    def __init__(self, fields):
        super().__init__(fields)
        digest = hashlib.sha1(repr(self._fields).encode()).hexdigest()[:16]
        self.name = f"GearArraysStruct[{digest}]"

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class GearArraysStruct(structref.StructRefProxy):
    """Python handle of the record; attribute reads go to the named tuple it was built from."""

    __slots__ = ("_arrays",)

    @property
    def arrays(self):
        """The :data:`GearArrays` the record was built from."""
        return self._arrays

    def __getattr__(self, name):
        if name == "_arrays":
            raise AttributeError(name)
        return getattr(self._arrays, name)

    def __reduce__(self):
        return gear_struct, (self._arrays,)


structref.define_boxing(GearArraysStructType, GearArraysStruct)
structref.define_constructor(GearArraysStruct, GearArraysStructType, GearArrays._fields)


@njit(cache=True)
def _new_struct(G):
    """The record with the arrays of the named tuple G (no copies)."""
    return GearArraysStruct(G.minv, G.kb, G.kb_ptr, G.kb_col, G.kb_val, G.c, G.f0, G.ft,
                            G.t_ref, G.idx, G.w, G.dref, G.b, G.kbar, G.kc, G.ks, G.ebar,
                            G.ec, G.es, G.cswitch, G.slow, G.fast, G.fpos, G.modal_shapes,
                            G.modal_stiffness, G.modal_damping, G.modal_mesh)


_STRUCTS = OrderedDict()          # id(arrays) -> (arrays, record), the most recent last
_STRUCTS_KEPT = 32


def gear_struct(arrays) -> GearArraysStruct:
    """The kernels' record of ``arrays`` (a :data:`GearArrays`), sharing its arrays.

    The records of the last few arrays are kept (building one costs a kernel call).
    """
    hit = _STRUCTS.get(id(arrays))
    if hit is not None and hit[0] is arrays:
        _STRUCTS.move_to_end(id(arrays))
        return hit[1]
    struct = _new_struct(arrays)
    struct._arrays = arrays
    _STRUCTS[id(arrays)] = (arrays, struct)
    while len(_STRUCTS) > _STRUCTS_KEPT:
        _STRUCTS.popitem(last=False)
    return struct


#: ``args`` of the gear kernels: the record, ``par = [f_m, T]`` and a scratch buffer
#: (:mod:`gearbif.kernels.gear`); a named tuple that numba types without visiting
#: its members one by one at every call (:func:`_typeof_gear_args`).
GearArgs = namedtuple("GearArgs", ["arrays", "par", "work"])


def _array_key(a):
    return a.dtype, a.ndim, a.flags.c_contiguous, a.flags.f_contiguous, a.flags.writeable, \
        a.flags.aligned


_ARGS_TYPES = {}


@typeof_impl.register(GearArgs)
def _typeof_gear_args(val, c):
    """numba type of a :data:`GearArgs` (memoised on the members' types).

    numba's dispatcher types a tuple holding a record by typing each member in
    Python, 80 us a kernel call; this costs a dictionary lookup.
    """
    arrays, par, work = val
    key = (getattr(arrays, "_numba_type_", None) if isinstance(arrays, GearArraysStruct)
           else None, _array_key(par), _array_key(work))
    typ = _ARGS_TYPES.get(key) if key[0] is not None else None
    if typ is None:
        typ = types.NamedTuple([typeof(m, c.purpose) for m in val], GearArgs)
        if key[0] is not None:
            _ARGS_TYPES[key] = typ
    return typ
