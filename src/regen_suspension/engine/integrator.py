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
"""

from __future__ import annotations

import functools
import math
import threading
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

from ..metrics.iso2631 import WK_PAIRS, filter_step
from ..models.absorber import A_IND, RSA_KIND
from ..models.quarter_car import (
    N_VEHICLE,
    V_BUMP,
    V_CM,
    V_CSTOP,
    V_CT,
    V_DELTA0,
    V_G,
    V_K1,
    V_K3,
    V_KM,
    V_KS,
    V_KSOLID,
    V_KT,
    V_MN,
    V_MR,
    V_MS,
    V_MU,
    V_ONSET,
    V_REBOUND,
    V_SOLID,
    stop_tangent_stiffness,
)
from ..models.road import road_sample_row
from ..numerics import portable_math as pm
from ._jit import JIT, borrowed, compiled_variant
from .chunk import (
    I_ACTIVE,
    I_BRANCHES,
    I_CODE,
    I_CODE_START,
    I_CODE_SUB,
    I_DONE,
    I_FAST,
    I_FINE,
    I_FINITE,
    I_FIRST_SUB,
    I_LAST,
    I_LEFT,
    I_NEXT,
    I_REDO,
    I_RUN,
    N_IROWS,
    N_ROWS,
    N_STAGES,
    R_ACC,
    R_AUX,
    R_AUXD,
    R_AW,
    R_CMD,
    R_COMP0,
    R_DECAYSUB,
    R_DY,
    R_ELAPSED,
    R_ETD,
    R_HARV0,
    R_HIST,
    R_HSUB,
    R_IOLD,
    R_K0,
    R_KI,
    R_ONE,
    R_RATE,
    R_ROAD,
    R_STATS,
    R_TMP,
    R_TOTAL,
    R_TSUB,
    R_VEH,
    R_WHEEL,
    R_WK,
    R_WKOLD,
    R_WSTART,
    R_WSUB,
    R_Y,
    R_YST,
    R_YSTART,
    R_YSUB,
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
    CURRENT,
    E_HARVESTED,
    E_ROAD,
    E_TYRE,
    FAILURE_NONFINITE,
    N_AUX,
    N_AUX_ALL,
    N_STATE,
    N_STATS,
    S_AS2,
    S_AW2,
    S_AW4,
    S_AWMAX,
    S_BUMP_HITS,
    S_DF2,
    S_FINE_STEPS,
    S_IN_BUMP,
    S_IN_REBOUND,
    S_LIFTOFF,
    S_REBOUND_HITS,
    S_S2,
    S_SMAX,
    S_SOLID_MAX,
    S_TIME,
    VN,
    VS,
    VU,
    X_AS,
    X_AU,
    X_DAMPING,
    X_DECAY,
    X_FT,
    X_INERTANCE,
    X_PHARV,
    X_S,
    X_SD,
    X_STROKE,
    ZN,
    ZS,
    ZU,
)
from .packing import view1, view2, view3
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

#: The explicit Runge-Kutta method, its stage k depending on stage k-1 only (so the tableau
#: is its sub-diagonal): (stage coefficients a[k, k-1], weights b, nodes c). Only RK4: Euler
#: and Heun miss the imaginary axis in their stability regions (every oscillation grows).
RK_METHODS = {
    "rk4": ([0.0, 0.5, 0.5, 1.0], [1 / 6, 1 / 3, 1 / 3, 1 / 6], [0.0, 0.5, 0.5, 1.0]),
}
#: The largest ω h and λ h of a (sub-)step for the car's fastest local oscillation ω and
#: damping rate λ (1/s). Free oscillation: RK4 keeps an oscillation's energy to about
#: (ω h)^6/144 per step (2e-6 at 0.25). In contact: the end stops stiffen a thousandfold
#: within a millimetre, and the ledger's 1e-4 on class H needs 0.07 there (0.3 gives 5e-4,
#: 0.15 gives 1.5e-4). Damping: RK4 integrates a decay to (λ h)^5/120 per step and is stable
#: to 2.78.
OSCILLATION_STEP = 0.25
CONTACT_OSCILLATION_STEP = 0.07
DAMPING_STEP = 0.5
#: The most road samples a (sub-)step may pass: the road's interpolant between samples
#: carries content near the sample rate, which RK4 integrates accurately only below that.
#: Calibrated when the road's work was a plain quadrature (class C at 1 ms: a ledger error of
#: 2e-4 at 40 m/s, 1.1 samples per step; below 1e-5 from 10 to 50 m/s at 0.75). With the
#: identity of _book_road_work, 0.4 would cost up to twice the sub-steps for no ledger gain on
#: classes F-H (short runs at 10-50 m/s: worst 9e-5 at 0.75, 9e-5 at 0.4).
ROAD_SAMPLES_PER_STEP = 0.75
#: Sub-steps of a physics step in which the tyre or a stop makes or breaks contact.
KINK_SUBSTEPS = 32
#: The most sub-steps a physics step may take; a configuration that needs more is refused.
MAX_SUBSTEPS = 256
#: cars a thread of the kernel advances together (rows of its struct of arrays): the widest
#: chunk (STRIDE) from LARGE_BATCH cars, 16 from SMALL_BATCH, 8 below, so that a small batch
#: still spreads over the cores
CHUNK = STRIDE
SMALL_CHUNK = 8
SMALL_BATCH = 64
LARGE_BATCH = 256

#: the cars that take sub-steps go in lock-step over the slots from the first to the last still
#: stepping while they are at least 1/LOCKSTEP_FILL of those slots (a pass over the slots then
#: costs less than their one-car calls), else each alone
LOCKSTEP_FILL = 4

_JIT = JIT
_ONE_CAR = False  # advance_one_car's constant


@numba.njit(inline="always", **_JIT)
def _stiffest_rate(veh, i, s, sd, sdd, inertance, damping, h):
    """Upper bounds of car i's fastest local oscillation and damping rate (1/s) over a step
    of ``h`` (s), and whether a stop is engaged: the undamped frequency (trace of M⁻¹K) and
    the damping rate (trace of M⁻¹C),
    with the end stops' tangent stiffness at the deepest penetration the step can reach
    (the deflection s, its rate sd and acceleration sdd extrapolated), the tyre, and the
    absorber's inertance and largest incremental damping at the wheel."""
    s_end = s + (sd + 0.5 * sdd * h) * h
    p_bump = max(-veh[i, V_BUMP] - s, -veh[i, V_BUMP] - s_end)
    p_rebound = max(s - veh[i, V_REBOUND], s_end - veh[i, V_REBOUND])
    depth = max(p_bump, p_rebound)
    k_stop = stop_tangent_stiffness(
        depth, veh[i, V_K1], veh[i, V_K3], veh[i, V_SOLID], veh[i, V_KSOLID], veh[i, V_ONSET]
    )
    c_stop = veh[i, V_CSTOP] if depth > 0.0 else 0.0
    omega2, rate_c = mode_traces(veh, i, inertance, damping, k_stop, c_stop)
    return math.sqrt(omega2), rate_c, depth > 0.0


