"""The Gymnasium environment: API checks, seeding, pickling, vectorisation, rewards, input."""

from __future__ import annotations

import pickle
import re

import gymnasium as gym
import numpy as np
import pytest
from pydantic import ValidationError

import regen_suspension  # noqa: F401  (registers the environments)
from regen_suspension.designs import presets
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


def wk_reference_zoh(sample_rate_hz: float):
    """ISO 2631-1 W_k (Annex A) written here from the standard, not from metrics.iso2631:
    four second-order sections in series (controllable canonical form), discretised exactly
    for a sample-and-hold input with one matrix exponential. Returns (A, B, C, D) discrete,
    and the analog gain function."""
    from scipy.linalg import expm

    w1, w2, w3, w4, w5, w6 = (2 * np.pi * f for f in (0.4, 100.0, 12.5, 12.5, 2.37, 3.35))
    q1 = q2 = 1 / np.sqrt(2)
    q4, q5, q6 = 0.63, 0.91, 0.91
    sections = [  # (b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)
        ((1.0, 0.0, 0.0), (w1 / q1, w1**2)),  # high pass
        ((0.0, 0.0, w2**2), (w2 / q2, w2**2)),  # low pass
        ((0.0, w4**2 / w3, w4**2), (w4 / q4, w4**2)),  # acceleration-velocity transition
        ((1.0, w5 / q5, w5**2), (w6 / q6, w6**2)),  # upward step
    ]
    n = 2 * len(sections)
    a, b = np.zeros((n, n)), np.zeros(n)
    c, d = np.zeros(n), 1.0  # output of the sections so far: c x + d u
    for k, ((b2, b1, b0), (a1, a0)) in enumerate(sections):
        i = 2 * k
        a[i : i + 2, i : i + 2] = [[0.0, 1.0], [-a0, -a1]]
        a[i + 1] += c  # this section's input is the previous output
        b[i + 1] += d
        own = np.zeros(n)
        own[i : i + 2] = [b0 - a0 * b2, b1 - a1 * b2]
        c, d = own + b2 * c, b2 * d
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n] = a, b
    e = expm(m / sample_rate_hz)

    def gain(f):
        s = 2j * np.pi * f
        return abs(c @ np.linalg.solve(s * np.eye(n) - a, b) + d)

    return (e[:n, :n], e[:n, n:], c[None, :], np.array([[d]])), gain


def recorded_episode(config, seed, actions, options=None):
    """Run the env recording every physics sample and the harvested energy at each step's
    end (the simulator's own ledger); the recording does not change the run."""
    from regen_suspension.simulation.simulator import E_HARVESTED, TRACE_NAMES

    env = QuarterCarRSAEnv(config)
    sim = env.task.sim
    samples, harvested = [], []
    step = sim.step_trusted

    def recording(command, trace=None):
        block = np.empty((1, env.config.simulation.substeps, len(TRACE_NAMES)))
        code = step(command, block)
        samples.append(block[0].copy())
        harvested.append(sim.y[0, E_HARVESTED])
        return code

    sim.step_trusted = recording
    env.task.fused_step = False  # the step through sim.step_trusted (bit-identical)
    env.reset(seed=seed, options=options)
    results = [env.step(a) for a in actions]
    trace = np.array(samples)
    channels = {name: trace[:, :, j] for j, name in enumerate(TRACE_NAMES)}
    return env, results, channels, np.array(harvested)


