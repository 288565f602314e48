"""The SB3 VecEnv adapter against DummyVecEnv of single environments, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from regen_suspension.designs import presets
from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.models.quarter_car import EndStops, QuarterCar
from regen_suspension.rl.sb3_vec_env import QuarterCarSB3VecEnv

SHORT = {"episode_duration_s": 1.0}
#: episodes ending at different steps: end-stop terminations on rough roads, truncations
MIXED = {**SHORT, "road_classes": ["C", "F"], "termination": {"on_end_stop_hit": True}}
SOFT_STOPS = QuarterCar(
    end_stops=EndStops(stiffness_n_per_m=1e3, cubic_stiffness_n_per_m3=0.0,
                       solid_stiffness_n_per_m=0.0, damping_n_s_per_m=0.0)
)  # fmt: skip


def same(a, b) -> bool:
    """Equal info values: dicts recursively, arrays with their dtype, scalars with their type."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    return type(a) is type(b) and a == b


def pair(n, config, seed):
    ours = QuarterCarSB3VecEnv(n, config, seed=seed)
    reference = DummyVecEnv([lambda: QuarterCarRSAEnv(config) for _ in range(n)])
    reference.seed(seed)
    return ours, reference


def step_both(ours, reference, actions):
    """Step both; return the number of episodes that ended, by kind."""
    ends = {"terminated": 0, "truncated": 0, "failed": 0}
    for k, action in enumerate(actions):
        ours.step_async(action)
        reference.step_async(action)
        o1, r1, d1, i1 = ours.step_wait()
        o2, r2, d2, i2 = reference.step_wait()
        assert same(o1, o2) and same(r1, r2) and same(d1, d2), k
        assert all(same(a, b) for a, b in zip(i1, i2, strict=True)), (k, i1, i2)
        resets = zip(ours.reset_infos, reference.reset_infos, strict=True)
        assert all(same(a, b) for a, b in resets), k
        for info in i1:
            if "terminal_observation" in info:
                assert "episode_metrics" in info
                kind = "truncated" if info["TimeLimit.truncated"] else "terminated"
                ends["failed" if "failure" in info else kind] += 1
            else:
                assert "episode_metrics" not in info and not info["TimeLimit.truncated"]
    return ends


def test_adapter_reproduces_dummy_vec_env():
    """Observations, rewards, dones, every info (terminal observation, TimeLimit.truncated,
    episode metrics, reward terms) and the reset infos through many autoresets."""
    n, steps = 4, 150
    actions = np.random.default_rng(0).uniform(-1.2, 1.2, (steps, n, 1)).astype(np.float32)
    ours, reference = pair(n, MIXED, 5)
    assert same(ours.reset(), reference.reset())
    assert all(same(a, b) for a, b in zip(ours.reset_infos, reference.reset_infos, strict=True))
    ends = step_both(ours, reference, actions)
    assert ends["terminated"] >= 2 and ends["truncated"] >= 2, ends
    assert ours.env_is_wrapped(object) == [False] * n


def test_failed_cars_are_reported_as_dummy_vec_env_reports_them(monkeypatch):
    monkeypatch.setitem(presets.VEHICLES, "passenger", SOFT_STOPS)
    n, steps = 3, 120
    actions = np.random.default_rng(1).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    ours, reference = pair(n, {**SHORT, "road_classes": ["B", "H"]}, 2)
    assert same(ours.reset(), reference.reset())
    ends = step_both(ours, reference, actions)
    assert ends["failed"] >= 2 and ends["truncated"] >= 1, ends


def test_set_options_pins_per_env_roads_for_the_next_reset_only():
    n, steps = 3, 120
    actions = np.random.default_rng(2).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    ours, reference = pair(n, {**SHORT, "road_classes": ["A", "B"]}, 9)
    options = [{"road_seed": 40 + i, "road_class": "CDE"[i]} for i in range(n)]
    for vec in (ours, reference):
        vec.set_options(options)
    assert same(ours.reset(), reference.reset())
    assert ours.get_attr("road_class") == ["C", "D", "E"]
    assert ours.reset_infos == reference.reset_infos
    step_both(ours, reference, actions)  # the autoresets use no options
    assert ours.get_attr("road_class") != ["C", "D", "E"]
    assert same(ours.reset(), reference.reset())  # neither does the next reset
    shared = {"road_seed": 3, "speed": 12.0}  # one dict for every env
    for vec in (ours, reference):
        vec.set_options(shared)
    assert same(ours.reset(), reference.reset())
    assert ours.get_attr("speed_m_s") == [12.0] * n
    step_both(ours, reference, actions[:10])


def test_attributes_and_methods_are_per_index():
    n = 4
    ours, reference = pair(n, SHORT, 0)
    ours.reset()
    reference.reset()
    actions = np.random.default_rng(3).uniform(-1, 1, (20, n, 1)).astype(np.float32)
    step_both(ours, reference, actions)
    for indices in (None, 2, [1, 3], np.array([0, 2])):
        got = ours.env_method("episode_metrics", indices=indices)
        assert got == reference.env_method("episode_metrics", indices=indices)
        for name in ("config", "observation_space", "action_space", "render_mode"):
            assert ours.get_attr(name, indices) == reference.get_attr(name, indices), name
    metrics = ours.env_method("episode_metrics", indices=[1, 3])
    assert metrics[0] != metrics[1]  # each index its own column
    assert ours.get_attr("episode_time_s", [0]) == [pytest.approx(0.2)]
    assert ours.get_attr("elapsed_steps", 3) == [20]
    assert ours.has_attr("road_class") and not ours.has_attr("nope")
    with pytest.raises(AttributeError, match="set_options"):
        ours.set_attr("road_class", "E", indices=[1])
    with pytest.raises(AttributeError, match="shared by every env"):
        ours.set_attr("config", None)
    with pytest.raises(AttributeError, match="simulation's state"):
        ours.set_attr("episode_time_s", 0.0, indices=0)
    ours.set_attr("tag", "left", indices=[0, 2])  # a user attribute, per index
    ours.set_attr("tag", "right", indices=1)
    assert ours.get_attr("tag", [0, 1, 2]) == ["left", "right", "left"]
    with pytest.raises(AttributeError, match="env 3 has no attribute 'tag'"):
        ours.get_attr("tag")
    with pytest.raises(IndexError, match="env index 4 out of range"):
        ours.get_attr("config", [4])
    with pytest.raises(AttributeError, match="no attribute 'reset_everything'"):
        ours.env_method("reset_everything", indices=0)
