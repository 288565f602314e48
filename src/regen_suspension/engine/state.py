"""The batch's arrays, declared once: the pack (:mod:`.packing`) a simulator keeps its cars in.

:data:`SIMULATOR` lists every array the kernel reads or writes, in one place: it orders the
pack's buffers, numbers the slots that compiled code reads the arrays from (the constants
below), builds the pack from a simulator's arrays by name and names the simulator's
attributes that are views of it. The kernel takes the pack itself (its two buffers, the road,
the command), so adding an array is one :class:`~.packing.Slot` here, the array where the
simulator builds it, and the code that reads it.
"""

from __future__ import annotations

import numpy as np

from ..common.columns import COLUMNS
from .packing import PackLayout, Slot

F, I = np.float64, np.int64  # noqa: E741 (the int dtype)

SIMULATOR = PackLayout([
    Slot("y", F, "y", "(cars, N_STATE) the state: layout's ZS .. E_* .. VN"),
    Slot("veh", F, "veh", "(cars, N_VEHICLE) the cars' kernel parameters (V_*)"),
    Slot("absorber_params", F, "absorber_params", "the absorber's kernel parameters"),
    Slot("distance0", F, "distance0", "(cars,) each car's start on its road (m)"),
    Slot("speed", F, "speed", "(cars,) speeds (m/s)"),
    Slot("car_time", F, "car_time", "(cars,) time since each car's (re)start (s)"),
    Slot("rk_a", F, None, "the Runge-Kutta stage coefficients a[k, k-1]"),
    Slot("rk_b", F, None, "its weights"),
    Slot("rk_c", F, None, "its nodes"),
    Slot("wk_blocks", F, None, "(pairs, 2, 2) the W_k filter's state matrix blocks"),
    Slot("wk_b", F, None, "its input vector"),
    Slot("wk_c", F, None, "its output vector"),
    Slot("wk_state", F, "wk_state", "(cars, order) the W_k filter's state"),
    Slot("stats", F, "stats", "(cars, N_STATS) the running statistics (S_*)"),
    Slot("battery_state", F, "battery_state", "(cars, 3) B_SOC, B_STORED (J), B_CURTAILED (J)"),
    Slot("battery_params", F, "_battery_params", "converter efficiency, capacity (J)"),
    Slot("sensors", F, "sensors", "(cars, N_SENSOR) the sensors at the interval's end"),
    Slot("work", F, None, "(chunks, N_ROWS, STRIDE) the chunks' work rows (chunk.R_*)"),
    Slot("held_command", F, "_held_command", "(cars,) the command of the last interval"),
    Slot("static_load", F, "_static_load", "(cars,) static tyre loads (N)"),
    Slot("clock", F, "_clock", "(N_CLOCK,) the batch's clock and step constants (C_*)"),
    Slot("no_trace", F, "_no_trace", "(1, 1, N_TRACE) the trace of a step that records none"),
    Slot("status", I, "status", "(cars,) status codes (layout's FAILURE_*)"),
    Slot("iwork", I, None, "(chunks, N_IROWS, STRIDE) the chunks' integer rows (chunk.I_*)"),
    Slot("setup", I, None, "(N_SETUP,) the integer set-up (N_*)"),
])  # fmt: skip

# the slot numbers, constants of the compiled readers
Y, VEH, AP = SIMULATOR.slot("y"), SIMULATOR.slot("veh"), SIMULATOR.slot("absorber_params")
DISTANCE0, SPEED = SIMULATOR.slot("distance0"), SIMULATOR.slot("speed")
CAR_TIME = SIMULATOR.slot("car_time")
RK_A, RK_B, RK_C = SIMULATOR.slot("rk_a"), SIMULATOR.slot("rk_b"), SIMULATOR.slot("rk_c")
WK_BLOCKS, WK_B, WK_C = SIMULATOR.slot("wk_blocks"), SIMULATOR.slot("wk_b"), SIMULATOR.slot("wk_c")
WK_STATE, STATS = SIMULATOR.slot("wk_state"), SIMULATOR.slot("stats")
BATTERY, BATTERY_PARAMS = SIMULATOR.slot("battery_state"), SIMULATOR.slot("battery_params")
SENSORS, WORK = SIMULATOR.slot("sensors"), SIMULATOR.slot("work")
HELD, STATIC_LOAD = SIMULATOR.slot("held_command"), SIMULATOR.slot("static_load")
CLOCK, NO_TRACE = SIMULATOR.slot("clock"), SIMULATOR.slot("no_trace")
STATUS, IWORK, SETUP = SIMULATOR.slot("status"), SIMULATOR.slot("iwork"), SIMULATOR.slot("setup")

# the clock's columns: road spacing (m), physics step (s), the batch's time (s), the control
# interval (s), the first time a car would run off its road (s), the W_k filter's feed-through
C_SPACING, C_STEP, C_TIME, C_INTERVAL, C_ROAD_LIMIT, C_WK_D, N_CLOCK, *_ = COLUMNS
# the integer set-up: the absorber's kind, physics steps per control interval
N_KIND, N_SUBSTEPS, N_SETUP, *_ = COLUMNS

__all__ = ["N_CLOCK", "N_SETUP", "SIMULATOR"]
