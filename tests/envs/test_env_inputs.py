"""The environment's inputs: an inductive RSA over the whole action range up to open circuit, the
reset speed against the speed envelope, a config given as a YAML path."""

from __future__ import annotations

import numpy as np
import pytest

from regen_suspension.designs import presets
from regen_suspension.envs.env import QuarterCarRSAEnv

SHORT = {"episode_duration_s": 1.0}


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
