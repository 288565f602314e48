"""Env v1 (issue 10): its registration and spec, the action map centred on the nominal load,
overrides merged onto an id's spec, v0 unchanged, and the convex front that justifies the
energy weight."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import regen_suspension  # noqa: F401  (registers the envs)
from regen_suspension.designs.load_map import LoadMap
from regen_suspension.designs.presets import V1_NOMINAL_DAMPING_N_S_PER_M, vehicle_rsa_v1
from regen_suspension.envs import ENV_ID, ENV_ID_V1
from regen_suspension.envs.spec import QuarterCarEnvConfig, load_env_config
from regen_suspension.studies.statistics import lower_hull, weight_range


def _make(env_id, **kwargs):
    with warnings.catch_warnings():  # gymnasium calls v0 out of date once v1 exists
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make(env_id, **kwargs)


def test_v1_is_its_spec_and_action_zero_is_the_nominal_load():
    env = _make(ENV_ID_V1)
    config = env.unwrapped.config
    assert config == load_env_config("quarter_car_rsa_v1")
    assert (config.rsa_preset, config.vehicle, config.action.scale) == (
        "vehicle_v1", "passenger_v1", "log")  # fmt: skip
    assert config.reward.weights["energy"] == 0.019
    task = env.unwrapped.task
    load = task.load_resistance(np.array([0.0]))[0]
    assert load == pytest.approx(vehicle_rsa_v1().nominal_load_resistance_ohm, rel=1e-12)
    lm = LoadMap.of(vehicle_rsa_v1())
    assert float(lm.damping_n_s_per_m(load)) == pytest.approx(V1_NOMINAL_DAMPING_N_S_PER_M)
    obs, _ = env.reset(seed=0)
    obs, reward, *_ = env.step(np.array([0.0], np.float32))
    assert np.isfinite(reward) and obs.shape == (8,)
    assert task.channels[-1] == "body_velocity_estimate_m_s"


def test_v0_keeps_its_spec():
    config = _make(ENV_ID).unwrapped.config
    assert config == load_env_config("quarter_car_rsa_v0") == QuarterCarEnvConfig()
    assert config.action.scale == "linear" and config.reward.weights["energy"] == 0.01


def test_overrides_merge_onto_the_ids_spec_and_bad_keys_are_named():
    env = _make(ENV_ID_V1, overrides={"reward": {"weights": {"energy": 0.05}},
                                      "road_classes": ["B", "D"]})  # fmt: skip
    config = env.unwrapped.config
    assert config.reward.weights["energy"] == 0.05 and config.reward.weights["comfort"] == 1.0
    assert config.road_classes == ("B", "D") and config.action.scale == "log"
    vec = gym.make_vec(ENV_ID_V1, num_envs=2, vectorization_mode="vector_entry_point",
                       overrides={"reward": {"weights": {"energy": 0.05}}})  # fmt: skip
    assert vec.unwrapped.config == load_env_config(
        "quarter_car_rsa_v1", {"reward": {"weights": {"energy": 0.05}}})  # fmt: skip
    with pytest.raises(ValueError, match=r"action\.scal"):
        _make(ENV_ID_V1, overrides={"action": {"scal": "log"}})
    with pytest.raises(ValueError, match="unknown reward terms"):
        _make(ENV_ID_V1, overrides={"reward": {"weights": {"harvest": 1.0}}})
    with pytest.raises(TypeError, match="overrides must be a mapping"):
        load_env_config("quarter_car_rsa_v1", overrides=[("a", 1)])


def test_the_lower_hull_and_the_weights_that_pick_a_vertex():
    # (a_w², P): the hull skips the point above the chord and the dominated low-harvest tail
    points = [(0.70, 28.0), (0.62, 29.0), (0.625, 30.0), (0.66, 31.0), (0.65, 32.0),
              (0.69, 33.0), (0.80, 35.0)]  # fmt: skip
    hull = lower_hull(points)
    assert hull == [(0.62, 29.0), (0.625, 30.0), (0.65, 32.0), (0.69, 33.0), (0.80, 35.0)]
    low, high = weight_range(hull, 31.5)  # the first vertex with >= 31.5 W is (0.65, 32)
    assert low == pytest.approx(0.0125) and high == pytest.approx(0.04)
    # that vertex maximizes -a_w² + w P for w in the range, and for no w outside it
    for w, best in ((0.02, (0.65, 32.0)), (0.004, (0.62, 29.0)), (0.06, (0.80, 35.0))):
        assert max(points, key=lambda p: -p[0] + w * p[1]) == best


def test_the_multi_objective_id_returns_the_reward_terms_as_a_vector():
    from regen_suspension.envs import MO_ENV_ID_V1
    from regen_suspension.envs.spec import REWARD_TERMS

    env = _make(MO_ENV_ID_V1)
    assert env.unwrapped.config == load_env_config("quarter_car_rsa_v1")
    space = env.unwrapped.reward_space
    assert space.shape == (len(REWARD_TERMS),)
    env.reset(seed=3)
    scalar = _make(ENV_ID_V1)
    scalar.reset(seed=3)
    weights = np.array([env.unwrapped.config.reward.weights[t] for t in REWARD_TERMS])
    for action in (-0.5, 0.0, 0.7):
        _, vector, *_, info = env.step(np.array([action], np.float32))
        _, reward, *_ = scalar.step(np.array([action], np.float32))
        assert vector.dtype == np.float32 and space.contains(vector)
        assert vector[1] == np.float32(info["reward_energy"]) and info["scalar_reward"] == reward
        # the spec's weights scalarize it back to the env's reward (float32 rounding)
        assert float(weights @ vector.astype(np.float64)) == pytest.approx(reward, rel=1e-5)


def test_the_vehicle_is_a_preset_name_or_its_parameters():
    from regen_suspension.designs.presets import VEHICLES

    heavy = VEHICLES["passenger_v1"].model_dump(mode="json")
    heavy["sprung_mass_kg"] = 1.2 * heavy["sprung_mass_kg"]
    env = _make(ENV_ID_V1, overrides={"vehicle": heavy})
    task = env.unwrapped.task
    assert task.vehicle.sprung_mass_kg == pytest.approx(
        1.2 * VEHICLES["passenger_v1"].sprung_mass_kg
    )
    env.reset(seed=0)
    _, reward, *_ = env.step(np.array([0.0], np.float32))
    assert np.isfinite(reward)
    assert _make(ENV_ID_V1).unwrapped.task.vehicle == VEHICLES["passenger_v1"]
    with pytest.raises(ValueError, match="vehicle"):
        _make(ENV_ID_V1, overrides={"vehicle": {"sprung_mas_kg": 300.0}})
    with pytest.raises(ValueError, match="vehicle"):
        _make(ENV_ID_V1, overrides={"vehicle": "lorry"})


RANDOM = {"randomize": {"payload_kg": [-50.0, 100.0], "tire_stiffness_scale": [0.8, 1.2]}}


def test_the_corner_is_drawn_per_episode_and_reaches_the_physics():
    from regen_suspension.designs.presets import VEHICLES
    from regen_suspension.models.quarter_car import car_kernel_parameters

    base = VEHICLES["passenger_v1"]
    env = _make(ENV_ID_V1, overrides=RANDOM)
    task, draws = env.unwrapped.task, []
    for episode in range(6):
        _, info = env.reset(seed=10 + episode)
        car = task.vehicles[0]
        draws.append((car.sprung_mass_kg, car.tire_stiffness_n_per_m))
        assert info["sprung_mass_kg"] == car.sprung_mass_kg
        assert base.sprung_mass_kg - 50 <= car.sprung_mass_kg <= base.sprung_mass_kg + 100
        assert 0.8 <= car.tire_stiffness_n_per_m / base.tire_stiffness_n_per_m <= 1.2
        # the simulator runs that corner: its kernel row and static load
        row = car_kernel_parameters(car, task.sim.installation)
        assert np.array_equal(task.sim.veh[0], row)
        assert task.sim.static_tire_load_n[0] == pytest.approx(car.static_tire_load_n)
        _, reward, *_ = env.step(np.array([0.0], np.float32))
        assert np.isfinite(reward)
    assert len(set(draws)) == 6  # a new corner every episode
    again = _make(ENV_ID_V1, overrides=RANDOM)
    again.reset(seed=12)
    assert again.unwrapped.task.vehicles[0].sprung_mass_kg == draws[2][0]  # seeded
    vec = gym.make_vec(ENV_ID_V1, num_envs=3, vectorization_mode="vector_entry_point",
                       overrides=RANDOM)  # fmt: skip
    vec.reset(seed=0)
    masses = [car.sprung_mass_kg for car in vec.unwrapped.task.vehicles]
    assert len(set(masses)) == 3 and np.array_equal(
        vec.unwrapped.task.sim.static_tire_load_n,
        [car.static_tire_load_n for car in vec.unwrapped.task.vehicles])  # fmt: skip


@pytest.mark.parametrize(("randomize", "message"), [
    ({"payload_kg": [100.0, -50.0]}, "low <= high"),
    ({"payload_kg": [-200.0, 0.0]}, r"randomize\.payload_kg .* must lie within"),
    ({"tire_stiffness_scale": [0.2, 1.0]}, "half to twice"),
    ({"payload": [0.0, 1.0]}, r"randomize\.payload"),
])  # fmt: skip
def test_bad_randomization_ranges_are_named(randomize, message):
    with pytest.raises(ValueError, match=message):
        load_env_config("quarter_car_rsa_v1", {"randomize": randomize})


def test_reset_cars_checks_the_corners_it_is_given():
    from regen_suspension.designs.presets import VEHICLES
    from regen_suspension.models.quarter_car import EndStops
    from regen_suspension.models.road import IsoRoad
    from regen_suspension.simulation.simulator import QuarterCarSimulator

    preset = vehicle_rsa_v1()
    sim = QuarterCarSimulator(preset.absorber, vehicle=VEHICLES["passenger_v1"],
                              installation=preset.installation, battery=preset.battery)  # fmt: skip
    road = IsoRoad(road_class="C").profile(100.0, np.random.default_rng(0))
    sim.reset([road, road], 20.0)
    long_travel = VEHICLES["passenger_v1"].model_copy(
        update={"end_stops": EndStops(bump_travel_m=0.5, rebound_travel_m=0.5)})  # fmt: skip
    with pytest.raises(ValueError, match="outside the mechanism's stroke"):
        sim.reset_cars([0], [road], 20.0, vehicles=[long_travel])
    with pytest.raises(ValueError, match="vehicles: 1 corners for 2 cars"):
        sim.reset_cars([0, 1], [road, road], 20.0, vehicles=[VEHICLES["passenger_v1"]])
    with pytest.raises(TypeError, match="must be a QuarterCar"):
        sim.reset_cars([0], [road], 20.0, vehicles=["passenger_v1"])


def test_the_body_velocity_estimate_is_the_sensor_laws_estimator_on_the_accelerometer():
    """The channel equals BodyVelocityEstimator (the sensor laws' code, from rest) fed the
    observed accelerometer, through steps and an autoreset; and it tracks the true body
    velocity above the cutoff (correlation with full state's v_s over a class-C episode)."""
    from regen_suspension.control.controllers import BodyVelocityEstimator, ControllerState
    from regen_suspension.envs.vector_env import QuarterCarRSAVectorEnv

    overrides = {"episode_duration_s": 2.0}
    venv = QuarterCarRSAVectorEnv(2, load_env_config("quarter_car_rsa_v1", overrides))
    obs, _ = venv.reset(seed=3)
    channels = venv.task.channels
    accel, estimate = channels.index("body_accel_m_s2"), channels.index(
        "body_velocity_estimate_m_s")  # fmt: skip
    reference, state = BodyVelocityEstimator(cutoff_hz=0.2), ControllerState(2)
    rng = np.random.default_rng(0)
    for step in range(300):  # 200 steps per episode: one autoreset in the window
        expected = reference.update(state, obs[:, accel].astype(np.float64), 0.01)
        # float32 observation of the float64 estimate integrating the float64 accelerometer
        np.testing.assert_allclose(obs[:, estimate], expected, rtol=1e-5, atol=1e-6)
        obs, _, _, truncated, _ = venv.step(rng.uniform(-1, 1, (2, 1)))
        if step == 199:
            assert truncated.all()
        if step == 200:  # the next-step autoreset: the estimate restarts from rest
            state.body_velocity_m_s[:] = 0.0
    true_spec = load_env_config("quarter_car_rsa_v1",
                                {"observation": {"mode": "full_state",
                                                 "body_velocity_estimate_hz": None}})  # fmt: skip
    both = [QuarterCarRSAVectorEnv(1, cfg) for cfg in (load_env_config("quarter_car_rsa_v1"),
                                                     true_spec)]  # fmt: skip
    observed = [env.reset(seed=5)[0] for env in both]
    rows = [[], []]
    for _ in range(2000):
        for k, env in enumerate(both):
            rows[k].append(observed[k][0])
            observed[k] = env.step(np.zeros((1, 1)))[0]
    est = np.array(rows[0])[:, 7]
    true_vs = np.array(rows[1])[:, both[1].task.channels.index("body_velocity_m_s")]
    assert np.corrcoef(est[500:], true_vs[500:])[0, 1] > 0.9


def test_the_estimate_needs_sensors():
    with pytest.raises(ValueError, match="body_velocity_estimate_hz needs mode: sensors"):
        load_env_config("quarter_car_rsa_v1", {"observation": {"mode": "full_state"}})


def test_the_rsa_by_inline_parameters_is_the_preset_and_an_edit_changes_it():
    """A spec's RSA as parameters (InlineRsa): the preset's own give the same episode bit for
    bit; a generator with 1.1x the armature resistance harvests less; a bad key is named."""
    from regen_suspension.designs.presets import RSA_PRESETS
    from regen_suspension.envs.spec import InlineRsa

    inline = InlineRsa.of(RSA_PRESETS["vehicle_v1"]()).model_dump(mode="json")
    edited = {**inline, "absorber": {**inline["absorber"], "generator": {
        **inline["absorber"]["generator"],
        "armature_resistance_ohm": 1.1 * inline["absorber"]["generator"]["armature_resistance_ohm"],
    }}}  # fmt: skip
    runs = []
    for rsa in ("vehicle_v1", inline, edited):
        env = _make(ENV_ID_V1, overrides={"rsa_preset": rsa, "episode_duration_s": 2.0})
        env.reset(seed=2)
        rewards = [env.step(np.array([0.3], np.float32))[1] for _ in range(150)]
        runs.append((np.array(rewards), env.unwrapped.episode_metrics()))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]
    assert runs[2][1]["harvested_energy_j"] < runs[0][1]["harvested_energy_j"]
    config = load_env_config("quarter_car_rsa_v1", {"rsa_preset": inline})
    assert config.rsa_is("vehicle_v1") and not config.rsa_is("vehicle")
    bad = {**inline, "absorber": {**inline["absorber"], "gearbox": 1}}
    with pytest.raises(ValueError, match="gearbox"):
        load_env_config("quarter_car_rsa_v1", {"rsa_preset": bad})
