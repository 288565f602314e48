"""The sub-step path of a physics step: the cars of a chunk whose step must be cut (a stiff
mode, a kink ahead, many road samples: :mod:`.step_size`) take their sub-steps in lock-step,
every stage a pass over the slots from the first to the last car still stepping, each car with
its own sub-step size; a kink crossed unforeseen redoes the sub-step finer. Its own module and
its own compiled function, apart from the physics step's passes (:mod:`.integrator`), so that
the two compile independently, each in a process of its own on a first run
(:mod:`regen_suspension.simulation.precompile`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..models.quarter_car import (
    V_BUMP,
    V_DELTA0,
    V_REBOUND,
    V_SOLID,
)
from ._jit import JIT
from .chunk import (
    I_ACTIVE,
    I_BRANCHES,
    I_CODE,
    I_CODE_START,
    I_CODE_SUB,
    I_FINE,
    I_FINITE,
    I_FIRST_SUB,
    I_LAST,
    I_LEFT,
    I_NEXT,
    I_REDO,
    R_AUX,
    R_AUXD,
    R_COMP0,
    R_DECAYSUB,
    R_DY,
    R_ELAPSED,
    R_ETD,
    R_HSUB,
    R_IOLD,
    R_K0,
    R_RATE,
    R_ROAD,
    R_STATS,
    R_TMP,
    R_TOTAL,
    R_TSUB,
    R_WHEEL,
    R_WSTART,
    R_WSUB,
    R_Y,
    R_YST,
    R_YSUB,
    T_STATUS,
    int_rows,
    rows,
)
from .dynamics import rhs_slots
from .layout import (
    N_STATE,
    S_FINE_STEPS,
    S_SOLID_MAX,
    VU,
    X_DECAY,
    X_FT,
    X_S,
    ZU,
)
from .stages import (
    _add_stage,
    _book_road_work,
    _combine_finish,
    _combine_rows,
    _copy_rows,
    _solid_depth,
    _stage_road,
    _stage_state,
    _stage_zero_road,
    _stage_zero_rows,
    _start_sums_rows,
    _wheel_add,
    _wheel_start,
    etd_coefficients,
)
from .step_size import (
    KINK_SUBSTEPS,
    MAX_SUBSTEPS,
    _branches,
    _substeps,
)

#: The explicit Runge-Kutta method, its stage k depending on stage k-1 only (so the tableau
#: is its sub-diagonal): (stage coefficients a[k, k-1], weights b, nodes c). Only RK4: Euler
#: and Heun miss the imaginary axis in their stability regions (every oscillation grows).
#: cars a thread of the kernel advances together (rows of its struct of arrays): the widest
#: chunk (STRIDE) from LARGE_BATCH cars, 16 from SMALL_BATCH, 8 below, so that a small batch
#: still spreads over the cores

_JIT = JIT


#: the cars that take sub-steps go in lock-step over the slots from the first to the last still
#: stepping while they are at least 1/LOCKSTEP_FILL of those slots (a pass over the slots then
#: costs less than their one-car calls), else each alone
LOCKSTEP_FILL = 4


@numba.njit(**_JIT)
def _substep_cars(w, iw, count, first, step, h, veh, kind, ap, road, spacing, distance0, speed,
                  t0, rk_a, rk_b, rk_c, inductive, kinked):  # fmt: skip
    """The physics step of the chunk's cars set in ``iw[I_ACTIVE]``, each in ``iw[I_FINE, c]``
    sub-steps from its stage 0, each sub-step sized from its own start; a kink crossed
    unforeseen redoes the sub-step finer. Row I_FINITE says whether a car's state stayed
    finite. The cars take their sub-steps in lock-step (:func:`_substep_slots`) over the slots
    from the first to the last car still stepping while they are at least 1/LOCKSTEP_FILL of
    them, else each alone; a car's bits are the same either way. The chunk's passes ran over
    these cars too: their wheel quadratures and status codes start again from stage 0's."""
    for c in range(count):
        if iw[I_ACTIVE, c] != 0:
            w[R_WHEEL, c], w[R_WHEEL + 1, c] = w[R_WSTART, c], w[R_WSTART + 1, c]
            iw[I_CODE, c] = iw[I_CODE_START, c]
            iw[I_FINITE, c] = 1
            w[R_ELAPSED, c] = 0.0
            iw[I_LEFT, c] = iw[I_FINE, c]
            iw[I_FIRST_SUB, c] = 1
            iw[I_REDO, c] = 0
            w[R_DECAYSUB, c] = w[R_AUX + X_DECAY, c]  # the armature's decay at the start
    while True:
        n_active, lo, hi = 0, count, np.int64(0)  # (a literal 0 would type hi Literal[int])
        for c in range(count):
            if iw[I_ACTIVE, c] != 0:
                n_active += 1
                lo = min(lo, c)
                hi = c + 1
        if n_active == 0:
            return
        if n_active * LOCKSTEP_FILL >= hi - lo:
            _substep_slots(w, iw, lo, hi, first, step, h, veh, kind, ap, road, spacing,
                           distance0, speed, t0, rk_a, rk_b, rk_c, inductive, kinked)  # fmt: skip
        else:
            for c in range(lo, hi):
                if iw[I_ACTIVE, c] != 0:
                    _substep_slots(w, iw, c, c + 1, first, step, h, veh, kind, ap, road,
                                   spacing, distance0, speed, t0, rk_a, rk_b, rk_c, inductive,
                                   kinked)  # fmt: skip