@numba.njit(**_JIT)
def stiffest_rate(veh, s, sd, sdd, inertance, damping, h):
    """:func:`_stiffest_rate` of one car's parameter vector ``veh`` (layout ``V_*``)."""
    cars = np.ascontiguousarray(veh).reshape((1, veh.shape[0]))
    return _stiffest_rate(cars, 0, s, sd, sdd, inertance, damping, h)


@numba.njit(inline="always", **_JIT)
def mode_traces(veh, i, b, damping, k_stop, c_stop):
    """Traces of M⁻¹K (1/s², bounds the fastest ω²) and M⁻¹C (1/s, the damping rate) of
    car i with the absorber's inertance b (kg) and damping (N s/m) at the wheel and a stop's
    tangent stiffness and damping; with a top mount, of the three masses (body, node,
    wheel), the absorber between node and wheel."""
    m_s, m_u = veh[i, V_MS], veh[i, V_MU]
    if veh[i, V_KM] == 0.0:
        inv_det = 1.0 / (m_s * m_u + b * (m_s + m_u))
        omega2 = ((veh[i, V_KS] + k_stop) * (m_s + m_u) + veh[i, V_KT] * (m_s + b)) * inv_det
        rate_c = ((damping + c_stop) * (m_s + m_u) + veh[i, V_CT] * (m_s + b)) * inv_det
        return omega2, rate_c
    m_n, k_m, c_m = veh[i, V_MN], veh[i, V_KM], veh[i, V_CM]
    m_body = m_s - m_n
    inv_det = 1.0 / (m_n * m_u + b * (m_n + m_u))
    k_wheel = veh[i, V_KS] + k_stop + veh[i, V_KT]
    omega2 = (veh[i, V_KS] + k_stop + k_m) / m_body
    omega2 += ((m_u + b) * k_m + (m_n + b) * k_wheel) * inv_det
    rate_c = (c_stop + c_m) / m_body
    rate_c += (damping * (m_n + m_u) + (m_u + b) * c_m
               + (m_n + b) * (c_stop + veh[i, V_CT])) * inv_det  # fmt: skip
    return omega2, rate_c


