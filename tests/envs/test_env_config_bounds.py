"""Env config bounds: whatever number a field is given, the validators either refuse it with an
error naming the field or accept a sane magnitude; and random accepted configs, at the edges
of the bounds, give finite observations, rewards and metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from regen_suspension.envs import spec
from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.envs.spec import QuarterCarEnvConfig
from regen_suspension.models import limits
from regen_suspension.models.road import ISO_CLASSES

# field -> (the config with value v, what the error names, the accepted range)
BOUNDED = {
    "travel_scale_m": (
        lambda v: {"reward": {"travel_scale_m": v}}, "travel_scale_m", spec.TRAVEL_SCALE_RANGE_M
    ),
    "weight": (
        lambda v: {"reward": {"weights": {"comfort": v}}}, "weights",
        (-spec.MAX_REWARD_WEIGHT, spec.MAX_REWARD_WEIGHT),
    ),
    "noise_std": (
        lambda v: {"observation": {"noise_std": {"body_accel_m_s2": v}}}, "noise_std",
        (0.0, spec.NOISE_STD_MAX["body_accel_m_s2"]),
    ),
    "preview_noise": (
        lambda v: {"observation": {"preview_distances_m": [2.0],
                                   "noise_std": {"road_preview_2_m": v}}},
        "noise_std", (0.0, spec.NOISE_STD_MAX["road_preview"]),
    ),
    "preview": (
        lambda v: {"observation": {"preview_distances_m": [v]}}, "preview_distances_m",
        (math.ulp(0.0), spec.MAX_PREVIEW_DISTANCE_M),
    ),
    "min_damping": (
        lambda v: {"action": {"min_damping_n_s_per_m": v}}, "min_damping_n_s_per_m",
        (0.0, spec.MAX_ACTION_DAMPING_N_S_PER_M),
    ),
    "max_damping": (
        lambda v: {"action": {"max_damping_n_s_per_m": v}}, "max_damping_n_s_per_m",
        (math.ulp(0.0), spec.MAX_ACTION_DAMPING_N_S_PER_M),
    ),
    "rate_limit": (
        lambda v: {"action": {"rate_limit_per_s": v}}, "rate_limit_per_s",
        spec.RATE_LIMIT_RANGE_PER_S,
    ),
    "speed": (
        lambda v: {"speed_range_m_s": [v, limits.MAX_SPEED_M_S]}, "speed_range_m_s",
        (limits.MIN_SPEED_M_S, limits.MAX_SPEED_M_S),
    ),
    "episode": (
        lambda v: {"episode_duration_s": v}, "episode_duration_s",
        (limits.MIN_EPISODE_DURATION_S, limits.MAX_EPISODE_DURATION_S),
    ),
    "control_interval": (
        lambda v: {"simulation": {"physics_step_s": 1e-3, "control_interval_s": v},
                   "episode_duration_s": 600.0},
        "control_interval_s", (limits.MIN_PHYSICS_STEP_S, limits.MAX_CONTROL_INTERVAL_S),
    ),
    "physics_step": (
        lambda v: {"simulation": {"physics_step_s": v, "control_interval_s": v}},
        "physics_step_s", (limits.MIN_PHYSICS_STEP_S, limits.MAX_PHYSICS_STEP_S),
    ),
}  # fmt: skip

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
    [1e-300, -1e-300, 1e308, -1e308, 1e39, 1e-39, 5e-324, 0.0, -0.0]
)


FIELDS = list(BOUNDED)


@pytest.mark.parametrize("field", FIELDS)
@settings(max_examples=300, deadline=None)
@given(value=ANY_FLOAT)
def test_an_accepted_value_is_a_sane_magnitude(field, value):
    make, named, (low, high) = BOUNDED[field]
    inside = math.isfinite(value) and low <= value <= high
    try:
        QuarterCarEnvConfig.model_validate(make(value))
    except ValidationError as error:
        assert inside or named in str(error), error  # outside: refused, naming the field
        return
    assert inside, (field, value)  # accepted: a sane magnitude


def bounded(low: float, high: float) -> st.SearchStrategy[float]:
    """Floats in [low, high], the bounds themselves drawn often."""
    return st.sampled_from([low, high]) | st.floats(low, high)


@st.composite
def valid_configs(draw) -> dict:
    preset = draw(st.sampled_from(["vehicle", "prototype"]))
    short_circuit = {"vehicle": 4119.0, "prototype": 29.0}[preset]
    low_damping = draw(bounded(0.0, short_circuit / 2))
    high_damping = draw(st.none() | bounded(low_damping + 1.0, short_circuit))
    previews = draw(
        st.lists(
            bounded(0.1, spec.MAX_PREVIEW_DISTANCE_M), max_size=3, unique_by=lambda d: f"{d:g}"
        )
    )  # one channel name per distance
    channels = QuarterCarEnvConfig(
        observation={"preview_distances_m": previews, "mode": "full_state"}
    ).observation.channels
    mode = draw(st.sampled_from(["sensors", "full_state"]))
    names = spec.SENSOR_CHANNELS if mode == "sensors" else spec.FULL_STATE_CHANNELS
    names += channels[len(names) :]
    noisy = draw(st.lists(st.sampled_from(names), max_size=3, unique=True))
    top = {n: spec.NOISE_STD_MAX["road_preview" if n.startswith("road_") else n] for n in noisy}
    lo_speed = draw(bounded(limits.MIN_SPEED_M_S, limits.MAX_SPEED_M_S))
    weight = bounded(-spec.MAX_REWARD_WEIGHT, spec.MAX_REWARD_WEIGHT)
    return {
        "rsa_preset": preset,
        "road_classes": draw(st.lists(st.sampled_from(ISO_CLASSES), min_size=1, max_size=3)),
        "speed_range_m_s": [lo_speed, draw(bounded(lo_speed, limits.MAX_SPEED_M_S))],
        "episode_duration_s": 0.01 * draw(st.sampled_from([100, 170, 1000, 60_000])),
        "action": {
            "min_damping_n_s_per_m": low_damping,
            "max_damping_n_s_per_m": high_damping,
            "rate_limit_per_s": draw(st.none() | bounded(*spec.RATE_LIMIT_RANGE_PER_S)),
        },
        "observation": {
            "mode": mode,
            "preview_distances_m": previews,
            "noise_std": {n: draw(bounded(0.0, top[n])) for n in noisy},
        },
        "reward": {
            "weights": {term: draw(weight) for term in spec.REWARD_TERMS},
            "preference": draw(st.booleans()),
            "travel_scale_m": draw(bounded(*spec.TRAVEL_SCALE_RANGE_M)),
        },
        "termination": {"on_end_stop_hit": draw(st.booleans())},
    }


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(config=valid_configs(), seed=st.integers(0, 2**32 - 1), bang_bang=st.booleans())
def test_random_valid_configs_give_finite_values(config, seed, bang_bang):
    env = QuarterCarRSAEnv(config)
    obs, _ = env.reset(seed=seed)
    assert np.all(np.isfinite(obs))
    rng = np.random.default_rng(seed)
    for step in range(min(env.config.episode_steps, 25)):
        action = np.sign(rng.uniform(-1, 1, 1)) if bang_bang else rng.uniform(-1, 1, 1)
        obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward), (step, obs, reward)
        terms = [info[f"reward_{term}"] for term in spec.REWARD_TERMS]
        assert all(math.isfinite(t) for t in terms), (step, terms)
        if terminated or truncated:
            break
    metrics = env.episode_metrics()
    assert all(math.isfinite(v) for v in metrics.values()), metrics


@pytest.mark.parametrize("integrator", ["euler", "heun"])
def test_integrators_that_grow_oscillations_are_refused(integrator):
    """Found: explicit Euler diverged on class G at 30 m/s even at 0.25 ms (ledger 2.8e4, a
    stroke failure at 0.90 s, solid-stop 'penetrations' of 6e57 m, non-finite states on F/H);
    Heun left ledger errors of 5e-3. Both miss the imaginary axis in their stability regions,
    so every lightly damped oscillation grows: no physics step makes them safe."""
    with pytest.raises(ValidationError, match=f"integrator '{integrator}' is not offered"):
        QuarterCarRSAEnv({"simulation": {"integrator": integrator, "physics_step_s": 2.5e-4}})
