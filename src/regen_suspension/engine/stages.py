"""The Runge-Kutta stages of a physics step as passes over a chunk's rows (:mod:`.chunk`): the
tableau, the stage states and the road at the stage nodes, the exponential integrator's
coefficients for the armature current (Cox & Matthews' ETDRK4: :func:`phi_functions`,
:func:`etd_coefficients`), the stages' combination and the road's work booked from its
identity. :mod:`.integrator` strings them into a physics step and its sub-steps.
"""

from __future__ import annotations

import numba
import numpy as np

from ..models.absorber import A_IND
from ..models.quarter_car import (
    V_KT,
)
from ..models.road import road_sample_row
from ..numerics import portable_math as pm
from ._jit import JIT
from .chunk import (
    R_ACC,
    R_DY,
    R_ETD,
    R_HIST,
    R_IOLD,
    R_K0,
    R_KI,
    R_ROAD,
    R_TOTAL,
    R_WHEEL,
    R_Y,
    R_YST,
)
from .layout import (
    CURRENT,
    E_HARVESTED,
    E_ROAD,
    E_TYRE,
    N_STATE,
    VN,
    VS,
    VU,
    ZN,
    ZS,
    ZU,
)

_JIT = JIT

#: The explicit Runge-Kutta method, its stage k depending on stage k-1 only (so the tableau
#: is its sub-diagonal): (stage coefficients a[k, k-1], weights b, nodes c). Only RK4: Euler
#: and Heun miss the imaginary axis in their stability regions (every oscillation grows).

RK_METHODS = {
    "rk4": ([0.0, 0.5, 0.5, 1.0], [1 / 6, 1 / 3, 1 / 3, 1 / 6], [0.0, 0.5, 0.5, 1.0]),
}


@numba.njit(**_JIT)
def phi_functions(z):
    """φ1, φ2, φ3 of the exponential integrators at z <= 0: φ_k(z) = Σ_j z^j / (j + k)!
    (series near 0, where the closed forms cancel; closed forms elsewhere; 0 at -inf)."""
    if np.isinf(z):
        return 0.0, 0.0, 0.0
    if abs(z) < 0.5:
        p1 = p2 = p3 = 0.0
        term = 1.0  # z^j / j!
        for j in range(18):
            p1 += term / (j + 1)
            p2 += term / ((j + 1) * (j + 2))
            p3 += term / ((j + 1) * (j + 2) * (j + 3))
            term *= z / (j + 1)
        return p1, p2, p3
    e = pm.exp(z)
    return (e - 1.0) / z, (e - 1.0 - z) / (z * z), (e - 1.0 - z - 0.5 * z * z) / (z * z * z)


@numba.njit(**_JIT)
def etd_coefficients(decay, h, out, col):
    """Coefficients of Cox & Matthews' ETDRK4 (2002), the exponential method of RK4's nodes,
    for ``di/dt = N - λ i`` with decay λ (1/s, inf: open circuit) over a step h (s), into
    column ``col`` of the rows ``out``: out[0] = 1 (in use), out[1:] = e^z, e^{z/2},
    (h/2) φ1(z/2), and the weights of N1, N2 and N3, N4 with z = -λ h."""
    out[0, col] = 1.0
    if np.isinf(decay):
        for j in range(1, 7):
            out[j, col] = 0.0
        return
    z = -decay * h
    p1, p2, p3 = phi_functions(z)
    out[1, col] = pm.exp(z)
    out[2, col] = pm.exp(0.5 * z)
    half, _, _ = phi_functions(0.5 * z)
    out[3, col] = 0.5 * h * half
    out[4, col] = h * (p1 - 3.0 * p2 + 4.0 * p3)
    out[5, col] = h * (p2 - 2.0 * p3)
    out[6, col] = h * (4.0 * p3 - p2)


#: the state rows the right-hand side reads (the energies are only integrated)
MECHANICAL = (ZS, ZU, VS, VU, CURRENT, ZN, VN)


@numba.njit(inline="always", **_JIT)
def _road_into(w, c, road, i, spacing, distance, speed):
    """The road's elevation and rate under car i (slot c) at ``distance`` (m)."""
    z, slope = road_sample_row(road, i, spacing, distance)
    w[R_ROAD, c] = z
    w[R_ROAD + 1, c] = speed * slope


