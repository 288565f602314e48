"""The single env's fused step (one compiled call: the action map, the car's interval, the
bookkeeping and the observations) against the same step in three calls around
``QuarterCarSimulator.step_trusted``, the path of every batch: bit for bit, over the
observation, reward, termination and action options, autoresets, failures and bad input."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

from regen_suspension.engine.packing import IncompatibleStateError
from regen_suspension.envs.env import QuarterCarRSAEnv
from regen_suspension.envs.task import QuarterCarTask
from regen_suspension.envs.vector_env import QuarterCarRSAVectorEnv
from regen_suspension.rl.checkpoints import CheckpointError, _reading

SOFT_STOPS = {"stiffness_n_per_m": 1e3, "cubic_stiffness_n_per_m3": 0.0,
              "solid_stiffness_n_per_m": 0.0, "damping_n_s_per_m": 0.0}  # fmt: skip
SPECS = {
    "v0": ("quarter_car_rsa_v0", {"episode_duration_s": 2.0}),
    "v1 (top mount: sub-steps)": ("quarter_car_rsa_v1", {"episode_duration_s": 2.0}),
    "every option": ("quarter_car_rsa_v0", {
        "episode_duration_s": 1.5, "road_classes": ["E", "F"], "speed_range_m_s": [15.0, 35.0],
        "action": {"rate_limit_per_s": 40.0, "scale": "log", "min_damping_n_s_per_m": 100.0},
        "observation": {"noise_std": {"deflection_m": 1e-3},
                        "preview_distances_m": [0.5, 4.0], "body_velocity_estimate_hz": 0.3},
        "reward": {"preference": True, "weights": {"road_holding": 0.2}},
        "termination": {"on_end_stop_hit": True},
        "randomize": {"payload_kg": [0.0, 80.0], "tire_stiffness_scale": [0.9, 1.1]},
    }),
    "full state": ("quarter_car_rsa_v1", {
        "episode_duration_s": 1.0,
        "observation": {"mode": "full_state", "body_velocity_estimate_hz": None,
                        "preview_distances_m": [2.0]},
    }),
    "failing car": ("quarter_car_rsa_v0", {
        "episode_duration_s": 3.0, "road_classes": ["H"], "speed_range_m_s": [20.0, 20.0],
        "vehicle": {"end_stops": SOFT_STOPS},
    }),
}  # fmt: skip


def _run(spec, fused, steps=450, seed=7):
    """The env's outputs over ``steps`` random actions with resets, then its simulator's
    and task's state: every array of their packs but the kernel's scratch rows."""
    config, overrides = spec
    env = QuarterCarRSAEnv(config, overrides=overrides)
    env.task.fused_step = fused
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for _ in range(steps):
        result = env.step(rng.uniform(-1.3, 1.3, (1,)).astype(np.float32))
        out.append(result)
        if result[2] or result[3]:
            out.append(env.reset())
    views = {**env.task.sim._pack.views, **env.task._pack.views}
    out.append({k: v for k, v in views.items() if k not in ("work", "iwork")})
    return out


def _same(a, b):
    """Exactly equal, NaN where NaN, through tuples, dicts and arrays."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray | float):
        return np.array_equal(a, b, equal_nan=True) and np.asarray(a).dtype == np.asarray(b).dtype
    return a == b


@pytest.mark.parametrize("name", SPECS)
def test_the_fused_step_is_the_three_call_step_bit_for_bit(name):
    fused, split = _run(SPECS[name], True), _run(SPECS[name], False)
    assert _same(fused, split)
    ends = sum(1 for r in fused if len(r) == 5 and (r[2] or r[3]))
    assert ends >= 1  # the episodes ended and restarted within the run
    if name == "failing car":
        assert any("failure" in r[4] for r in fused if len(r) == 5)


