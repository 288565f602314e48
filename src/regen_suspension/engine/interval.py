"""The simulator's pack (:mod:`.packing`) and its control interval for one car compiled, for
compiled callers: the environments' fused step of a single env calls it, so that a step of
one car is one call (``docs/performance.md``). The simulator's own
:meth:`~.simulator.QuarterCarSimulator.step_trusted` is the same interval in Python around
the batch kernels.

Slots of the simulator's pack (:data:`FLOATS`, then :data:`INTS`), in the order the kernel
takes them: the kernel's arrays, the command held, the static tyre loads, the clock
(``C_*``: road spacing, physics step, batch time, control interval, the first time a car
would run off its road, the W_k filter's feed-through), the trace of a step that records
none; the integer setup (``N_*``: the absorber kind, physics steps per interval).
"""

from __future__ import annotations

import numba

from ._jit import JIT, borrowed
from .integrator import advance_one_car
from .packing import view1, view2, view3

FLOATS = (
    "y", "veh", "absorber_params", "distance0", "speed", "car_time", "rk_a", "rk_b", "rk_c",
    "wk_blocks", "wk_b", "wk_c", "wk_state", "stats", "battery_state", "battery_params",
    "sensors", "work", "held_command", "static_load", "clock", "no_trace",
)  # fmt: skip
INTS = ("status", "iwork", "setup")
(Y, VEH, AP, DISTANCE0, SPEED, CAR_TIME, RK_A, RK_B, RK_C, WK_BLOCKS, WK_B, WK_C, WK_STATE,
 STATS, BATTERY, BATTERY_PARAMS, SENSORS, WORK, HELD, STATIC_LOAD, CLOCK, NO_TRACE, STATUS,
 IWORK, SETUP) = range(len(FLOATS) + len(INTS))  # fmt: skip
C_SPACING, C_STEP, C_TIME, C_INTERVAL, C_ROAD_LIMIT, C_WK_D = range(6)
N_CLOCK = 6
N_KIND, N_SUBSTEPS = range(2)
N_SETUP = 2
#: the interval's code for a car that would run off its road (nothing advanced)
OFF_ROAD = -1
#: how far past the road's end a step may reach (the clock's rounding)
ROAD_LIMIT_TOLERANCE = 1e-12


@numba.njit(inline="always", **JIT)
def interval_one_car(f, i, road, command):
    """``step_trusted`` of a simulator of one car on its pack (float buffer ``f``, int buffer
    ``i``), ``road`` its road array: the worst status code, or :data:`OFF_ROAD`. Inlined into
    its caller with the one-car kernel (one compilation of the kernel's code, not two)."""
    f, i, road, command = borrowed(f), borrowed(i), borrowed(road), borrowed(command)
    clock = view1(f, i, CLOCK)
    setup = view1(i, i, SETUP)
    t_end = clock[C_TIME] + clock[C_INTERVAL]
    if t_end > clock[C_ROAD_LIMIT] * (1 + ROAD_LIMIT_TOLERANCE):
        return OFF_ROAD
    code = advance_one_car(
        (0, 1), view2(f, i, Y), view2(f, i, VEH), setup[N_KIND], view1(f, i, AP), road,
        clock[C_SPACING], view1(f, i, DISTANCE0), view1(f, i, SPEED), view1(f, i, CAR_TIME),
        clock[C_STEP], view1(f, i, RK_A), view1(f, i, RK_B), view1(f, i, RK_C),
        view3(f, i, WK_BLOCKS), view1(f, i, WK_B), view1(f, i, WK_C), clock[C_WK_D],
        view2(f, i, WK_STATE), view2(f, i, STATS), view2(f, i, BATTERY),
        view1(f, i, BATTERY_PARAMS), view1(i, i, STATUS), view2(f, i, SENSORS),
        view3(f, i, WORK), view3(i, i, IWORK), command, setup[N_SUBSTEPS],
        view3(f, i, NO_TRACE), False,
    )  # fmt: skip
    view1(f, i, HELD)[0] = command[0]
    clock[C_TIME] = t_end
    return code


__all__ = ["FLOATS", "INTS", "OFF_ROAD", "interval_one_car"]
