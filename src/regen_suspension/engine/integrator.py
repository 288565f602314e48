"""The compiled integrator driver: advances a batch of cars by whole physics steps.

Each physics step is one explicit Runge-Kutta step, or, where the car's stiffest local mode
would leave the method's accurate region (an end stop engaging, a stiff damper), an adaptive
number of equal sub-steps chosen from the state at the step's start (``docs/physics.md`` §10).
The armature current with inductance is advanced by the exponential Runge-Kutta method of the
same nodes (Cox & Matthews' ETDRK4), exact for its linear decay, so it is stable
for every load up to open circuit. Energy flows are integrated with the same stages as the
state, the magnetic energy's change exactly, so the ledger closes to the integrator's accuracy.

Alongside, per physics sample: the ISO 2631-1 W_k filter, the ride statistics, the worst
penetration into a solid end stop, the battery, optional traces. A car whose stroke leaves its
mechanism or whose state turns non-finite is frozen in its last valid state (its status set).
Cars never interact, so results do not depend on chunking, threads or sub-stepping of others.

The cars go in chunks whose quantities are rows over the chunk's cars (``chunk.py``): each
physics step is a sequence of passes over a chunk that LLVM vectorizes across its cars, with
every car's arithmetic the one it has alone (``docs/physics.md`` §10, ``docs/performance.md``).
This module is the driver and a physics step's passes; how finely a step is cut is
:mod:`.step_size`'s, the stages' passes :mod:`.stages`', the per-sample filter and statistics
:mod:`.samples`' and the cars that sub-step :mod:`.substep_path`'s.
"""

from __future__ import annotations

import functools
import threading
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

from ..metrics.iso2631 import WK_PAIRS
from ..models.absorber import A_IND, RSA_KIND
from ..models.quarter_car import (
    N_VEHICLE,
    V_DELTA0,
    V_KM,
)
from ..models.road import road_sample_row
from ._jit import JIT, borrowed, compiled_variant
from .chunk import (
    I_ACTIVE,
    I_BRANCHES,
    I_CODE,
    I_CODE_START,
    I_DONE,
    I_FAST,
    I_FINE,
    I_FINITE,
    I_RUN,
    N_IROWS,
    N_ROWS,
    N_STAGES,
    R_AUX,
    R_AUXD,
    R_AW,
    R_CMD,
    R_COMP0,
    R_DY,
    R_ETD,
    R_HARV0,
    R_HIST,
    R_IOLD,
    R_K0,
    R_ONE,
    R_RATE,
    R_ROAD,
    R_STATS,
    R_TMP,
    R_TOTAL,
    R_VEH,
    R_WHEEL,
    R_WK,
    R_WSTART,
    R_Y,
    R_YST,
    R_YSTART,
    STRIDE,
    T_STATUS,
    int_rows,
    rows,
)
from .dynamics import mechanical_energy, reverses_with_kink, rhs_slots
from .layout import (
    B_CURTAILED,
    B_SOC,
    B_STORED,
    E_HARVESTED,
    FAILURE_NONFINITE,
    N_AUX,
    N_AUX_ALL,
    N_STATE,
    N_STATS,
    S_FINE_STEPS,
    VU,
    X_DECAY,
    X_FT,
    ZU,
)
from .packing import view1, view2, view3
from .samples import (
    _accumulate_rows,
    _record,
    _weight_rows,
)
from .stages import (
    MECHANICAL,
    _add_stage,
    _book_road_work,
    _combine_finish,
    _combine_rows,
    _copy_rows,
    _road_into,
    _stage_road,
    _stage_state,
    _stage_zero_road,
    _stage_zero_rows,
    _start_sums_rows,
    _wheel_add,
    _wheel_start,
    etd_coefficients,
)
from .state import (
    AP,
    BATTERY,
    BATTERY_PARAMS,
    C_SPACING,
    C_STEP,
    C_WK_D,
    CAR_TIME,
    CLOCK,
    DISTANCE0,
    IWORK,
    N_KIND,
    RK_A,
    RK_B,
    RK_C,
    SENSORS,
    SETUP,
    SPEED,
    STATS,
    STATUS,
    VEH,
    WK_B,
    WK_BLOCKS,
    WK_C,
    WK_STATE,
    WORK,
    Y,
)
from .step_size import (
    KINK_SUBSTEPS,
    _branches,
    _one_step_rows,
    _substeps,
)
from .substep_path import (
    _substep_cars,
)