@numba.njit(inline="always", **_JIT)
def _crosses(value, rate, h):
    """Whether a quantity (linearly extrapolated) changes sign within a step of h."""
    end = value + rate * h
    return (value > 0.0) != (end > 0.0)


@numba.njit(inline="always", **_JIT)
def _branches(veh, i, kinked, w, c, z_road, zd_road):
    """Which branch each piecewise force law of car i (slot c) is on (a bit each): the tyre
    pressing on the road, the bump stop engaged, the rebound stop engaged, and for a kinked
    absorber (:func:`dynamics.reverses_with_kink`) the stroke extending. A (sub-)step whose
    end differs from its start crossed a kink that the start's extrapolation did not foresee."""
    zu, vu = w[R_Y + ZU, c], w[R_Y + VU, c]
    compression = veh[i, V_DELTA0] + z_road - zu
    force = veh[i, V_KT] * compression + veh[i, V_CT] * (zd_road - vu)
    pressing = compression > 0.0 and force > 0.0
    s = w[R_Y + ZS, c] - zu
    bits = 1 if pressing else 0
    if s < -veh[i, V_BUMP]:
        bits += 2
    if s > veh[i, V_REBOUND]:
        bits += 4
    upper = w[R_Y + VN, c] if veh[i, V_KM] > 0.0 else w[R_Y + VS, c]  # the body-side end
    if kinked and veh[i, V_MR] * (upper - vu) > 0.0:
        bits += 8
    return bits


@numba.njit(inline="always", **_JIT)
def _reversal_substeps(kinked, mr, sd, sdd, h):
    """KINK_SUBSTEPS if the absorber's force has a kink at zero stroke velocity
    (:func:`dynamics.reverses_with_kink`) and the stroke reverses within the step, else 1."""
    return KINK_SUBSTEPS if kinked and _crosses(mr * sd, mr * sdd, h) else 1


