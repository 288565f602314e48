"""The work array of a chunk of cars in the compiled kernel: each quantity a row over the
chunk's cars (struct of arrays), so that a pass over the cars reads and writes unit-stride
rows that the compiler turns into vector instructions.

The row stride is a compile-time constant (:data:`STRIDE`; :func:`rows` gives the array
constant strides, as a reshape does not) and the passes index the cars with unsigned integers:
with a runtime stride or a signed index (numba wraps negative indices around) LLVM can neither
prove two rows apart without a runtime check per pair nor vectorize the pass. Rows (``R_*``)
and the integer rows (``I_*``) are the integrator's; :mod:`.dynamics` reads the stage state,
the road, the vehicles and the commands and writes the derivatives, the auxiliary outputs and
its temporaries.
"""

from __future__ import annotations

import numba
import numpy as np

from ..common.columns import COLUMNS
from ..metrics.iso2631 import WK_PAIRS
from ..models.absorber import N_RSA_PARAMETERS
from ..models.quarter_car import N_VEHICLE
from .layout import N_AUX_ALL, N_STATE, N_STATS

#: cars per chunk at most (the row length): 32 ran 4 % faster than 16 at 1024 cars (the
#: passes' loop overheads) and 64 10 % slower (a chunk's work array, 65 kB at 32, outgrows the
#: L1 cache)
STRIDE = 32
N_STAGES = 4  # RK4
#: rows of the right-hand side's temporaries in a chunk's work array (from :data:`R_TMP`;
#: :mod:`.dynamics` writes them): the stroke, the status code, the port's outputs in
#: :func:`.dynamics.port`'s order (the mesh's last), the stroke rate and its smoothed sign
(T_X, T_STATUS, T_INERTANCE, T_FORCE, T_DAMPER, T_ELECTRICAL, T_COPPER, T_THRESHOLD,
 T_FRICTION, T_CURRENT, T_FORCING, T_DECAY, T_ROTOR, T_DAMPING, T_D_INERTANCE, T_D_FORCE,
 T_TT_ACCEL, T_TT_REST, T_PER_TORQUE, T_XD, T_SMOOTH, N_TEMPORARIES, *_) = COLUMNS  # fmt: skip

R_Y = 0  # the state (N_STATE rows, layout ZS..)
R_YST = R_Y + N_STATE  # the stage's state (the right-hand side reads its mechanical rows)
R_DY = R_YST + N_STATE  # the right-hand side's derivatives
R_ACC = R_DY + N_STATE  # Σ b_s k_s over the stages so far, in the stages' order
R_K0 = R_ACC + N_STATE  # stage 0's derivatives (the sub-steps start from them)
R_KI = R_K0 + N_STATE  # each stage's current derivative (N_STAGES; the exponential update)
R_AUX = R_KI + N_STAGES  # stage 0's auxiliary outputs (X_*)
R_AUXD = R_AUX + N_AUX_ALL  # the right-hand side's auxiliary outputs
R_YSTART = R_AUXD + N_AUX_ALL  # the state at the physics step's start (restored on failure)
R_YSUB = R_YSTART + N_STATE  # at the sub-step's start
R_HIST = R_YSUB + N_STATE  # the stages' armature currents (N_STAGES)
R_ETD = R_HIST + N_STAGES  # exponential-integrator coefficients (row R_ETD: in use), 7 rows
R_ROAD = R_ETD + 7  # the road's elevation (m) and rate (m/s) at the stage's time
R_COMP0 = R_ROAD + 2  # the tyre's compression at the (sub-)step's start
# the road's work, exactly but for the quadratures of the wheel's power (_book_road_work):
R_WHEEL = R_COMP0 + 1  # Σ b_s F_t z_u' and Σ b_s F_t over the stages so far
R_WSTART = R_WHEEL + 2  # their stage-0 values
R_HARV0 = R_WSTART + 2  # the harvested energy at the call's start
R_IOLD = R_HARV0 + 1  # the armature current before the step's update
R_TOTAL = R_IOLD + 1  # the updated state's sum (non-finite: a component is)
R_CMD = R_TOTAL + 1  # the absorber's command
R_RATE = R_CMD + 1  # road samples passed per second (speed / spacing, 1/s)
R_ONE = R_RATE + 1  # 1 where a physics step needs no sub-steps (the quick test), else 0
R_VEH = R_ONE + 1  # the vehicles' kernel parameters (N_VEHICLE rows, layout V_*)
R_STATS = R_VEH + N_VEHICLE  # the running statistics (N_STATS rows, layout S_*)
R_AW = R_STATS + N_STATS  # the W_k-weighted body acceleration of the physics sample
R_WK = R_AW + 1  # the W_k filter's state (2 WK_PAIRS rows)
R_WKOLD = R_WK + 2 * WK_PAIRS  # before the sample (kept by the cars that do not run)
# a car's sub-steps (_substep_cars): their size h (s), the car's clock at the sub-step's
# start (s), the step's time elapsed (s), the armature's decay at the start (1/s), and the
# wheel's quadratures at the start (restored when the sub-step is redone)
R_HSUB = R_WKOLD + 2 * WK_PAIRS
R_TSUB = R_HSUB + 1
R_ELAPSED = R_TSUB + 1
R_DECAYSUB = R_ELAPSED + 1
R_WSUB = R_DECAYSUB + 1  # 2 rows
R_TMP = R_WSUB + 2  # the right-hand side's temporaries
N_ROWS = R_TMP + N_TEMPORARIES

# integer rows: running, running without sub-steps, status code, sub-steps, the force laws'
# branches at the (sub-)step's start, the stage-0 code, steps completed; and a car's
# sub-steps (_substep_cars): still taking them, sub-steps left, this one the last, it is
# redone finer, the first, a next one starts (its stage 0 due), the code at its start, the
# state stayed finite
(I_RUN, I_FAST, I_CODE, I_FINE, I_BRANCHES, I_CODE_START, I_DONE, I_ACTIVE, I_LEFT, I_LAST,
 I_REDO, I_FIRST_SUB, I_NEXT, I_CODE_SUB, I_FINITE, N_IROWS, *_) = COLUMNS  # fmt: skip


@numba.njit(inline="always", cache=True, error_model="numpy")
def rows(w):
    """The work array (N_ROWS x STRIDE, C order) with its shape and strides as compile-time
    constants (see the module's note)."""
    return np.lib.stride_tricks.as_strided(w, shape=(N_ROWS, STRIDE), strides=(8 * STRIDE, 8))


@numba.njit(inline="always", cache=True, error_model="numpy")
def int_rows(iw):
    """The integer rows (N_IROWS x STRIDE, C order) with constant shape and strides."""
    return np.lib.stride_tricks.as_strided(iw, shape=(N_IROWS, STRIDE), strides=(8 * STRIDE, 8))


def _tuple_of(n: int):
    """A compiled function (inlined) that returns ``ap[0], ..., ap[n - 1]`` as a tuple,
    written out element by element: numba's ``to_fixed_tuple`` builds it in a loop, and the
    passes then reload the values instead of hoisting them (one car ran 2x slower)."""
    namespace: dict = {}
    loads = ", ".join(f"ap[{k}]" for k in range(n))
    exec(f"def parameter_tuple(ap):\n    return ({loads},)\n", namespace)
    return numba.njit(inline="always", error_model="numpy")(namespace["parameter_tuple"])


#: The absorber's kernel parameters as a tuple (of :data:`N_RSA_PARAMETERS`, its count):
#: values, not memory the passes write, so that the compiler hoists them and their branches
#: out of the passes.
parameter_tuple = _tuple_of(N_RSA_PARAMETERS)