#: The explicit Runge-Kutta method, its stage k depending on stage k-1 only (so the tableau
#: is its sub-diagonal): (stage coefficients a[k, k-1], weights b, nodes c). Only RK4: Euler
#: and Heun miss the imaginary axis in their stability regions (every oscillation grows).
#: cars a thread of the kernel advances together (rows of its struct of arrays): the widest
#: chunk (STRIDE) from LARGE_BATCH cars, 16 from SMALL_BATCH, 8 below, so that a small batch
#: still spreads over the cores
CHUNK = STRIDE
SMALL_CHUNK = 8
SMALL_BATCH = 64
LARGE_BATCH = 256


_JIT = JIT
_ONE_CAR = False  # advance_one_car's constant


def work_arrays(n_cars: int) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's work arrays for a batch of ``n_cars``: (float rows, integer rows) per
    chunk (:mod:`.chunk`)."""
    width = chunk_width(n_cars)
    n_chunks = max((n_cars + width - 1) // width, 1)
    return np.empty((n_chunks, N_ROWS, STRIDE)), np.zeros((n_chunks, N_IROWS, STRIDE), np.int64)


@numba.njit(inline="always", **_JIT)
def chunk_width(n_cars):
    """The cars of a chunk for a batch of ``n_cars``."""
    if n_cars < SMALL_BATCH:
        return SMALL_CHUNK
    return 16 if n_cars < LARGE_BATCH else CHUNK


@numba.njit(inline="always", **_JIT)
def _absorber_flags(kind, ap):
    """(whether the armature current is a state: the RSA with inductance, whether the
    absorber's force has a kink at zero stroke rate: :func:`dynamics.reverses_with_kink`)."""
    return kind == RSA_KIND and ap[A_IND] > 0.0, reverses_with_kink(kind)


@numba.njit(**_JIT)
def _physics_step(w, iw, count, first, step, h, veh, kind, ap, road, spacing, distance0, speed,
                  t0, rk_a, rk_b, rk_c, wk_blocks, wk_b, wk_c, wk_d, status, trace, record,
                  inductive, kinked):  # fmt: skip
    """Physics step ``step`` of a chunk's running cars (slots 0..count-1 of its work arrays):
    stage 0 and each car's step-size decision, the stages as passes over the chunk, and the
    cars that need sub-steps marked in ``iw[I_ACTIVE]``; returns how many they are. Its own
    function, not inlined into :func:`_advance_chunks`, so that it and the sub-step path
    (:func:`_substep_cars`) compile independently, each in a process of its own on a first
    run (:mod:`.precompile`)."""
    w, iw = rows(w), int_rows(iw)  # constant row strides, so that the passes vectorize
    # the caller holds the arguments' memory: their aliases need no reference counts
    veh, ap, road, distance0 = borrowed(veh), borrowed(ap), borrowed(road), borrowed(distance0)
    speed, t0, rk_a, rk_b = borrowed(speed), borrowed(t0), borrowed(rk_a), borrowed(rk_b)
    rk_c, wk_blocks, wk_b = borrowed(rk_c), borrowed(wk_blocks), borrowed(wk_b)
    wk_c, status = borrowed(wk_c), borrowed(status)
    stages = rk_b.shape[0]
    # stage 0 at the step's start: the physics sample, and the step-size decision
    _copy_rows(w, R_YSTART, R_Y, N_STATE, 0, count)
    _stage_zero_rows(w, 0, count)
    for c in range(count):
        i = first + c
        iw[I_RUN, c] = 1 if status[i] == 0 else 0  # a failed car stays frozen
        if iw[I_RUN, c] != 0:
            _stage_zero_road(w, c, i, h, t0[i] + step * h, road, spacing, distance0,
                             speed, rk_c)  # fmt: skip
    # (np.int64: a literal would compile the callee once more, for Literal[int])
    rhs_slots(w, np.int64(0), count, kind, ap)
    _copy_rows(w, R_K0, R_DY, N_STATE, 0, count)
    _start_sums_rows(w, rk_b[0], 0, count)
    _copy_rows(w, R_AUX, R_AUXD, N_AUX_ALL, 0, count)
    _one_step_rows(w, kinked, h, count)
    for c in range(count):
        i = first + c
        if iw[I_RUN, c] == 0:
            continue
        iw[I_CODE, c] = int(w[R_TMP + T_STATUS, c])
        z_road, zd_road = w[R_ROAD, c], w[R_ROAD + 1, c]
        w[R_COMP0, c] = veh[i, V_DELTA0] + z_road - w[R_Y + ZU, c]
        _wheel_start(w, c, rk_b[0], w[R_AUX + X_FT, c], w[R_Y + VU, c])
        w[R_WSTART, c], w[R_WSTART + 1, c] = w[R_WHEEL, c], w[R_WHEEL + 1, c]
        iw[I_CODE_START, c] = iw[I_CODE, c]
        iw[I_BRANCHES, c] = _branches(veh, i, kinked, w, c, z_road, zd_road)
        fine = 1
        if w[R_ONE, c] == 0.0:
            fine = _substeps(veh, i, kinked, w, c, np.int64(R_AUX), z_road, zd_road, h,
                             w[R_RATE, c])  # fmt: skip
        iw[I_FINE, c] = fine
        iw[I_FAST, c] = 1 if fine == 1 else 0
        if inductive:
            etd_coefficients(w[R_AUX + X_DECAY, c], h / fine, w[R_ETD:], c)
    _weight_rows(w, iw, wk_blocks, wk_b, wk_c, wk_d, count)
    _accumulate_rows(w, iw, h, count)
    if record:
        for c in range(count):
            if iw[I_RUN, c] != 0:
                i = first + c
                _record(trace[i, step], t0[i] + step * h, w, c, w[R_AW, c])
    # the remaining stages, pass by pass over the chunk (unless every car takes
    # sub-steps, as on a top mount: what the passes compute for those is discarded)
    fast = 0
    for c in range(count):
        fast += iw[I_FAST, c]
    for st in range(1, stages if fast > 0 else 1):
        for c in range(np.uint64(count)):
            _stage_state(w, c, st, h, rk_a)
        for c in range(count):
            if iw[I_FAST, c] != 0:
                i = first + c
                _stage_road(w, c, i, st, h, t0[i] + step * h, road, spacing, distance0,
                            speed, rk_c)  # fmt: skip
        rhs_slots(w, np.int64(0), count, kind, ap)
        for c in range(np.uint64(count)):
            _add_stage(w, c, st, rk_b[st])
        # (for every car: a car that takes sub-steps starts them from stage 0's)
        for c in range(np.uint64(count)):
            iw[I_CODE, c] = max(iw[I_CODE, c], int(w[R_TMP + T_STATUS, c]))
            _wheel_add(w, c, rk_b[st], w[R_AUXD + X_FT, c], w[R_YST + VU, c])
    if fast > 0:
        _combine_rows(w, iw, I_FAST, h, -1, 0, count)
    n_fine = 0
    for c in range(count):
        i = first + c
        iw[I_ACTIVE, c] = 0
        if iw[I_RUN, c] == 0:
            continue
        iw[I_FAST, c] = 0
        iw[I_FINITE, c] = 1
        if iw[I_FINE, c] == 1:
            finite = _combine_finish(w, c, w[R_IOLD, c], w[R_TOTAL, c], ap)
            iw[I_FINITE, c] = 1 if finite else 0
            z_road, zd_road = w[R_ROAD, c], w[R_ROAD + 1, c]
            compression_end = veh[i, V_DELTA0] + z_road - w[R_Y + ZU, c]
            _book_road_work(w, c, R_YSTART, veh, i, h, w[R_COMP0, c], compression_end)
            if finite and iw[I_BRANCHES, c] != _branches(veh, i, kinked, w, c, z_road,
                                                         zd_road):  # fmt: skip
                # a kink crossed unforeseen: redo the step in fine sub-steps
                for j in range(N_STATE):
                    w[R_Y + j, c] = w[R_YSTART + j, c]
                iw[I_FINE, c] = KINK_SUBSTEPS
                w[R_STATS + S_FINE_STEPS, c] += 1
                if inductive:
                    etd_coefficients(w[R_AUX + X_DECAY, c], h / KINK_SUBSTEPS,
                                     w[R_ETD:], c)  # fmt: skip
        if iw[I_FINE, c] != 1:
            iw[I_ACTIVE, c] = 1
            n_fine += 1
    return n_fine


@numba.njit(inline="always", **_JIT)
def _unpacked(f, ints):
    """The kernel's arrays and constants, views of a simulator's pack (float buffer ``f``, int
    buffer ``ints``; :data:`.state.SIMULATOR`), in the order the driver's halves take them."""
    clock, setup = view1(f, ints, CLOCK), view1(ints, ints, SETUP)
    return (view2(f, ints, Y), view2(f, ints, VEH), setup[N_KIND], view1(f, ints, AP),
            clock[C_SPACING], view1(f, ints, DISTANCE0), view1(f, ints, SPEED),
            view1(f, ints, CAR_TIME), clock[C_STEP], view1(f, ints, RK_A), view1(f, ints, RK_B),
            view1(f, ints, RK_C), view3(f, ints, WK_BLOCKS), view1(f, ints, WK_B),
            view1(f, ints, WK_C), clock[C_WK_D], view2(f, ints, WK_STATE),
            view2(f, ints, STATS), view2(f, ints, BATTERY), view1(f, ints, BATTERY_PARAMS),
            view1(ints, ints, STATUS), view2(f, ints, SENSORS), view3(f, ints, WORK),
            view3(ints, ints, IWORK))  # fmt: skip


def _advance_chunks(chunks, f, ints, road, command, n_sub, trace, record):
    """Advance the running cars of the chunks ``first``, ``first + stride``, ... (``chunks``:
    first, stride) of a simulator's pack (float buffer ``f``, int buffer ``ints``:
    :data:`.state.SIMULATOR`; ``road`` its road array) by ``n_sub`` physics steps holding
    ``command``, recording every physics sample into ``trace`` if ``record``; returns their
    worst status code. A chunk's
    quantities are rows over its cars (:mod:`.chunk`), and each stage is evaluated pass by
    pass over all its cars (those that take sub-steps or failed too: what they compute there
    is discarded), so that the processor overlaps their arithmetic and vectorizes it; the cars
    that need sub-steps then take them in lock-step (:func:`_substep_cars`). Every car's
    arithmetic is the same, in the same order, whatever its chunk, its neighbours or the
    thread (:func:`advance_parallel` runs the strides on threads: interleaved, as a batch
    sorted by road class puts its rough roads, which take the most sub-steps, at one end).
    ``work`` and ``iwork`` (:func:`work_arrays`) are the chunks' work arrays, allocated once
    per batch: allocating them per call cost page faults and, for one car, a tenth of the
    call."""
    # the caller holds the arguments' memory for the call: their aliases (and the views of
    # the pack) need no reference counts (_jit.borrowed); not the trace's, which a compiled
    # caller may pass as a temporary
    f, ints, road, command = borrowed(f), borrowed(ints), borrowed(road), borrowed(command)
    (y, veh, kind, ap, spacing, distance0, speed, t0, h, rk_a, rk_b, rk_c, wk_blocks, wk_b,
     wk_c, wk_d, wk_state, stats, battery, battery_params, status, sensors, work,
     iwork) = _unpacked(f, ints)  # fmt: skip
    n_cars = y.shape[0]
    width = 1 if _ONE_CAR else chunk_width(n_cars)
    n_chunks = (n_cars + width - 1) // width
    inductive, kinked = _absorber_flags(kind, ap)
    first_chunk, stride = chunks
    worst = 0
    for chunk in range(first_chunk, n_chunks, stride):
        first = chunk * width
        count = 1 if _ONE_CAR else min(first + width, n_cars) - first
        w = rows(work[chunk])
        iw = int_rows(iwork[chunk])
        for c in range(count):
            for j in range(N_IROWS):
                iw[j, c] = 0
            i = first + c
            for j in range(N_STATE):
                w[R_Y + j, c] = y[i, j]
                w[R_YST + j, c] = y[i, j]  # a failed car's passes run on its frozen state
            for j in range(N_VEHICLE):
                w[R_VEH + j, c] = veh[i, j]
            for j in range(N_STATS):
                w[R_STATS + j, c] = stats[i, j]
            for j in range(2 * WK_PAIRS):
                w[R_WK + j, c] = wk_state[i, j]
            for j in range(N_STATE):  # read by the passes before a failed car's stage 0
                w[R_K0 + j, c] = 0.0
                w[R_DY + j, c] = 0.0
            w[R_CMD, c] = command[i]
            w[R_RATE, c] = speed[i] / spacing
            w[R_HARV0, c] = y[i, E_HARVESTED]
            w[R_ETD, c] = 0.0
            for st in range(N_STAGES):
                w[R_HIST + st, c] = 0.0
        for step in range(n_sub):
            n_fine = _physics_step(w, iw, count, first, step, h, veh, kind, ap, road, spacing,
                                   distance0, speed, t0, rk_a, rk_b, rk_c, wk_blocks, wk_b,
                                   wk_c, wk_d, status, trace, record, inductive,
                                   kinked)  # fmt: skip
            if n_fine > 0:
                _substep_cars(w, iw, count, first, step, h, veh, kind, ap, road, spacing,
                              distance0, speed, t0, rk_a, rk_b, rk_c, inductive,
                              kinked)  # fmt: skip
            for c in range(count):
                i = first + c
                if iw[I_RUN, c] == 0:
                    continue
                if iw[I_FINITE, c] == 0:
                    iw[I_CODE, c] = FAILURE_NONFINITE
                if iw[I_CODE, c] != 0:  # keep the last valid state; stop this car here
                    status[i] = iw[I_CODE, c]
                    for j in range(N_STATE):
                        w[R_Y + j, c] = w[R_YSTART + j, c]
                else:
                    iw[I_DONE, c] += 1
        # the sensors at the interval's end, the battery, the state and the cars' clocks
        for c in range(count):
            i = first + c
            t_end = t0[i] + iw[I_DONE, c] * h
            _road_into(w, c, road, i, spacing, distance0[i] + speed[i] * t_end, speed[i])
            for j in MECHANICAL:
                w[R_YST + j, c] = w[R_Y + j, c]
        rhs_slots(w, np.int64(0), count, kind, ap)
        for c in range(count):
            i = first + c
            for j in range(N_AUX):
                sensors[i, j] = w[R_AUXD + j, c]
            sensors[i, N_AUX] = w[R_ROAD, c]
            # battery (B_SOC, B_STORED, B_CURTAILED); parameters (efficiency, capacity J)
            delivered = battery_params[0] * (w[R_Y + E_HARVESTED, c] - w[R_HARV0, c])
            stored = min(delivered, (1.0 - battery[i, B_SOC]) * battery_params[1])
            stored = max(stored, -battery[i, B_SOC] * battery_params[1])  # empty: no more
            battery[i, B_SOC] += stored / battery_params[1]
            battery[i, B_STORED] += stored
            battery[i, B_CURTAILED] += delivered - stored
            for j in range(N_STATE):
                y[i, j] = w[R_Y + j, c]
            for j in range(N_STATS):
                stats[i, j] = w[R_STATS + j, c]
            for j in range(2 * WK_PAIRS):
                wk_state[i, j] = w[R_WK + j, c]
            t0[i] = t0[i] + iw[I_DONE, c] * h  # a failed car's clock stops at its last state
        for c in range(count):
            worst = max(worst, status[first + c])
    return worst


def _precompile(chunks, f, ints, road, command, n_sub, trace, record):
    """With :func:`_advance_chunks`' arguments, compile one of the two halves it calls (the
    constant ``_PART``: 0 :func:`_physics_step`, 1 :func:`_substep_cars`) for the argument
    types it calls them with, and run nothing (``n_sub`` is never negative). The halves do
    not call each other, so on a first run each compiles in a process of its own
    (:mod:`.precompile`), and the driver, compiled after them, finds both done."""
    if n_sub >= 0:
        return 0
    (_, veh, kind, ap, spacing, distance0, speed, t0, h, rk_a, rk_b, rk_c, wk_blocks, wk_b,
     wk_c, wk_d, _, _, _, _, status, _, work, iwork) = _unpacked(f, ints)  # fmt: skip
    w, iw = rows(work[0]), int_rows(iwork[0])
    first, count = chunks
    inductive, kinked = _absorber_flags(kind, ap)
    if _PART == 0:
        return _physics_step(w, iw, count, first, first, h, veh, kind, ap, road, spacing,
                             distance0, speed, t0, rk_a, rk_b, rk_c, wk_blocks, wk_b, wk_c,
                             wk_d, status, trace, record, inductive, kinked)  # fmt: skip
    _substep_cars(w, iw, count, first, first, h, veh, kind, ap, road, spacing, distance0, speed,
                  t0, rk_a, rk_b, rk_c, inductive, kinked)  # fmt: skip
    return 0


_PART = 0  # _precompile's constant


#: the chunks ``first, first + stride, ...`` of a batch without the GIL: the serial kernel is
#: ``advance_chunks((0, 1), ...)``, the parallel one its strides on threads
#: (:func:`advance_parallel`). Threads of Python rather than numba's parallel loop: compiling
#: its parfor over this body took 70 s of a cold start (docs/performance.md), and its equal
#: halves of a batch sorted by road class left a core idle where the roads were smooth
advance_chunks = numba.njit(nogil=True, **_JIT)(_advance_chunks)
advance_serial = functools.partial(advance_chunks, (0, 1))
#: one car, the chunk's width a constant 1 so that the passes compile to straight-line code
#: (one car's ten physics steps 4.9 -> 3.6 us): inlined into its callers (the fused env step,
#: ``chunks = (0, 1)``), which hold its arguments' memory
advance_one_car = compiled_variant(
    _advance_chunks, "_advance_one_car", inline="always", _ONE_CAR=True,
    _physics_step=compiled_variant(getattr(_physics_step, "py_func", _physics_step),
                                   "_physics_step_one_car",
                                   inline="always"),
)  # fmt: skip
precompile_physics_step = compiled_variant(_precompile, "_precompile_physics_step", _PART=0)
precompile_substep_path = compiled_variant(_precompile, "_precompile_substep_path", _PART=1)
_threads = threading.local()  # each calling thread's pool (numba's thread count is per thread)


def advance_parallel(*args):
    """:func:`advance_chunks`'s arguments after ``chunks``: the batch on as many threads
    as numba's ``get_num_threads()`` (``NUMBA_NUM_THREADS``, ``numba.set_num_threads``), the
    calling thread one of them; the worst status code."""
    threads = numba.get_num_threads()
    if threads == 1:
        return advance_chunks((0, 1), *args)
    pool = getattr(_threads, "pool", None)
    if getattr(_threads, "threads", None) != threads:
        if pool is not None:
            pool.shutdown()
        pool = _threads.pool = ThreadPoolExecutor(threads - 1, "regen-suspension-kernel")
        _threads.threads = threads
    others = [pool.submit(advance_chunks, (t, threads), *args) for t in range(1, threads)]
    worst = advance_chunks((0, threads), *args)
    return max([worst, *(future.result() for future in others)])


#: From this much work a call on, counted in cars (a car on a top mount, two sub-steps every
#: physics step, counts twice), the batch is advanced on all cores: below it, handing a stride
#: to a thread costs more than it saves (2 cores, 10 physics steps a call, both ways in one
#: run: the legacy RSA at 16 cars 0.77x serial's, at 32 1.16x; v1 on its mount at 16 1.22x).
PARALLEL_MIN_CARS = 32


def advance_for(veh: np.ndarray):
    """The driver for a batch of cars with these kernel parameters (rows ``V_*``):
    :func:`advance_parallel` from PARALLEL_MIN_CARS' work a call on, else
    :func:`advance_serial`."""
    work = veh.shape[0] * (2 if np.any(veh[:, V_KM] > 0.0) else 1)
    return advance_parallel if work >= PARALLEL_MIN_CARS else advance_serial


@numba.njit(**_JIT)
def energies(y, veh, kind, ap, road, spacing, distance):
    """Stored mechanical (and magnetic) energy of every car (J)."""
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        z_r, _ = road_sample_row(road, i, spacing, distance[i])
        out[i] = mechanical_energy(y[i], veh[i], kind, ap, z_r)
    return out


__all__ = [
    "CHUNK",
    "PARALLEL_MIN_CARS",
    "advance_chunks",
    "advance_for",
    "advance_one_car",
    "advance_parallel",
    "advance_serial",
    "energies",
    "work_arrays",
]