@numba.njit(inline="always", **_JIT)
def _stage_zero_road(w, c, i, h, t_start, road, spacing, distance0, speed, rk_c):
    """The road under car i (slot c) at stage 0 of a (sub-)step of h (s) from ``t_start``
    (s, the car's clock)."""
    distance = distance0[i] + speed[i] * (t_start + rk_c[0] * h)
    _road_into(w, c, road, i, spacing, distance, speed[i])


@numba.njit(inline="always", **_JIT)
def _stage_state(w, c, st, h, rk_a):
    """The state of stage ``st`` > 0 of slot c for a step of h (s): from stage 0's
    derivatives (``R_K0``) for stage 1, from the previous stage's (``R_DY``) after."""
    step_a = h * rk_a[st]
    k_prev = R_K0 if st == 1 else R_DY
    for j in MECHANICAL:
        w[R_YST + j, c] = w[R_Y + j, c] + step_a * w[k_prev + j, c]
    if w[R_ETD, c] != 0.0:
        w[R_YST + CURRENT, c] = _etd_stage(w, c, st)
    w[R_HIST + st, c] = w[R_YST + CURRENT, c]


@numba.njit(inline="always", **_JIT)
def _stage_road(w, c, i, st, h, t_start, road, spacing, distance0, speed, rk_c):
    """The road under car i (slot c) at stage ``st`` > 0 (RK4's middle stages share one)."""
    if rk_c[st] != rk_c[st - 1]:
        distance = distance0[i] + speed[i] * (t_start + rk_c[st] * h)
        _road_into(w, c, road, i, spacing, distance, speed[i])


@numba.njit(inline="always", **_JIT)
def _etd_stage(w, c, st):
    """The current at stage ``st`` > 0 (A) of slot c by ETDRK4."""
    i_n = w[R_Y + CURRENT, c]
    if st == 1:
        return w[R_ETD + 2, c] * i_n + w[R_ETD + 3, c] * w[R_KI, c]
    if st == 2:
        return w[R_ETD + 2, c] * i_n + w[R_ETD + 3, c] * w[R_KI + 1, c]
    n3 = 2.0 * w[R_KI + 2, c] - w[R_KI, c]
    return w[R_ETD + 2, c] * w[R_HIST + 1, c] + w[R_ETD + 3, c] * n3


# The row passes below run over the slots lo..hi-1: the chunk's cars (vectorized), or the one
# car that takes sub-steps.
@numba.njit(inline="always", **_JIT)
def _copy_rows(w, to, source, n_rows, lo, hi):
    """Rows ``source``.. copied to rows ``to``.."""
    for j in range(n_rows):
        for c in range(np.uint64(lo), np.uint64(hi)):
            w[to + j, c] = w[source + j, c]


@numba.njit(inline="always", **_JIT)
def _stage_zero_rows(w, lo, hi):
    """Stage 0's state (the state's mechanical rows) and current."""
    for j in MECHANICAL:
        for c in range(np.uint64(lo), np.uint64(hi)):
            w[R_YST + j, c] = w[R_Y + j, c]
    for c in range(np.uint64(lo), np.uint64(hi)):
        w[R_HIST, c] = w[R_Y + CURRENT, c]


@numba.njit(inline="always", **_JIT)
def _start_sums_rows(w, weight, lo, hi):
    """The stage sums started with stage 0's derivatives (``R_K0``)."""
    for j in range(N_STATE):
        for c in range(np.uint64(lo), np.uint64(hi)):
            w[R_ACC + j, c] = 0.0 + weight * w[R_K0 + j, c]
    for c in range(np.uint64(lo), np.uint64(hi)):
        w[R_KI, c] = w[R_K0 + CURRENT, c]


@numba.njit(inline="always", **_JIT)
def _add_stage(w, c, st, weight):
    """Stage ``st``'s derivatives (``R_DY``) into the stage sums, in the stages' order."""
    for j in range(N_STATE):
        w[R_ACC + j, c] += weight * w[R_DY + j, c]
    w[R_KI + st, c] = w[R_DY + CURRENT, c]


@numba.njit(inline="always", **_JIT)
def _etd_final(w, c, i_n):
    n2n3 = w[R_KI + 1, c] + w[R_KI + 2, c]
    return (w[R_ETD + 1, c] * i_n + w[R_ETD + 4, c] * w[R_KI, c] + 2.0 * w[R_ETD + 5, c] * n2n3
            + w[R_ETD + 6, c] * w[R_KI + 3, c])  # fmt: skip