def test_a_bad_action_changes_nothing_on_either_path():
    spec = SPECS["v0"]
    envs = []
    for fused in (True, False):
        env = QuarterCarRSAEnv(spec[0], overrides=spec[1])
        env.task.fused_step = fused
        env.reset(seed=3)
        env.step(np.array([0.4], np.float32))
        with pytest.raises(ValueError, match="action must be finite"):
            env.step(np.array([np.nan], np.float32))
        envs.append(env)
    first, second = (env.step(np.array([0.4], np.float32)) for env in envs)
    assert _same(first, second)
    reference = QuarterCarRSAEnv(spec[0], overrides=spec[1])
    reference.reset(seed=3)
    reference.step(np.array([0.4], np.float32))
    assert _same(reference.step(np.array([0.4], np.float32)), first)


def test_running_off_the_road_raises_on_either_path_at_the_same_step():
    config, overrides = SPECS["v0"]
    counts = []
    for fused in (True, False):
        task = QuarterCarTask(QuarterCarRSAEnv(config, overrides=overrides).config, 1)
        task.fused_step = fused
        task.reset([0], [5], [None])
        steps = 0
        with pytest.raises(ValueError, match="runs off its road"):
            for _ in range(3 * task.config.episode_steps):  # the road: a period over the episode
                task.step(np.zeros(1))
                steps += 1
        counts.append(steps)
        assert task.sim.time == pytest.approx(steps * 0.01)  # the failed step advanced nothing
    assert counts[0] == counts[1] > task.config.episode_steps


def test_the_fused_step_is_for_one_env():
    venv = QuarterCarRSAVectorEnv(2, config={"episode_duration_s": 1.0})
    assert not venv.task.fused_step
    with pytest.raises(ValueError, match="single env"):
        venv.task.fused_step = True


def test_a_pickled_env_keeps_its_packs_connected():
    """The simulator's and the task's arrays are views of their packs; pickle copies views
    apart, so both re-take them: a clone that lost them would step on stale copies."""
    observation = {"noise_std": {"deflection_m": 1e-3}, "preview_distances_m": [1.0],
                   "body_velocity_estimate_hz": 0.3}  # fmt: skip
    env = QuarterCarRSAEnv(overrides={"episode_duration_s": 2.0, "observation": observation})
    env.reset(seed=2)
    for _ in range(30):
        env.step(np.array([0.2], np.float32))
    clone = pickle.loads(pickle.dumps(env))
    sim = clone.task.sim
    assert np.shares_memory(sim.y, sim.packed()[0]) and np.shares_memory(
        sim.status, sim.packed()[1]
    )
    assert np.shares_memory(clone.task.steps, clone.task._pack.int_buffer)
    for _ in range(60):
        action = np.array([-0.6], np.float32)
        assert _same(env.step(action), clone.step(action))


@pytest.mark.parametrize("dtype", [np.float16, np.int64, np.bool_, np.complex64])
def test_either_path_reads_an_action_of_any_dtype_alike(dtype):
    """The fused step reads a float array by ``.item()``; other dtypes take numpy's
    conversion to float64, as the batch's path does (a complex one with numpy's warning)."""
    steps = []
    for fused in (True, False):
        env = QuarterCarRSAEnv(*SPECS["v0"][:1], overrides=SPECS["v0"][1])
        env.task.fused_step = fused
        env.reset(seed=4)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            steps.append(env.step(np.array([1], dtype=dtype)))
        steps.append([w.category for w in caught])
    assert _same(steps[0], steps[2]) and steps[1] == steps[3]


def test_a_state_pickled_before_the_packs_is_refused_clearly(tmp_path):
    env = QuarterCarRSAEnv(*SPECS["v0"][:1], overrides=SPECS["v0"][1])
    env.reset(seed=0)
    for owner in (env.task, env.task.sim):
        state = owner.__getstate__()
        del state["_pack"]  # as the code before the packs pickled it
        with pytest.raises(IncompatibleStateError, match="earlier regen-suspension"):
            type(owner).__new__(type(owner)).__setstate__(state)
    # a training checkpoint holding one says so, instead of blaming the file
    expected = pytest.raises(CheckpointError, match=r"written by other code.*train anew")
    with expected, _reading(None, 1000, None, tmp_path / "checkpoint.pkl"):
        raise IncompatibleStateError("a QuarterCarTask pickled by an earlier version")
