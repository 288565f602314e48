"""The Gymnasium environment: API checks, seeding, pickling, vectorisation, rewards, input."""

from __future__ import annotations

import pickle
import re

import gymnasium as gym
import numpy as np
import pytest
from pydantic import ValidationError

import regen_suspension  # noqa: F401  (registers the environments)
from regen_suspension.envs import ENV_ID
from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.envs.spec import QuarterCarEnvConfig, load_env_config
from regen_suspension.envs.vector_env import QuarterCarRSAVectorEnv

SHORT = {"episode_duration_s": 1.0}


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        out.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(out), np.array(rewards)


def test_gymnasium_and_sb3_checkers_pass():
    """Gymnasium's checker passes with one explained warning: the observation Box is
    unbounded, because observations are physical quantities in SI units (normalise them, e.g.
    with SB3's VecNormalize). SB3's checker passes without warnings."""
    import warnings

    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(QuarterCarRSAEnv(SHORT), skip_render_check=True)
    messages = {str(w.message) for w in caught}
    assert messages and all("infinity" in m for m in messages), messages
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(QuarterCarRSAEnv(SHORT), warn=True)
    assert not caught, [str(w.message) for w in caught]


def test_make_by_id_module_prefix_and_vector_entry_point():
    env = gym.make(ENV_ID, config=SHORT)
    assert env.unwrapped.config.episode_duration_s == 1.0
    prefixed = gym.make("regen_suspension:regen_suspension/QuarterCarRSA-v0")
    assert isinstance(prefixed.unwrapped, QuarterCarRSAEnv)
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", config=SHORT)
    assert isinstance(venv, QuarterCarRSAVectorEnv) and venv.num_envs == 3


def test_seeded_rollouts_are_bit_identical():
    actions = np.random.default_rng(0).uniform(-1, 1, (100, 1)).astype(np.float32)
    a = rollout(QuarterCarRSAEnv(SHORT), 42, actions)
    b = rollout(QuarterCarRSAEnv(SHORT), 42, actions)
    c = rollout(QuarterCarRSAEnv(SHORT), 43, actions)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[1], c[1])


