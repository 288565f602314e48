"""The reward terms as a vector, in MO-Gymnasium's convention: ``step`` returns a float32 array
with one entry per term of :data:`~regen_suspension.envs.spec.REWARD_TERMS` (comfort, energy,
travel, end_stop, road_holding; each as ``info["reward_<term>"]``, unweighted, larger is
better), and the env has a ``reward_space`` (``env.unwrapped.reward_space``, where MO-Gymnasium
and morl-baselines look). MO-Gymnasium's ``LinearReward`` with the spec's weights gives back
the scalar reward (without a preference)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .env import QuarterCarRSAEnv
from .spec import REWARD_TERMS


class QuarterCarRSAMultiObjectiveEnv(QuarterCarRSAEnv):
    """:class:`QuarterCarRSAEnv` with the reward vector (module docstring); ``info`` keeps
    the scalar reward as ``info["scalar_reward"]``."""

    reward_space = gym.spaces.Box(-np.inf, np.inf, (len(REWARD_TERMS),), np.float32)
    reward_dim = len(REWARD_TERMS)

    def step(self, action) -> tuple[Any, np.ndarray, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = super().step(action)
        vector = np.array([info[f"reward_{term}"] for term in REWARD_TERMS], dtype=np.float32)
        return obs, vector, terminated, truncated, {**info, "scalar_reward": reward}
