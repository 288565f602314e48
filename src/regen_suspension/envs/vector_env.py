"""Native batched vector environment over the same batched simulator (``gym.make_vec(...,
vectorization_mode="vector_entry_point")``). Column i equals the single environment seeded
with ``seed + i``. Episodes that end are reset in the same step (``AutoresetMode.SAME_STEP``):
the returned observation starts the next episode and ``infos["final_obs"]`` holds the last one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .env import ACTION_SPACE, observation_space
from .spec import REWARD_TERMS, QuarterCarEnvConfig, load_env_config
from .task import QuarterCarTask


class QuarterCarRSAVectorEnv(VectorEnv):
    """``num_envs`` copies of ``QuarterCarRSA-v0`` advanced by one kernel call per step."""

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.SAME_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        config: str | Mapping[str, Any] | QuarterCarEnvConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError("the vector environment does not render; use the single env")
        self.config = load_env_config(config)
        self.num_envs = num_envs
        self.task = QuarterCarTask(self.config, num_envs)
        self.single_action_space = ACTION_SPACE
        self.single_observation_space = observation_space(self.task)
        self.action_space = batch_space(ACTION_SPACE, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.render_mode = None
        self._started = False

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ):
        if seed is None or isinstance(seed, int | np.integer):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds for {self.num_envs} envs")
        envs = list(range(self.num_envs))
        self.task.reset(envs, seeds, [options] * self.num_envs)
        self._started = True
        return self.task.observe(), {}

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        reward, terms, terminated, truncated, clipped, load = self.task.step(actions)
        obs = self.task.observe()
        infos: dict[str, Any] = {f"reward_{t}": terms[:, k] for k, t in enumerate(REWARD_TERMS)}
        infos["action_clipped"] = clipped
        infos["load_resistance_ohm"] = load
        done = terminated | truncated
        if done.any():
            ended = np.flatnonzero(done)
            infos["final_obs"] = np.array(list(obs), dtype=object)
            infos["_final_obs"] = done.copy()
            self.task.reset(list(ended), [None] * ended.size, [None] * ended.size)
            obs = self.task.observe()
        return obs, reward, terminated, truncated, infos
