"""Per physics sample, after a step: the ISO 2631-1 W_k filter's pass over a chunk, the ride
statistics (rectangle rule), and a recorded trace's row. Called by :mod:`.integrator`.
"""

from __future__ import annotations

import numba
import numpy as np

from ..metrics.iso2631 import WK_PAIRS, filter_step
from ..models.quarter_car import (
    V_BUMP,
    V_G,
    V_MS,
    V_MU,
    V_REBOUND,
    V_SOLID,
)
from ._jit import JIT
from .chunk import (
    I_RUN,
    R_AUX,
    R_AW,
    R_ROAD,
    R_STATS,
    R_VEH,
    R_WK,
    R_WKOLD,
    R_Y,
)
from .layout import (
    S_AS2,
    S_AW2,
    S_AW4,
    S_AWMAX,
    S_BUMP_HITS,
    S_DF2,
    S_IN_BUMP,
    S_IN_REBOUND,
    S_LIFTOFF,
    S_REBOUND_HITS,
    S_S2,
    S_SMAX,
    S_SOLID_MAX,
    S_TIME,
    X_AS,
    X_FT,
    X_PHARV,
    X_S,
    X_STROKE,
    ZS,
    ZU,
)
from .stages import _copy_rows, _solid_depth

_JIT = JIT

#: The explicit Runge-Kutta method, its stage k depending on stage k-1 only (so the tableau
#: is its sub-diagonal): (stage coefficients a[k, k-1], weights b, nodes c). Only RK4: Euler
#: and Heun miss the imaginary axis in their stability regions (every oscillation grows).


@numba.njit(inline="always", **_JIT)
def _weight_rows(w, iw, blocks, b, c_out, d, count):
    """The W_k-weighted body acceleration of the physics sample (row R_AW) of the chunk's
    cars, their filter states (rows R_WK) advanced, the cars that do not run keeping theirs:
    a vectorized pass, the filter's blocks unrolled (its order a constant)."""
    blocks = np.lib.stride_tricks.as_strided(blocks, shape=(WK_PAIRS, 2, 2),
                                             strides=(32, 16, 8))  # fmt: skip
    b = np.lib.stride_tricks.as_strided(b, shape=(2 * WK_PAIRS,), strides=(8,))
    c_out = np.lib.stride_tricks.as_strided(c_out, shape=(2 * WK_PAIRS,), strides=(8,))
    _copy_rows(w, R_WKOLD, R_WK, 2 * WK_PAIRS, 0, count)
    state = w[R_WK : R_WK + 2 * WK_PAIRS].T  # state[car, k]
    for c in range(np.uint64(count)):
        w[R_AW, c] = filter_step(blocks, b, c_out, d, state, c, w[R_AUX + X_AS, c])
    for j in range(2 * WK_PAIRS):
        for c in range(np.uint64(count)):
            if iw[I_RUN, c] == 0:
                w[R_WK + j, c] = w[R_WKOLD + j, c]


@numba.njit(inline="always", **_JIT)
def _accumulate_rows(w, iw, h, count):
    """Ride statistics (rows R_STATS) of the physics sample of the chunk's running cars
    (rectangle rule; a vectorized pass, the others' unchanged)."""
    for c in range(np.uint64(count)):
        run = iw[I_RUN, c] != 0
        a_w, s = w[R_AW, c], w[R_AUX + X_S, c]
        a_s, f_t = w[R_AUX + X_AS, c], w[R_AUX + X_FT, c]
        bump, rebound = w[R_VEH + V_BUMP, c], w[R_VEH + V_REBOUND, c]
        static = (w[R_VEH + V_MS, c] + w[R_VEH + V_MU, c]) * w[R_VEH + V_G, c]  # (m_s + m_u) g
        solid = _solid_depth(bump, rebound, w[R_VEH + V_SOLID, c], s)
        time, aw2 = w[R_STATS + S_TIME, c], w[R_STATS + S_AW2, c]
        aw4, awmax = w[R_STATS + S_AW4, c], w[R_STATS + S_AWMAX, c]
        as2, s2, smax = w[R_STATS + S_AS2, c], w[R_STATS + S_S2, c], w[R_STATS + S_SMAX, c]
        df2, liftoff = w[R_STATS + S_DF2, c], w[R_STATS + S_LIFTOFF, c]
        bump_hits, rebound_hits = w[R_STATS + S_BUMP_HITS, c], w[R_STATS + S_REBOUND_HITS, c]
        was_bump, was_rebound = w[R_STATS + S_IN_BUMP, c], w[R_STATS + S_IN_REBOUND, c]
        solid_max = w[R_STATS + S_SOLID_MAX, c]
        dynamic = f_t - static
        in_bump = 1.0 if s < -bump else 0.0
        in_rebound = 1.0 if s > rebound else 0.0
        w[R_STATS + S_TIME, c] = time + h if run else time
        w[R_STATS + S_AW2, c] = aw2 + a_w * a_w * h if run else aw2
        w[R_STATS + S_AW4, c] = aw4 + a_w * a_w * a_w * a_w * h if run else aw4
        w[R_STATS + S_AWMAX, c] = max(awmax, abs(a_w)) if run else awmax
        w[R_STATS + S_AS2, c] = as2 + a_s * a_s * h if run else as2
        w[R_STATS + S_S2, c] = s2 + s * s * h if run else s2
        w[R_STATS + S_SMAX, c] = max(smax, abs(s)) if run else smax
        w[R_STATS + S_DF2, c] = df2 + dynamic * dynamic * h if run else df2
        w[R_STATS + S_LIFTOFF, c] = liftoff + h if run and f_t <= 0.0 else liftoff
        bump_hits_new = bump_hits + max(in_bump - was_bump, 0.0)
        rebound_hits_new = rebound_hits + max(in_rebound - was_rebound, 0.0)
        w[R_STATS + S_BUMP_HITS, c] = bump_hits_new if run else bump_hits
        w[R_STATS + S_REBOUND_HITS, c] = rebound_hits_new if run else rebound_hits
        w[R_STATS + S_IN_BUMP, c] = in_bump if run else was_bump
        w[R_STATS + S_IN_REBOUND, c] = in_rebound if run else was_rebound
        w[R_STATS + S_SOLID_MAX, c] = max(solid_max, solid) if run else solid_max


@numba.njit(inline="always", **_JIT)
def _record(row, t, w, c, a_w):
    row[0] = t
    row[1] = w[R_ROAD, c]
    row[2] = w[R_Y + ZS, c]
    row[3] = w[R_Y + ZU, c]
    row[4] = w[R_AUX + X_S, c]
    row[5] = w[R_AUX + X_AS, c]
    row[6] = a_w
    row[7] = w[R_AUX + X_FT, c]
    row[8] = w[R_AUX + X_PHARV, c]
    row[9] = w[R_AUX + X_STROKE, c]