@numba.njit(inline="always", **_JIT)
def _outlook(veh, i, kinked, w, c, r_aux, z_road, zd_road, h, road_rate):
    """What a stage-0 evaluation (auxiliary outputs from row ``r_aux``) of car i (slot c; the
    vehicles' parameters ``veh[i, V_*]``) foresees over the (rest of a) physics step h (s):
    (one step will do: no kink and the local rates, evaluated without square root or division
    by the targets, within them; a kink crossed; the reversal sub-steps; s, s', s''; the
    inertance and damping at the wheel)."""
    s, sd = w[r_aux + X_S, c], w[r_aux + X_SD, c]
    sdd = w[r_aux + X_AS, c] - w[r_aux + X_AU, c]
    sd_mean = sd + 0.5 * sdd * h
    kink = _crosses(veh[i, V_DELTA0] + z_road - w[R_Y + ZU, c], zd_road - w[R_Y + VU, c], h)
    kink = kink or _crosses(-veh[i, V_BUMP] - s, -sd_mean, h)
    kink = kink or _crosses(s - veh[i, V_REBOUND], sd_mean, h)
    switching = _reversal_substeps(kinked, veh[i, V_MR], sd, sdd, h)
    reach = abs(sd_mean) * h
    inertance, damping = w[r_aux + X_INERTANCE, c], w[r_aux + X_DAMPING, c]
    one = False
    if switching == 1 and not kink and -veh[i, V_BUMP] + reach < s < veh[i, V_REBOUND] - reach:
        omega2, rate_c = mode_traces(veh, i, inertance, damping, 0.0, 0.0)
        hh = h * h
        one = (hh * omega2 <= OSCILLATION_STEP * OSCILLATION_STEP and h * rate_c <= DAMPING_STEP
               and h * road_rate <= ROAD_SAMPLES_PER_STEP)  # fmt: skip
    return one, kink, switching, s, sd, sdd, inertance, damping


@numba.njit(**_JIT)  # not inlined: its two callers inlined it at 4-9 s of a cold start
def _substeps(veh, i, kinked, w, c, r_aux, z_road, zd_road, h, road_rate):
    """Sub-steps of the (rest of a) physics step h (s) of car i (slot c) from a stage-0
    evaluation (:func:`_outlook`): by the local rates (:func:`stiffest_rate`), the road
    samples passed, and at least KINK_SUBSTEPS when the tyre lands or lifts off, a stop
    engages or releases, or the absorber's kinked force reverses (:func:`_reversal_substeps`)
    within it (a stiffness jump there costs accuracy in proportion to the step squared)."""
    one, kink, switching, s, sd, sdd, inertance, damping = _outlook(
        veh, i, kinked, w, c, r_aux, z_road, zd_road, h, road_rate
    )
    if one:
        return 1
    rates = _stiffest_rate(veh, i, s, sd, sdd, inertance, damping, h)
    n = max(substeps_for(rates, h, road_rate), switching)
    return max(n, KINK_SUBSTEPS) if kink else n


@numba.njit(inline="always", **_JIT)
def _one_step_rows(w, kinked, h, count):
    """Which of the chunk's cars need no sub-steps by :func:`_outlook`'s first answer (row
    R_ONE; a vectorized pass: the others then ask :func:`_substeps` one by one)."""
    veh = w[R_VEH : R_VEH + N_VEHICLE].T  # veh[car, V_*]
    for c in range(np.uint64(count)):
        one, _, _, _, _, _, _, _ = _outlook(veh, c, kinked, w, c, R_AUX, w[R_ROAD, c],
                                            w[R_ROAD + 1, c], h, w[R_RATE, c])  # fmt: skip
        w[R_ONE, c] = 1.0 if one else 0.0


@numba.njit(inline="always", **_JIT)
def substeps_for(rates, h, road_rate=0.0):
    """Sub-steps of a physics step ``h`` (s) for local (oscillation, damping) rates (1/s) and
    contact flag of :func:`stiffest_rate`, and the road samples passed per second (1/s), at
    most MAX_SUBSTEPS."""
    omega, rate_c, contact = rates
    oscillation = CONTACT_OSCILLATION_STEP if contact else OSCILLATION_STEP
    needed = h * max(omega / oscillation, rate_c / DAMPING_STEP,
                     road_rate / ROAD_SAMPLES_PER_STEP)  # fmt: skip
    return min(max(math.ceil(needed), 1), MAX_SUBSTEPS)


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
    "CONTACT_OSCILLATION_STEP",
    "DAMPING_STEP",
    "MAX_SUBSTEPS",
    "OSCILLATION_STEP",
    "PARALLEL_MIN_CARS",
    "RK_METHODS",
    "advance_chunks",
    "advance_for",
    "advance_one_car",
    "advance_parallel",
    "advance_serial",
    "energies",
    "etd_coefficients",
    "phi_functions",
    "stiffest_rate",
    "substeps_for",
    "work_arrays",
]
