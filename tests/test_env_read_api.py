"""The simulator's read API for the environments (kernel_view and the per-car readings), the
environment layer's use of it, an inductive RSA at open circuit, and the reset and config
inputs of the environment."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import regen_suspension
from regen_suspension.designs import presets
from regen_suspension.engine.layout import S_TIME, SENSOR_NAMES, ZS, ZU
from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.envs.spec import QuarterCarEnvConfig
from regen_suspension.envs.task import QuarterCarTask
from regen_suspension.models.road import IsoRoad
from regen_suspension.simulation.simulator import QuarterCarSimulator

SHORT = {"episode_duration_s": 1.0}


def _simulator(speeds=(20.0, 35.0), starts=(0.0, 10.0), length=120.0):
    rsa = presets.vehicle_scale_rsa()
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    roads = [
        IsoRoad(road_class="D").profile(length, np.random.default_rng(seed))
        for seed in range(len(speeds))
    ]
    sim.reset(roads, np.array(speeds), np.array(starts))
    lead_in = sim.config.lead_in_s
    driven = zip(roads, starts, speeds, strict=True)
    return sim, [r.blended_in(x0, v * lead_in) for r, x0, v in driven]


def test_per_car_readings_against_the_roads_and_the_clock():
    sim, roads = _simulator()
    dt = sim.config.control_interval_s
    behind = sim.road_ahead_m(0, [-5.0, 0.0, 2.0])  # at the start: behind is the road's start
    assert np.array_equal(behind, roads[0].elevation_at([0.0, 0.0, 2.0]))
    assert np.array_equal(sim.road_ahead_m(1, [-5.0]), roads[1].elevation_at([5.0]))
    steps = 40
    for _ in range(steps):
        sim.step(0.3)
    for car, (speed, start) in enumerate([(20.0, 0.0), (35.0, 10.0)]):
        assert sim.car_time_s(car) == pytest.approx(steps * dt, rel=1e-12)
        assert sim.car_speed_m_s(car) == speed
        here = start + speed * steps * dt
        assert sim.car_position_m(car) == pytest.approx(here, rel=1e-12)
        offsets = np.array([-3.0, 0.0, 0.7, 12.5])
        expected = roads[car].elevation_at(here + offsets)
        assert np.allclose(sim.road_ahead_m(car, offsets), expected, rtol=0, atol=1e-15)
        # the sensors by name: the road under the tyre, the deflection of the state
        readings = sim.sensor_readings(car)
        assert tuple(readings) == SENSOR_NAMES
        assert readings["road_m"] == pytest.approx(expected[1], abs=1e-15)
        state = sim.car_state(car)
        deflection = state["body_m"] - state["wheel_m"]
        assert sim.sensor(car, "deflection_m") == pytest.approx(deflection, rel=1e-12)
        mr = sim.installation.motion_ratio
        assert readings["stroke_m"] == pytest.approx(mr * deflection, rel=1e-12)
    end = roads[0].length_m
    far = sim.road_ahead_m(0, [1e4])  # past the road's end: its end
    assert far[0] == pytest.approx(roads[0].elevation_at([end])[0], abs=1e-15)


def test_kernel_view_is_live_frozen_and_replaced_by_a_reset():
    sim, _ = _simulator()
    view = sim.kernel_view()
    before = view.car_time_s.copy(), view.stats.copy()
    sim.step(0.3)
    assert np.all(view.car_time_s == before[0] + sim.config.control_interval_s)  # live
    assert view.stats[:, S_TIME] == pytest.approx(before[1][:, S_TIME] + 0.01, rel=1e-14)
    assert np.array_equal(view.state[:, ZS] - view.state[:, ZU], view.sensors[:, 2])
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.state = np.zeros(1)
    longer = IsoRoad(road_class="A").profile(400.0, np.random.default_rng(9))
    sim.reset_cars([1], [longer], 30.0)
    fresh = sim.kernel_view()
    assert fresh.road_m.shape[1] > view.road_m.shape[1]  # the road array was replaced
    driven = longer.blended_in(0.0, 30.0 * sim.config.lead_in_s)
    assert np.array_equal(fresh.road_m[1, : longer.elevation_m.size], driven.elevation_m)


def test_read_api_errors():
    rsa = presets.vehicle_scale_rsa()
    sim = QuarterCarSimulator(rsa.absorber, installation=rsa.installation)
    with pytest.raises(RuntimeError, match="call reset"):
        sim.kernel_view()
    with pytest.raises(RuntimeError, match="call reset"):
        sim.car_time_s(0)
    sim, _ = _simulator()
    with pytest.raises(IndexError, match=r"car 2: the batch has cars 0\.\.1"):
        sim.car_position_m(2)
    with pytest.raises(IndexError, match="car -1"):
        sim.sensor_readings(-1)
    with pytest.raises(ValueError, match="unknown sensor 'stroke'; valid: body_accel_m_s2"):
        sim.sensor(0, "stroke")
    with pytest.raises(ValueError, match="offsets_m must be finite"):
        sim.road_ahead_m(0, [np.nan])


def test_the_task_follows_a_replaced_road_array():
    """A restart onto a longer road replaces the simulator's road array: the observation's
    road preview must read the new road."""
    config = QuarterCarEnvConfig(**SHORT, observation={"preview_distances_m": [5.0]})
    task = QuarterCarTask(config, 2)
    task.reset([0, 1], [0, 1], [None, None])
    task.step(np.zeros(2))
    task.reset([1], [7], [{"speed": 60.0}])  # a three times longer road
    obs = task.observe()
    sim = task.sim
    preview = sim.road_ahead_m(1, [5.0])[0] - sim.sensor(1, "road_m")
    assert obs[1, 7] == np.float32(preview)
    assert task.speed_m_s[1] == 60.0 and task.episode_time_s[1] == 0.0


def test_the_env_layer_reads_the_simulator_only_through_its_api():
    """No module of envs/ or agents/ reads the simulator's own arrays (y, stats, sensors,
    road, ...): only its methods and the read API."""
    public = {
        "reset", "reset_cars", "step", "step_trusted", "run", "restart_statistics", "sums",
        "failure_reason", "kernel_view", "packed", "raise_off_road",
        "car_time_s", "car_speed_m_s", "car_position_m", "road_ahead_m", "sensor",
        "sensor_readings", "car_state",
    }  # fmt: skip
    package = Path(regen_suspension.__file__).parent
    used = {}
    for folder in ("envs", "agents"):
        for path in (package / folder).glob("*.py"):
            for name in re.findall(r"\bsim\.(\w+)", path.read_text()):
                used.setdefault(name, set()).add(path.name)
    assert used, "the pattern finds the simulator's uses"
    private = {name: files for name, files in used.items() if name not in public}
    assert not private, private
    for path in (package / "envs").glob("*.py"):
        assert "simulation.simulator import (" not in path.read_text(), path.name  # layout


def _inductive():
    preset = presets.vehicle_scale_rsa()
    machine = preset.absorber.generator.model_copy(update={"inductance_h": 2e-3})
    absorber = preset.absorber.model_copy(update={"generator": machine})
    return presets.RsaPreset(
        absorber, preset.installation, preset.nominal_load_resistance_ohm, "inductive"
    )


def test_an_inductive_rsa_runs_at_open_circuit_and_bang_bang(monkeypatch):
    """The simulator integrates the armature current exactly (stable up to open circuit), so
    the action range may reach open circuit with inductance."""
    monkeypatch.setitem(presets.RSA_PRESETS, "vehicle", _inductive)
    env = QuarterCarRSAEnv({**SHORT, "road_classes": ["D"], "speed_range_m_s": [30.0, 30.0]})
    assert env.task.damping_range[0] == 0.0
    env.reset(seed=0)
    currents = []
    for k in range(100):
        action = -1.0 if k < 30 else (1.0 if (k // 3) % 2 else -1.0)  # open, then bang-bang
        obs, reward, terminated, _, info = env.step(np.array([action], np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward) and not terminated
        assert all(np.isfinite(v) for key, v in info.items() if key.startswith("reward_"))
        assert info["load_resistance_ohm"] == (np.inf if action < 0 else 0.0)
        currents.append(obs[4])
    currents = np.array(currents)
    assert np.all(currents[:30] == 0.0)  # open circuit: no current, exactly
    assert np.max(np.abs(currents)) > 50.0  # short circuit: the machine works
    metrics = env.episode_metrics()
    assert all(np.isfinite(v) for v in metrics.values()), metrics
    assert abs(metrics["energy_balance_error"]) < 1.5e-4  # achieved 5.2e-5
    assert metrics["harvested_energy_j"] > 0


def test_reset_speed_is_checked_against_the_speed_envelope():
    env = QuarterCarRSAEnv(SHORT)
    env.reset(seed=0)
    env.step(np.array([0.0], np.float32))
    time_before = env.task.episode_time_s[0]
    for speed, match in (
        (100.0, r"reset option speed=100\.0 m/s is outside 0\.5\.\.70 m/s \(1\.8-252 km/h"),
        (0.1, r"reset option speed=0\.1 m/s is outside 0\.5\.\.70 m/s"),
        (float("nan"), r"reset option speed=nan m/s is outside"),
        (True, r"reset option speed must be a number \(m/s\); got True"),
        ("20", r"reset option speed must be a number \(m/s\); got '20'"),
    ):
        with pytest.raises(ValueError, match=match):
            env.reset(options={"speed": speed})
    assert env.task.episode_time_s[0] == time_before  # nothing changed
    _, info = env.reset(options={"speed": np.float32(70.0)})
    assert info["speed_m_s"] == 70.0


def test_config_may_be_a_path_to_a_yaml_spec(tmp_path):
    spec = tmp_path / "short.yaml"
    spec.write_text("episode_duration_s: 1.0\nroad_classes: [B]\n")
    for config in (spec, str(spec)):
        env = QuarterCarRSAEnv(config)
        assert env.config.episode_duration_s == 1.0 and env.config.road_classes == ("B",)
    assert "a path to a YAML spec file" in QuarterCarRSAEnv.__doc__
