"""Compiled per-step bookkeeping of the task (action map, reward terms, observations): with
numpy, a dozen small-array calls per step would cost more than the physics of one car.

They read only the arrays of ``QuarterCarSimulator.kernel_view()``, whose columns are laid out
by :mod:`regen_suspension.physics.layout` (the contract between the simulator and its readers).
"""

from __future__ import annotations

import numba
import numpy as np

from ..physics.layout import (
    E_HARVESTED,
    S_AW2,
    S_BUMP_HITS,
    S_DF2,
    S_REBOUND_HITS,
    S_S2,
    SENSOR_NAMES,
    VS,
    VU,
    ZS,
    ZU,
)
from ..physics.road import road_sample_row

# reward-term columns, in the order of spec.REWARD_TERMS
T_COMFORT, T_ENERGY, T_TRAVEL, T_END_STOP, T_ROAD_HOLDING = range(5)
N_TERMS = 5
_AS, _AU, _S = (SENSOR_NAMES.index(n) for n in ("body_accel_m_s2", "wheel_accel_m_s2",
                                                "deflection_m"))  # fmt: skip
_ROTOR, _CURRENT, _ROAD = (SENSOR_NAMES.index(n) for n in ("rotor_speed_rad_s", "current_a",
                                                          "road_m"))  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def apply_actions(
    raw,
    previous,
    max_change,
    damping_lo,
    damping_hi,
    log_scale,
    gain,
    r_a,
    applied,
    load,
    clipped,
):
    """Clip, rate-limit (``max_change`` per step; inf: none) and map actions to loads (ohm),
    linear (or with ``log_scale`` logarithmic) in the damping ``gain / (r_a + R_L)``
    (``gain``, ``r_a``: K and R_a of the physics' ``LoadMap`` at the static stroke). Returns
    False if an action is not finite."""
    short = gain / r_a  # the short-circuit damping: load 0 exactly, not a rounding's 1e-17
    for i in range(raw.shape[0]):
        a = raw[i]
        if not np.isfinite(a):
            return False
        clipped[i] = a < -1.0 or a > 1.0
        a = min(max(a, -1.0), 1.0)
        a = previous[i] + min(max(a - previous[i], -max_change), max_change)
        applied[i] = a
        if log_scale:
            damping = damping_lo * (damping_hi / damping_lo) ** (0.5 * (a + 1.0))
        else:
            damping = damping_lo + 0.5 * (a + 1.0) * (damping_hi - damping_lo)
        if damping <= 0.0:
            load[i] = np.inf
        elif damping < short:
            load[i] = max(gain / damping - r_a, 0.0)
        else:
            load[i] = 0.0
    return True


@numba.njit(cache=True, error_model="numpy")
def interval_terms(
    stats,
    y,
    snapshot,
    dt,
    travel_scale,
    static_load,
    weights,
    preference,
    use_preference,
    terms,
    reward,
    hits,
):
    """Reward terms of the last control interval from the simulator's running sums (each a
    per-step mean, so episode means are the benchmark metrics) and their weighted sum."""
    for i in range(stats.shape[0]):
        now_aw2 = stats[i, S_AW2]
        now_harvested = y[i, E_HARVESTED]
        now_s2 = stats[i, S_S2]
        now_hits = stats[i, S_BUMP_HITS] + stats[i, S_REBOUND_HITS]
        now_df2 = stats[i, S_DF2]
        terms[i, T_COMFORT] = -(now_aw2 - snapshot[i, 0]) / dt
        terms[i, T_ENERGY] = (now_harvested - snapshot[i, 1]) / dt
        terms[i, T_TRAVEL] = -(now_s2 - snapshot[i, 2]) / dt / (travel_scale * travel_scale)
        hits[i] = now_hits - snapshot[i, 3]
        terms[i, T_END_STOP] = -hits[i]
        terms[i, T_ROAD_HOLDING] = -(now_df2 - snapshot[i, 4]) / dt / static_load[i] ** 2
        snapshot[i, 0] = now_aw2
        snapshot[i, 1] = now_harvested
        snapshot[i, 2] = now_s2
        snapshot[i, 3] = now_hits
        snapshot[i, 4] = now_df2
        total = 0.0
        for term in range(N_TERMS):
            w = weights[term]
            if use_preference and term == T_COMFORT:
                w = 2.0 * (1.0 - preference[i]) * w
            elif use_preference and term == T_ENERGY:
                w = 2.0 * preference[i] * w
            total += w * terms[i, term]
        reward[i] = total


@numba.njit(cache=True, error_model="numpy")
def observe_into(
    full_state,
    sensors,
    y,
    speed,
    previous,
    road,
    spacing,
    distance0,
    car_time,
    preview,
    preference,
    use_preference,
    estimate,
    use_estimate,
    out,
):
    """Fill the observation rows (float32): five sensor or state channels, speed, previous
    action, the body-velocity estimate if used, road preview ahead relative to the road under
    the tyre, then β if used."""
    first_preview = 7 + use_estimate
    for i in range(out.shape[0]):
        if full_state:
            out[i, 0] = y[i, ZS] - y[i, ZU]
            out[i, 1] = y[i, ZU] - sensors[i, _ROAD]
            out[i, 2] = y[i, VS]
            out[i, 3] = y[i, VU]
        else:
            out[i, 0] = sensors[i, _AS]
            out[i, 1] = sensors[i, _AU]
            out[i, 2] = sensors[i, _S]
            out[i, 3] = sensors[i, _ROTOR]
        out[i, 4] = sensors[i, _CURRENT]
        out[i, 5] = speed[i]
        out[i, 6] = previous[i]
        if use_estimate:
            out[i, 7] = estimate[i]
        for k in range(preview.shape[0]):
            here = distance0[i] + speed[i] * car_time[i]
            ahead, _ = road_sample_row(road, i, spacing, here + preview[k])
            out[i, first_preview + k] = ahead - sensors[i, _ROAD]
        if use_preference:
            out[i, first_preview + preview.shape[0]] = preference[i]
