"""A simulator's control interval for one car compiled, for compiled callers: the
environments' fused step of a single env calls it, so that a step of one car is one call
(``docs/performance.md``). The simulator's own
:meth:`~regen_suspension.simulation.simulator.QuarterCarSimulator.step_trusted` is the same
interval in Python around the batch kernels, with the same road-limit check
(:func:`runs_off_road`).
"""

from __future__ import annotations

import numba

from ._jit import JIT, borrowed
from .integrator import advance_one_car
from .packing import view1, view3
from .state import C_INTERVAL, C_ROAD_LIMIT, C_TIME, CLOCK, HELD, N_SUBSTEPS, NO_TRACE, SETUP

#: the interval's code for a car that would run off its road (nothing advanced)
OFF_ROAD = -1
#: how far past the road's end a step may reach (the clock's rounding)
ROAD_LIMIT_TOLERANCE = 1e-12


@numba.njit(inline="always", **JIT)
def runs_off_road(clock):
    """Whether the next control interval would take a car off its road (``clock``: the
    pack's, :data:`.state.C_TIME` ..): the one check of both the compiled interval and the
    simulator's (which calls its Python function, ``runs_off_road.py_func``)."""
    t_end = clock[C_TIME] + clock[C_INTERVAL]
    return t_end > clock[C_ROAD_LIMIT] * (1 + ROAD_LIMIT_TOLERANCE)


@numba.njit(inline="always", **JIT)
def interval_one_car(f, i, road, command):
    """``step_trusted`` of a simulator of one car on its pack (float buffer ``f``, int buffer
    ``i``), ``road`` its road array: the worst status code, or :data:`OFF_ROAD`. Inlined into
    its caller with the one-car kernel (one compilation of the kernel's code, not two)."""
    f, i, road, command = borrowed(f), borrowed(i), borrowed(road), borrowed(command)
    clock = view1(f, i, CLOCK)
    if runs_off_road(clock):
        return OFF_ROAD
    t_end = clock[C_TIME] + clock[C_INTERVAL]
    code = advance_one_car((0, 1), f, i, road, command, view1(i, i, SETUP)[N_SUBSTEPS],
                           view3(f, i, NO_TRACE), False)  # fmt: skip
    view1(f, i, HELD)[0] = command[0]
    clock[C_TIME] = t_end
    return code


__all__ = ["OFF_ROAD", "interval_one_car", "runs_off_road"]
