"""Compiled per-step bookkeeping of the task (action map, reward terms, observations): with
numpy, a dozen small-array calls per step would cost more than the physics of one car.

They read only the arrays of ``QuarterCarSimulator.kernel_view()``, whose columns are laid out
by :mod:`regen_suspension.engine.layout` (the contract between the simulator and its readers).
"""

from __future__ import annotations

import numba
import numpy as np

from ..common.columns import COLUMNS
from ..engine import JIT, OFF_ROAD, PackLayout, Slot, borrowed, interval_one_car, view1, view2
from ..engine.layout import (
    E_HARVESTED,
    FAILURE_NONE,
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
from ..engine.state import (
    C_SPACING,
    CAR_TIME,
    CLOCK,
    DISTANCE0,
    SENSORS,
    SPEED,
    STATIC_LOAD,
    STATS,
    STATUS,
    Y,
)
from ..models.road import road_sample_row
from ..numerics import portable_math as pm

# reward-term columns, in the order of spec.REWARD_TERMS
T_COMFORT, T_ENERGY, T_TRAVEL, T_END_STOP, T_ROAD_HOLDING, N_TERMS, *_ = COLUMNS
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
            damping = damping_lo * pm.pow_positive(damping_hi / damping_lo, 0.5 * (a + 1.0))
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


# -- the fused step ----------------------------------------------------------------------------
F, I = np.float64, np.int64  # noqa: E741 (the int dtype)
#: the task's pack, declared once (:class:`regen_suspension.engine.PackLayout`): each array,
#: the task's attribute that is its view, what it holds
TASK = PackLayout([
    Slot("prev_action", F, "prev_action", "(envs,) the actions applied at the last step"),
    Slot("applied", F, "_applied", "(envs,) the actions applied at this step (rate-limited)"),
    Slot("load", F, "_load", "(envs,) the loads the actions map to (ohm)"),
    Slot("snapshot", F, "_snapshot", "(envs, 5) the running sums at the last step: ∫a_w², "
         "harvested, ∫s², hits, ∫ΔF²"),
    Slot("terms", F, "_terms", "(envs, N_TERMS) the reward terms of the step (T_*)"),
    Slot("reward", F, "_reward", "(envs,) the step's rewards"),
    Slot("hits", F, "_hits", "(envs,) end-stop hits in the step"),
    Slot("preference", F, "preference", "(envs,) the energy preference (mo- envs)"),
    Slot("estimate", F, "velocity_estimate_m_s", "(envs,) the body-velocity estimate (m/s)"),
    Slot("weights", F, None, "(N_TERMS,) the reward's weights"),
    Slot("preview", F, None, "the preview distances (m)"),
    Slot("constants", F, None, "(N_CONSTANTS,) the step's constants (K_*)"),
    Slot("report", F, "_report", "(N_REPORT,) the first env's step (REPORT_*)"),
    Slot("steps", I, "steps", "(envs,) steps taken in the episode"),
    Slot("setup", I, None, "(N_SETUP,) the integer set-up (K_*)"),
])  # fmt: skip
P_PREV, P_APPLIED, P_LOAD = TASK.slot("prev_action"), TASK.slot("applied"), TASK.slot("load")
P_SNAPSHOT, P_TERMS, P_REWARD = TASK.slot("snapshot"), TASK.slot("terms"), TASK.slot("reward")
P_HITS, P_PREFERENCE = TASK.slot("hits"), TASK.slot("preference")
P_ESTIMATE, P_WEIGHTS, P_PREVIEW = TASK.slot("estimate"), TASK.slot("weights"), TASK.slot("preview")
P_CONSTANTS, P_REPORT = TASK.slot("constants"), TASK.slot("report")
P_STEPS, P_SETUP = TASK.slot("steps"), TASK.slot("setup")
#: the first env's step as one row (a single env reads it in one call): the reward, its terms
#: (in T_* order), the load (ohm), the episode time (s), terminated, truncated, clipped (0/1)
REPORT_REWARD = 0
REPORT_TERMS = REPORT_REWARD + 1
REPORT_LOAD = REPORT_TERMS + N_TERMS
REPORT_TIME = REPORT_LOAD + 1
REPORT_FLAGS = REPORT_TIME + 1
N_REPORT = REPORT_FLAGS + 3
# the constants: the action map's, the control interval (s), the travel scale (m), the
# body-velocity estimate's decay and gain (s) per interval
(K_MAX_CHANGE, K_DAMPING_LO, K_DAMPING_HI, K_GAIN, K_R_A, K_DT, K_TRAVEL_SCALE,
 K_ESTIMATE_DECAY, K_ESTIMATE_GAIN, N_CONSTANTS, *_) = COLUMNS  # fmt: skip
# the integer setup: switches (0/1) and the episode's steps
(K_LOG_SCALE, K_USE_PREFERENCE, K_FULL_STATE, K_USE_ESTIMATE, K_EPISODE_STEPS,
 K_END_STOP_ENDS, N_SETUP, *_) = COLUMNS  # fmt: skip
# rows of the flags (uint8, viewed as bool by the task)
F_TERMINATED, F_TRUNCATED, F_CLIPPED = range(3)
#: the fused step's code for a non-finite action (nothing changed but the action map's
#: outputs); the interval's ``OFF_ROAD`` and status codes pass through
BAD_ACTION = -2


@numba.njit(inline="always", **JIT)
def _map_actions(floats, ints, flags, raw):
    """The actions mapped to loads (the pack's ``load``); False if one is not finite."""
    const, setup = view1(floats, ints, P_CONSTANTS), view1(ints, ints, P_SETUP)
    return apply_actions(
        raw, view1(floats, ints, P_PREV), const[K_MAX_CHANGE], const[K_DAMPING_LO],
        const[K_DAMPING_HI], setup[K_LOG_SCALE] != 0, const[K_GAIN], const[K_R_A],
        view1(floats, ints, P_APPLIED), view1(floats, ints, P_LOAD), flags[F_CLIPPED],
    )  # fmt: skip


@numba.njit(inline="always", **JIT)
def _observe(sim_floats, sim_ints, road, floats, ints, obs):
    """:func:`observe_into` on the packs: the observations of the present state (no noise)."""
    setup, clock = view1(ints, ints, P_SETUP), view1(sim_floats, sim_ints, CLOCK)
    observe_into(
        setup[K_FULL_STATE] != 0, view2(sim_floats, sim_ints, SENSORS),
        view2(sim_floats, sim_ints, Y), view1(sim_floats, sim_ints, SPEED),
        view1(floats, ints, P_PREV), road, clock[C_SPACING],
        view1(sim_floats, sim_ints, DISTANCE0), view1(sim_floats, sim_ints, CAR_TIME),
        view1(floats, ints, P_PREVIEW), view1(floats, ints, P_PREFERENCE),
        setup[K_USE_PREFERENCE] != 0, view1(floats, ints, P_ESTIMATE),
        setup[K_USE_ESTIMATE] != 0, obs,
    )  # fmt: skip


@numba.njit(inline="always", **JIT)
def _after_interval(sim_floats, sim_ints, road, floats, ints, flags, obs):
    """After the simulator's interval: the applied actions kept, the step counters, the
    body-velocity estimate, the reward terms, the episode ends (``flags``) and the
    observations (``obs``, without noise)."""
    const, setup = view1(floats, ints, P_CONSTANTS), view1(ints, ints, P_SETUP)
    prev, applied = view1(floats, ints, P_PREV), view1(floats, ints, P_APPLIED)
    steps, estimate = view1(ints, ints, P_STEPS), view1(floats, ints, P_ESTIMATE)
    sensors = view2(sim_floats, sim_ints, SENSORS)
    use_estimate = setup[K_USE_ESTIMATE] != 0
    for env in range(prev.shape[0]):
        prev[env] = applied[env]
        steps[env] += 1
        if use_estimate:
            estimate[env] *= const[K_ESTIMATE_DECAY]
            estimate[env] += const[K_ESTIMATE_GAIN] * sensors[env, _AS]
    y, status = view2(sim_floats, sim_ints, Y), view1(sim_ints, sim_ints, STATUS)
    preference, hits = view1(floats, ints, P_PREFERENCE), view1(floats, ints, P_HITS)
    use_preference = setup[K_USE_PREFERENCE] != 0
    interval_terms(
        view2(sim_floats, sim_ints, STATS), y, view2(floats, ints, P_SNAPSHOT), const[K_DT],
        const[K_TRAVEL_SCALE], view1(sim_floats, sim_ints, STATIC_LOAD),
        view1(floats, ints, P_WEIGHTS), preference, use_preference,
        view2(floats, ints, P_TERMS), view1(floats, ints, P_REWARD), hits,
    )  # fmt: skip
    for env in range(prev.shape[0]):
        ends = setup[K_END_STOP_ENDS] != 0 and hits[env] > 0.0
        terminated = ends or status[env] != FAILURE_NONE  # a frozen car cannot go on
        flags[F_TERMINATED, env] = terminated
        flags[F_TRUNCATED, env] = steps[env] >= setup[K_EPISODE_STEPS] and not terminated
    _observe(sim_floats, sim_ints, road, floats, ints, obs)
    car_time = view1(sim_floats, sim_ints, CAR_TIME)
    report, terms = view1(floats, ints, P_REPORT), view2(floats, ints, P_TERMS)
    report[REPORT_REWARD] = view1(floats, ints, P_REWARD)[0]
    for term in range(N_TERMS):
        report[REPORT_TERMS + term] = terms[0, term]
    report[REPORT_LOAD] = view1(floats, ints, P_LOAD)[0]
    report[REPORT_TIME] = car_time[0]
    for row in range(3):
        report[REPORT_FLAGS + row] = flags[row, 0]


@numba.njit(**JIT)
def step_one_env(sim_floats, sim_ints, road, floats, ints, flags, raw, obs):
    """A single env's whole step in one compiled call, on the simulator's pack
    (``sim_floats``, ``sim_ints``, ``road``: :mod:`regen_suspension.engine.interval`) and
    the task's (``floats``, ``ints``, ``flags``): the action mapped, the car's interval,
    :func:`_after_interval`. Returns the car's status code (0: it runs), :data:`BAD_ACTION`
    or ``OFF_ROAD`` (the state untouched). For one car dispatch dominates: this call takes
    8 arguments where the separate calls took about 60."""
    # the arguments outlive the call: their views need no reference counts (_jit.borrowed)
    sim_floats, sim_ints, road = borrowed(sim_floats), borrowed(sim_ints), borrowed(road)
    floats, ints, flags = borrowed(floats), borrowed(ints), borrowed(flags)
    raw, obs = borrowed(raw), borrowed(obs)
    if not _map_actions(floats, ints, flags, raw):
        return BAD_ACTION
    code = interval_one_car(sim_floats, sim_ints, road, view1(floats, ints, P_LOAD))
    if code != OFF_ROAD:
        _after_interval(sim_floats, sim_ints, road, floats, ints, flags, obs)
    return code


@numba.njit(**JIT)
def map_actions(floats, ints, flags, raw):
    """:func:`step_one_env`'s first part for a batch (then the simulator's step)."""
    return _map_actions(floats, ints, flags, raw)


@numba.njit(**JIT)
def observe_packed(sim_floats, sim_ints, road, floats, ints, obs):
    """The observations of the present state (after a reset; a step leaves them)."""
    _observe(sim_floats, sim_ints, road, floats, ints, obs)


@numba.njit(**JIT)
def after_interval(sim_floats, sim_ints, road, floats, ints, flags, obs):
    """:func:`step_one_env`'s last part for a batch."""
    _after_interval(sim_floats, sim_ints, road, floats, ints, flags, obs)
