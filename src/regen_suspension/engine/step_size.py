"""How finely a car's physics step must be cut: its stiffest local mode (the trace bound of
its oscillation and damping rates), the kinks of its force laws it would cross (the tyre's
contact, the end stops, the hydraulic damper's reversal) and the road samples it would pass,
each turned into a number of equal sub-steps (``docs/physics.md`` §10). Used by
:mod:`.integrator`'s physics step and sub-step path, and by the simulator's check of a
configuration before a run (:func:`stiffest_rate`, :func:`substeps_for`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..models.quarter_car import (
    N_VEHICLE,
    V_BUMP,
    V_CM,
    V_CSTOP,
    V_CT,
    V_DELTA0,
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
from ._jit import JIT
from .chunk import (
    R_AUX,
    R_ONE,
    R_RATE,
    R_ROAD,
    R_VEH,
    R_Y,
)
from .layout import (
    VN,
    VS,
    VU,
    X_AS,
    X_AU,
    X_DAMPING,
    X_INERTANCE,
    X_S,
    X_SD,
    ZS,
    ZU,
)

_JIT = JIT

#: The explicit Runge-Kutta method, its stage k depending on stage k-1 only (so the tableau
#: is its sub-diagonal): (stage coefficients a[k, k-1], weights b, nodes c). Only RK4: Euler
#: and Heun miss the imaginary axis in their stability regions (every oscillation grows).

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