def test_rewards_against_terms_recomputed_from_the_physics_trace():
    """Each reward term is recomputed from the recorded physics (an independent W_k for
    comfort, the simulator's harvested energy, the sampled travel and tyre force, counted
    stop entries) and the reward from those with the weights of this test: a weight applied
    to the wrong term, or the preference applied wrongly, fails."""
    from scipy.signal import dlsim

    weights = {"comfort": 0.05, "energy": 0.005, "travel": 3.0, "end_stop": 1.5,
               "road_holding": 1.7}  # fmt: skip
    steps = 100
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1) if k % 20 < 10 else (-1.0) ** k for k in range(steps)]
    actions = np.array(actions, np.float32).reshape(-1, 1)
    (wk_a, wk_b, wk_c, wk_d), gain = wk_reference_zoh(1000.0)
    for f, table in ((0.5, 0.418), (1.0, 0.482), (5.0, 1.039), (16.0, 0.768), (80.0, 0.132)):
        assert gain(f) == pytest.approx(table, abs=1e-3)  # ISO 2631-1 Table 3, as rounded
    vehicle = presets.VEHICLES["passenger"]
    stops, static_load = vehicle.end_stops, vehicle.static_tire_load_n
    for beta in (None, 0.3):
        reward_cfg = {"weights": weights, "preference": beta is not None, "travel_scale_m": 0.06}
        config = {"episode_duration_s": 1.0, "road_classes": ["E"], "reward": reward_cfg}
        options = None if beta is None else {"preference": beta}
        env, results, channels, harvested = recorded_episode(config, 3, actions, options)
        rewards = np.array([r[1] for r in results])
        infos = [r[-1] for r in results]
        if beta is None:  # the recording changes nothing
            assert np.array_equal(rewards, rollout(QuarterCarRSAEnv(config), 3, actions)[1])
        dt = env.config.simulation.control_interval_s
        _, a_w, _ = dlsim((wk_a, wk_b, wk_c, wk_d, 1e-3), channels["body_accel_m_s2"].ravel())
        s = channels["deflection_m"]
        flat = s.ravel()
        hits = np.zeros(flat.size)
        for inside in (flat < -stops.bump_travel_m, flat > stops.rebound_travel_m):
            hits += inside & ~np.concatenate([[False], inside[:-1]])
        terms = {  # per control step, over its 10 physics samples
            "comfort": -np.mean(a_w[:, 0].reshape(steps, -1) ** 2, axis=1),
            "energy": np.diff(harvested, prepend=0.0) / dt,
            "travel": -np.mean(s**2, axis=1) / 0.06**2,
            "end_stop": -hits.reshape(steps, -1).sum(axis=1),
            "road_holding": -np.mean((channels["tire_force_n"] - static_load) ** 2, axis=1)
            / static_load**2,
        }
        assert -terms["end_stop"].sum() >= 2  # every term is at work
        # about 3x the rounding errors achieved (energy: the same subtraction as the env's)
        tolerance = {"comfort": 2e-12, "energy": 1e-15, "travel": 2e-14, "end_stop": 0.0,
                     "road_holding": 1.2e-14}  # fmt: skip
        for term, expected in terms.items():
            got = np.array([info[f"reward_{term}"] for info in infos])
            error = np.max(np.abs(got - expected)) / np.max(np.abs(expected))
            assert error <= tolerance[term], (term, error)
        w = dict(weights)
        if beta is not None:
            w["comfort"], w["energy"] = 2 * (1 - beta) * w["comfort"], 2 * beta * w["energy"]
        expected = sum(w[term] * terms[term] for term in terms)
        error = np.max(np.abs(rewards - expected)) / np.max(np.abs(expected))
        assert error <= 7e-13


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
    with pytest.raises(ValueError, match=r"reset option speed=-3.0 m/s is outside 0.5\.\.70"):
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


def test_a_log_action_map_takes_equal_ratios_of_damping_and_needs_a_floor():
    env = QuarterCarRSAEnv({**SHORT, "action": {"scale": "log", "min_damping_n_s_per_m": 50.0,
                                                "max_damping_n_s_per_m": 3200.0}})  # fmt: skip
    task = env.unwrapped.task
    actions = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    damping = task._gain / (task._r_a + task.load_resistance(actions))
    expected = 50.0 * 64.0 ** ((actions + 1) / 2)  # 50, 141, 400, 1131, 3200
    np.testing.assert_allclose(damping, expected, rtol=1e-12)
    assert damping[2] == pytest.approx(400.0)  # a = 0: the geometric mean
    with pytest.raises(ValueError, match="scale 'log' needs min_damping_n_s_per_m > 0"):
        QuarterCarRSAEnv({**SHORT, "action": {"scale": "log"}})
    with pytest.raises(ValueError, match="scale"):
        QuarterCarRSAEnv({**SHORT, "action": {"scale": "cubic"}})