@numba.njit(inline="always", **_JIT)
def _combine_rows(w, iw, mask_row, h, h_row, lo, hi):
    """A step of h (s; with ``h_row`` >= 0, each slot's own from that row) completed from the
    stage sums, for the slots set in ``iw[mask_row]``
    (every slot with ``mask_row`` < 0; the others' states unchanged): the current before it
    in row R_IOLD, the updated state's sum in R_TOTAL (a NaN or infinity anywhere makes it
    non-finite: one test, not 19), for :func:`_combine_finish`."""
    for c in range(np.uint64(lo), np.uint64(hi)):
        w[R_IOLD, c] = w[R_Y + CURRENT, c]
        w[R_TOTAL, c] = 0.0
    for j in range(N_STATE):
        for c in range(np.uint64(lo), np.uint64(hi)):
            old = w[R_Y + j, c]
            new = old + (w[h_row, c] if h_row >= 0 else h) * w[R_ACC + j, c]
            w[R_Y + j, c] = new if mask_row < 0 or iw[mask_row, c] != 0 else old
            w[R_TOTAL, c] += new


@numba.njit(inline="always", **_JIT)
def _combine_finish(w, c, i_old, total, ap):
    """The exponential current update of a completed step; False if the state (its sum
    ``total``) is no longer finite."""
    if w[R_ETD, c] != 0.0:
        i_new = _etd_final(w, c, i_old)
        w[R_Y + CURRENT, c] = i_new
        # the magnetic energy's change, exactly: what is left reached the load
        w[R_Y + E_HARVESTED, c] -= 0.5 * ap[A_IND] * (i_new * i_new - i_old * i_old)
        total += i_new
    return np.isfinite(total)


@numba.njit(inline="always", **_JIT)
def _book_road_work(w, c, r_from, veh, i, h, compression_start, compression_end):
    """Book the road's work on car i (slot c) over a (sub-)step of h (s) into its E_ROAD,
    from its value at the start (state rows ``r_from``), by the identity F z_r' = (F δ' -
    k_t δ⁺ δ') + d/dt(k_t δ⁺² / 2) + F z_u' (δ the tyre's compression, δ⁺ = max(δ, 0), F the
    tyre force, z_r' = δ' + z_u'): the tyre's elastic energy change exactly, the quadratures
    of its damping loss (the ledger's own, its stage sum) and of the power F z_u' into the
    wheel (row R_WHEEL, Σ b_s F_s z_u's). The plain quadrature of F z_r' errs where the road
    is rough: its terms are each many times their sum (the static load times road velocities
    of metres per second), and the road's rate carries its sample-scale content (5 % of one
    1 ms step's work on class H at 10 m/s, the state right to 1e-7). Where the force is zero
    at every stage (row R_WHEEL + 1, Σ b_s F_s, is 0: airborne, or compressed but pulled to
    zero by the tyre's damping) the road does no work and the tyre's loss is the release of
    its elastic energy, both exactly."""
    d0, d1 = max(compression_start, 0.0), max(compression_end, 0.0)
    elastic = 0.5 * veh[i, V_KT] * (d1 * d1 - d0 * d0)
    if w[R_WHEEL + 1, c] > 0.0:
        tyre_loss = w[R_ACC + E_TYRE, c]
        w[R_Y + E_ROAD, c] = w[r_from + E_ROAD, c] + (elastic + h * (tyre_loss + w[R_WHEEL, c]))
    else:
        w[R_Y + E_ROAD, c] = w[r_from + E_ROAD, c]
        w[R_Y + E_TYRE, c] = w[r_from + E_TYRE, c] - elastic


@numba.njit(inline="always", **_JIT)
def _wheel_start(w, c, weight, force, wheel_speed):
    """Start the (sub-)step's quadratures of F z_u' and F with stage 0's values."""
    w[R_WHEEL, c] = weight * force * wheel_speed
    w[R_WHEEL + 1, c] = weight * force


@numba.njit(inline="always", **_JIT)
def _wheel_add(w, c, weight, force, wheel_speed):
    w[R_WHEEL, c] += weight * force * wheel_speed
    w[R_WHEEL + 1, c] += weight * force


@numba.njit(inline="always", **_JIT)
def _solid_depth(bump, rebound, solid, s):
    """How far the deflection s (m) is into a stop's solid contact (m; <= 0: not solid), for
    the stops' travels and solid penetration (m)."""
    return max(-bump - s, s - rebound) - solid