def test_pickle_round_trip_continues_identically():
    env = QuarterCarRSAEnv(SHORT)
    env.reset(seed=1)
    for _ in range(10):
        env.step(np.array([0.3], np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        first = env.step(np.array([-0.5], np.float32))
        second = clone.step(np.array([-0.5], np.float32))
        assert np.array_equal(first[0], second[0]) and first[1] == second[1]


def test_reward_is_the_weighted_sum_of_its_terms():
    cfg = {**SHORT, "reward": {"weights": {"comfort": 0.7, "energy": 0.02, "travel": 0.3,
                                           "end_stop": 2.0, "road_holding": 0.5}}}  # fmt: skip
    env = QuarterCarRSAEnv(cfg)
    env.reset(seed=0)
    weights = env.config.reward.weights
    for k in range(100):
        _, reward, *_, info = env.step(np.array([np.sin(k / 7)], np.float32))
        total = sum(weights[t] * info[f"reward_{t}"] for t in weights)
        assert reward == pytest.approx(total, rel=1e-12, abs=1e-12)


def test_episode_means_of_comfort_and_energy_are_the_benchmark_metrics():
    env = QuarterCarRSAEnv({"episode_duration_s": 5.0, "road_classes": ["D"]})
    env.reset(seed=11)
    comfort, energy = [], []
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.array([0.2], np.float32))
        comfort.append(info["reward_comfort"])
        energy.append(info["reward_energy"])
        done = term or trunc
    metrics = env.episode_metrics()
    assert len(comfort) == 500
    assert np.mean(comfort) == pytest.approx(-(metrics["weighted_rms_accel"] ** 2), rel=1e-9)
    assert np.mean(energy) == pytest.approx(metrics["mean_harvested_power_w"], rel=1e-9)


@pytest.mark.parametrize("road_class", list("ABCDEFGH"))
def test_no_nan_for_random_extreme_and_bang_bang_actions(road_class):
    n = 9
    venv = QuarterCarRSAVectorEnv(n, {"episode_duration_s": 2.0, "road_classes": [road_class],
                                      "speed_range_m_s": [5.0, 40.0]})  # fmt: skip
    obs, _ = venv.reset(seed=0)
    rng = np.random.default_rng(1)
    for k in range(200):
        actions = np.concatenate([
            rng.uniform(-1, 1, (3, 1)),  # random
            np.array([[-1.0], [1.0], [1e6]]),  # extremes (the last clipped)
            np.full((3, 1), 1.0 if (k // 5) % 2 else -1.0),  # bang-bang
        ]).astype(np.float32)  # fmt: skip
        obs, reward, _, _, infos = venv.step(actions)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        assert infos["action_clipped"][5]


def test_nan_action_is_an_error_and_out_of_range_is_clipped_and_flagged():
    env = QuarterCarRSAEnv(SHORT)
    env.reset(seed=0)
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="action must be finite"):
            env.step(np.array([bad], np.float32))
    _, _, _, _, info = env.step(np.array([3.0], np.float32))
    assert info["action_clipped"] and info["load_resistance_ohm"] == 0.0
    _, _, _, _, info = env.step(np.array([-1.0], np.float32))
    assert not info["action_clipped"] and info["load_resistance_ohm"] == np.inf


def test_action_map_is_linear_in_damping_and_rate_limited():
    env = QuarterCarRSAEnv({**SHORT, "action": {"rate_limit_per_s": 10.0}})
    task = env.unwrapped.task
    lo, hi = task.damping_range
    assert hi == pytest.approx(task.short_circuit_damping)
    for a in (-0.5, 0.0, 0.5):
        r = task.load_resistance(np.array([a]))[0]
        damping = task._gain / (task._r_a + r)
        assert damping == pytest.approx(lo + 0.5 * (a + 1) * (hi - lo), rel=1e-12)
    env.reset(seed=0)
    env.step(np.array([1.0], np.float32))
    assert task.prev_action[0] == pytest.approx(0.1)  # 10 per second over 10 ms


def test_reset_options_and_their_errors():
    env = QuarterCarRSAEnv(SHORT)
    obs, info = env.reset(seed=0, options={"road_class": "E", "speed": 12.5, "road_seed": 99})
    assert info["road_class"] == "E" and obs[5] == 12.5
    same_road = QuarterCarRSAEnv(SHORT)
    same_road.reset(seed=123, options={"road_class": "E", "speed": 12.5, "road_seed": 99})
    assert np.array_equal(env.unwrapped.task.sim.road, same_road.unwrapped.task.sim.road)
    with pytest.raises(ValueError, match="valid: road_class, speed, road_seed, preference"):
        env.reset(options={"road": "C"})
    with pytest.raises(ValueError, match="valid classes are A, B"):
        env.reset(options={"road_class": "Z"})
    with pytest.raises(ValueError, match=r"positive number"):
        env.reset(options={"speed": -3})
    with pytest.raises(ValueError, match=r"reward\.preference"):
        env.reset(options={"preference": 0.5})
    pref = QuarterCarRSAEnv({**SHORT, "reward": {"preference": True}})
    obs, info = pref.reset(seed=0, options={"preference": 0.25})
    assert obs[-1] == 0.25 and pref.observation_space.shape == (8,)


def test_observation_options():
    env = QuarterCarRSAEnv({**SHORT, "observation": {
        "mode": "full_state", "noise_std": {"deflection_m": 0.001},
        "preview_distances_m": [1.0, 5.0]}})  # fmt: skip
    obs, _ = env.reset(seed=0)
    assert obs.shape == (9,) and env.observation_space.contains(obs)
    noisy = [env.step(np.array([0.0], np.float32))[0][0] for _ in range(50)]
    assert np.std(np.diff(noisy)) > 5e-4  # the noise is there
    with pytest.raises(ValidationError, match="unknown channel 'stroke'"):
        QuarterCarEnvConfig.model_validate({"observation": {"noise_std": {"stroke": 1.0}}})


def test_render_rgb_array():
    env = QuarterCarRSAEnv(SHORT, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.0], np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 10  # something is drawn


def test_specs_and_bad_config():
    assert load_env_config("quarter_car_rsa_v0") == QuarterCarEnvConfig()
    with pytest.raises(ValueError, match="unknown environment spec 'nope'; available: "):
        load_env_config("nope")
    with pytest.raises(ValidationError, match="episode_duraton_s"):
        QuarterCarEnvConfig.model_validate({"episode_duraton_s": 10})
    with pytest.raises(ValidationError, match="unknown reward terms"):
        QuarterCarEnvConfig.model_validate({"reward": {"weights": {"comfy": 1.0}}})
    with pytest.raises(ValidationError, match="not a whole number of control intervals"):
        QuarterCarEnvConfig(episode_duration_s=1.005)
    with pytest.raises(ValidationError, match="valid classes"):
        QuarterCarEnvConfig(road_classes=("C", "X"))
    env = QuarterCarRSAEnv(SHORT)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.array([0.0], np.float32))


def test_documented_defaults_match_the_code():
    doc = QuarterCarRSAEnv.__doc__
    cfg = QuarterCarEnvConfig()
    table = dict(re.findall(r"\| (comfort|energy|travel|end_stop|road_holding) \|.*\| ([\d.]+) \|",
                            doc))  # fmt: skip
    assert {k: float(v) for k, v in table.items()} == cfg.reward.weights
    assert f"({cfg.episode_duration_s:g} s, {cfg.episode_steps} steps)" in doc
    short = QuarterCarRSAEnv().task.short_circuit_damping
    assert f"({short:.0f} N s/m" in doc
    assert f"{cfg.simulation.control_interval_s * 1000:g} ms" in doc
    channels = re.findall(r"\| \d \| (\w+)", doc)
    assert tuple(channels) == cfg.observation.channels
    for section in (
        "Description",
        "Action Space",
        "Observation Space",
        "Rewards",
        "Starting State",
        "Episode End",
        "Arguments",
        "Version History",
    ):
        assert f"## {section}" in doc


def test_termination_is_opt_in():
    rough = {"episode_duration_s": 5.0, "road_classes": ["E"]}
    env = QuarterCarRSAEnv({**rough, "termination": {"on_end_stop_hit": True}})
    env.reset(seed=0)
    steps = 0
    terminated = False
    while not terminated and steps < 500:
        _, _, terminated, truncated, info = env.step(np.array([-1.0], np.float32))  # open
        steps += 1
    assert terminated and steps < 500
    assert not truncated and info["reward_end_stop"] < 0
    env = QuarterCarRSAEnv(rough)
    env.reset(seed=0)
    flags = [env.step(np.array([-1.0], np.float32))[2] for _ in range(500)]
    assert not any(flags)


def test_sensor_noise_has_its_own_stream():
    """Noise on the observation must not change the road or the physics."""
    actions = np.linspace(-1, 1, 60, dtype=np.float32).reshape(-1, 1)
    clean = QuarterCarRSAEnv(SHORT)
    noisy = QuarterCarRSAEnv({**SHORT, "observation": {"noise_std": {"body_accel_m_s2": 0.5}}})
    obs_a, rew_a = rollout(clean, 9, actions)
    obs_b, rew_b = rollout(noisy, 9, actions)
    assert np.array_equal(rew_a, rew_b)
    assert np.array_equal(obs_a[:, 1:], obs_b[:, 1:]) and not np.array_equal(obs_a, obs_b)


def test_inductive_generator_needs_a_finite_open_load(monkeypatch):
    from regen_suspension.envs.task import QuarterCarTask
    from regen_suspension.physics import presets

    def inductive():
        preset = presets.vehicle_scale_rsa()
        machine = preset.absorber.generator.model_copy(update={"inductance_h": 2e-3})
        absorber = preset.absorber.model_copy(update={"generator": machine})
        return presets.RsaPreset(
            absorber, preset.installation, preset.nominal_load_resistance_ohm, "inductive"
        )

    monkeypatch.setitem(presets.RSA_PRESETS, "vehicle", inductive)
    with pytest.raises(ValueError, match="min_damping_n_s_per_m > 0"):
        QuarterCarTask(QuarterCarEnvConfig(), 1)
    task = QuarterCarTask(QuarterCarEnvConfig(action={"min_damping_n_s_per_m": 20.0}), 1)
    assert np.isfinite(task.load_resistance(np.array([-1.0]))[0])
