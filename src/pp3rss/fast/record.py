"""The constants vector (:mod:`pp3rss.fast.layout`) as the kernels read it: a record of
SIZE floats kept in registers."""
from __future__ import annotations

from .jit import jit, numba
from .layout import SIZE, Constants

if numba is not None:
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    _RECORD = types.NamedUniTuple(types.float64, SIZE, Constants)

    @intrinsic
    def _load_record(typingctx, cst):
        """Load the SIZE floats of a C-contiguous vector into a :class:`Constants` record,
        element by element in straight-line code (numba's ``to_fixed_tuple`` builds it in a
        loop through memory, slower for the single-state kernels: docs/performance.md)."""
        if not (isinstance(cst, types.Array) and cst.ndim == 1 and cst.layout == "C"
                and cst.dtype == types.float64):
            return None

        def codegen(context, builder, sig, args):
            ary = context.make_array(sig.args[0])(context, builder, args[0])
            rec = context.get_constant_undef(sig.return_type)
            for i in range(SIZE):
                rec = builder.insert_value(rec, builder.load(cgutils.gep_inbounds(
                    builder, ary.data, i)), i)
            return rec
        return _RECORD(cst), codegen

    @jit(inline="always")
    def unpack(cst):
        """The constants vector (SIZE,) as a :class:`Constants` record, so that the kernels
        keep the values in registers."""
        return _load_record(cst)
else:
    def unpack(cst):
        """The constants vector (SIZE,) as a :class:`Constants` record (plain Python)."""
        return Constants(*cst)

