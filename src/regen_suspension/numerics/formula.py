"""Marks the pure physics formulas that the simulator kernel compiles.

A formula is an ordinary numpy function (called with floats or arrays by the parameter
classes) that numba also compiles, inlined, into the kernel when it is called from compiled
code: the equations are written once and used in both places. Inside a formula use
:func:`where` instead of ``np.where`` (numba's ``np.where`` turns scalars into 0-d arrays).
"""

import numpy as np
from numba import types
from numba.extending import overload, register_jitable

#: Decorator: a numpy formula that compiled callers inline at numba's IR level (which lets
#: LLVM optimise the whole right-hand side at once: about 2x on the kernel).
formula = register_jitable(inline="always")


def where(condition, if_true, if_false):
    """``np.where`` for arrays; a plain conditional for scalars inside compiled code."""
    return np.where(condition, if_true, if_false)


@overload(where)
def _where_compiled(condition, if_true, if_false):
    if isinstance(condition, types.Boolean):

        def scalar(condition, if_true, if_false):
            return if_true if condition else if_false

        return scalar

    def array(condition, if_true, if_false):
        return np.where(condition, if_true, if_false)

    return array


__all__ = ["formula", "where"]
