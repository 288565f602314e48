"""The SB3 VecEnv adapter against DummyVecEnv of single environments."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from regen_suspension.agents.sb3_vec_env import QuarterCarSB3VecEnv
from regen_suspension.envs.env import QuarterCarRSAEnv

SHORT = {"episode_duration_s": 0.5}


def test_adapter_reproduces_dummy_vec_env():
    n, steps = 4, 120  # 50 steps per episode: two autoresets
    actions = np.random.default_rng(0).uniform(-1.2, 1.2, (steps, n, 1)).astype(np.float32)
    ours = QuarterCarSB3VecEnv(n, SHORT, seed=5)
    reference = DummyVecEnv([lambda: QuarterCarRSAEnv(SHORT) for _ in range(n)])
    reference.seed(5)
    assert np.array_equal(ours.reset(), reference.reset())
    ends = 0
    for k in range(steps):
        ours.step_async(actions[k])
        reference.step_async(actions[k])
        o1, r1, d1, i1 = ours.step_wait()
        o2, r2, d2, i2 = reference.step_wait()
        assert np.array_equal(o1, o2), k
        assert np.array_equal(r1, r2) and np.array_equal(d1, d2)
        for a, b in zip(i1, i2, strict=True):
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            assert ("terminal_observation" in a) == ("terminal_observation" in b)
            if "terminal_observation" in a:
                assert np.array_equal(a["terminal_observation"], b["terminal_observation"])
                assert a["TimeLimit.truncated"]  # the fixed duration truncates
                ends += 1
            assert a["reward_comfort"] == b["reward_comfort"]
    assert ends == 2 * n
    assert ours.env_is_wrapped(object) == [False] * n