@numba.njit(**_JIT)
def _substep_slots(w, iw, lo, hi, first, step, h, veh, kind, ap, road, spacing, distance0,
                   speed, t0, rk_a, rk_b, rk_c, inductive, kinked):  # fmt: skip
    """One sub-step (:func:`_substep_cars`) of each car of slots lo..hi-1 set in
    ``iw[I_ACTIVE]``, every stage a pass over the slots (each car with its own sub-step size,
    the others' results discarded); a car that took its last leaves I_ACTIVE."""
    w, iw = rows(w), int_rows(iw)  # constant row strides, so that the passes vectorize
    stages = rk_b.shape[0]
    lo_u, hi_u = np.uint64(lo), np.uint64(hi)
    for c in range(lo, hi):
        if iw[I_ACTIVE, c] == 0:
            continue
        elapsed, n_left = w[R_ELAPSED, c], iw[I_LEFT, c]
        h_fine = max((h - elapsed) / n_left, h / MAX_SUBSTEPS)
        last = n_left == 1 or h_fine >= h - elapsed
        if last:
            h_fine = h - elapsed
        iw[I_LAST, c] = 1 if last else 0
        w[R_HSUB, c] = h_fine
        if inductive and (iw[I_REDO, c] != 0 or iw[I_FIRST_SUB, c] == 0):
            etd_coefficients(w[R_DECAYSUB, c], h_fine, w[R_ETD:], c)
        iw[I_REDO, c] = 0
        w[R_WSUB, c], w[R_WSUB + 1, c] = w[R_WHEEL, c], w[R_WHEEL + 1, c]
        iw[I_CODE_SUB, c] = iw[I_CODE, c]
        w[R_TSUB, c] = t0[first + c] + step * h + elapsed
    _start_sums_rows(w, rk_b[0], lo, hi)
    _copy_rows(w, R_YSUB, R_Y, N_STATE, lo, hi)
    for st in range(1, stages):
        for c in range(lo_u, hi_u):
            _stage_state(w, c, st, w[R_HSUB, c], rk_a)
        for c in range(lo, hi):
            if iw[I_ACTIVE, c] != 0:
                _stage_road(w, c, first + c, st, w[R_HSUB, c], w[R_TSUB, c], road, spacing,
                            distance0, speed, rk_c)  # fmt: skip
        rhs_slots(w, lo, hi, kind, ap)
        for c in range(lo_u, hi_u):
            _add_stage(w, c, st, rk_b[st])
        for c in range(lo, hi):
            if iw[I_ACTIVE, c] != 0:
                iw[I_CODE, c] = max(iw[I_CODE, c], int(w[R_TMP + T_STATUS, c]))
                _wheel_add(w, c, rk_b[st], w[R_AUXD + X_FT, c], w[R_YST + VU, c])
    _combine_rows(w, iw, I_ACTIVE, h, R_HSUB, lo, hi)
    going_on = 0
    for c in range(lo, hi):
        iw[I_NEXT, c] = 0
        if iw[I_ACTIVE, c] == 0:
            continue
        i = first + c
        h_fine, z_road, zd_road = w[R_HSUB, c], w[R_ROAD, c], w[R_ROAD + 1, c]
        ok = _combine_finish(w, c, w[R_IOLD, c], w[R_TOTAL, c], ap)
        compression_end = veh[i, V_DELTA0] + z_road - w[R_Y + ZU, c]
        _book_road_work(w, c, R_YSUB, veh, i, h_fine, w[R_COMP0, c], compression_end)
        w[R_STATS + S_FINE_STEPS, c] += 1
        if (
            ok
            and h_fine * KINK_SUBSTEPS > h * (1.0 + 1e-9)
            and iw[I_BRANCHES, c] != _branches(veh, i, kinked, w, c, z_road, zd_road)
        ):
            # a kink crossed unforeseen: redo this sub-step, finer
            for j in range(N_STATE):
                w[R_Y + j, c] = w[R_YSUB + j, c]
            w[R_WHEEL, c], w[R_WHEEL + 1, c] = w[R_WSUB, c], w[R_WSUB + 1, c]
            iw[I_CODE, c] = iw[I_CODE_SUB, c]
            iw[I_LEFT, c] = math.ceil(KINK_SUBSTEPS * (h - w[R_ELAPSED, c]) / h - 1e-9)
            iw[I_REDO, c] = 1
            continue
        iw[I_FINITE, c] = 1 if ok and iw[I_FINITE, c] != 0 else 0
        if iw[I_LAST, c] != 0:
            iw[I_ACTIVE, c] = 0
            w[R_STATS + S_FINE_STEPS, c] -= 1  # count the sub-steps beyond one
            continue
        w[R_ELAPSED, c] += h_fine
        iw[I_FIRST_SUB, c] = 0
        iw[I_NEXT, c] = 1
        going_on += 1
    if going_on > 0:  # the next sub-steps' stage 0
        _stage_zero_rows(w, lo, hi)
        for c in range(lo, hi):
            if iw[I_NEXT, c] != 0:
                _stage_zero_road(w, c, first + c, h, w[R_TSUB, c] + w[R_HSUB, c], road,
                                 spacing, distance0, speed, rk_c)  # fmt: skip
        rhs_slots(w, lo, hi, kind, ap)
        for j in range(N_STATE):  # (a car that redoes its sub-step keeps its stage 0)
            for c in range(lo_u, hi_u):
                w[R_K0 + j, c] = w[R_DY + j, c] if iw[I_NEXT, c] != 0 else w[R_K0 + j, c]
        for c in range(lo, hi):
            if iw[I_NEXT, c] == 0:
                continue
            i = first + c
            z_road, zd_road = w[R_ROAD, c], w[R_ROAD + 1, c]
            w[R_COMP0, c] = veh[i, V_DELTA0] + z_road - w[R_Y + ZU, c]
            _wheel_start(w, c, rk_b[0], w[R_AUXD + X_FT, c], w[R_Y + VU, c])
            iw[I_BRANCHES, c] = _branches(veh, i, kinked, w, c, z_road, zd_road)
            w[R_DECAYSUB, c] = w[R_AUXD + X_DECAY, c]
            iw[I_CODE, c] = max(iw[I_CODE, c], int(w[R_TMP + T_STATUS, c]))
            depth = _solid_depth(veh[i, V_BUMP], veh[i, V_REBOUND], veh[i, V_SOLID],
                                 w[R_AUXD + X_S, c])  # fmt: skip
            w[R_STATS + S_SOLID_MAX, c] = max(w[R_STATS + S_SOLID_MAX, c], depth)
            iw[I_LEFT, c] = _substeps(veh, i, kinked, w, c, np.int64(R_AUXD), z_road,
                                      zd_road, h - w[R_ELAPSED, c], w[R_RATE, c])  # fmt: skip
