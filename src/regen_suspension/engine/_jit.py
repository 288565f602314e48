"""Helpers of the compiled kernels: variants of one Python function, alias arrays."""

from __future__ import annotations

import types as python_types

import numba
from numba.core import types
from numba.extending import intrinsic

#: how every kernel is compiled: cached on disk (:mod:`regen_suspension.common.numba_cache`), and
#: numpy's semantics for a division by zero (inf or nan, not an exception)
JIT = {"cache": True, "error_model": "numpy"}


def compiled_variant(function, name: str, parallel=False, inline="never", **constants):
    """``function`` compiled under another ``name`` with some of its globals replaced by
    ``constants`` (``inline="always"``: inlined into its compiled callers). numba's on-disk
    cache is keyed by the function's name, so each variant needs its own; numba freezes
    globals at compile time, so what a constant decides (a branch, a callee) is compiled
    away."""
    copy = python_types.FunctionType(function.__code__, {**function.__globals__, **constants}, name)
    copy.__qualname__ = name
    return numba.njit(parallel=parallel, inline=inline, **JIT)(copy)


@intrinsic
def borrowed(typingctx, array):
    """``array`` itself (same data, shape, strides and type) without its reference count.

    numba counts references to an array's memory at every alias, and an array passed to an
    inlined function is an alias: the kernel for one car spent half its time in these atomic
    updates (each a full barrier, so they also serialize the arithmetic around them; measured
    with ``perf``). An alias taken here has no memory-info, so its counts cost a test and no
    atomic, and it keeps nothing alive: take it only of an array whose memory something else
    holds for the whole call (a kernel's arguments, which the Python caller holds, and views
    of them), never of one compiled code allocated (a temporary is freed after its last
    counted use, which may be this call), and never return it."""
    if not isinstance(array, types.Array):
        return None

    def codegen(context, builder, signature, args):
        source = context.make_array(array)(context, builder, value=args[0])
        alias = context.make_array(array)(context, builder)
        context.populate_array(alias, data=source.data, shape=source.shape,
                               strides=source.strides, itemsize=source.itemsize,
                               meminfo=None)  # fmt: skip
        return alias._getvalue()

    return array(array), codegen
