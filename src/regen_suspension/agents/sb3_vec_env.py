"""A stable-baselines3 ``VecEnv`` over the native batched environment.

It reproduces ``DummyVecEnv``'s semantics: a finished episode is reset in the same step, its
last observation is in ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` is true when it ended by truncation, not termination.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from ..envs.spec import QuarterCarEnvConfig
from ..envs.vector_env import QuarterCarRSAVectorEnv


class QuarterCarSB3VecEnv(VecEnv):
    """``num_envs`` quarter cars stepped by one kernel call, as an SB3 ``VecEnv``."""

    def __init__(
        self,
        num_envs: int,
        config: str | Mapping[str, Any] | QuarterCarEnvConfig | None = None,
        seed: int | None = None,
    ) -> None:
        self.venv = QuarterCarRSAVectorEnv(num_envs, config)
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)  # fmt: skip
        self._seed = seed
        self._actions: np.ndarray | None = None

    def seed(self, seed: int | None = None) -> Sequence[None]:
        self._seed = seed
        return [None] * self.num_envs

    def reset(self) -> np.ndarray:
        obs, _ = self.venv.reset(seed=self._seed)
        self._seed = None  # later resets continue the streams, as DummyVecEnv does
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        done = terminated | truncated
        out = []
        for i in range(self.num_envs):
            info = {key: value[i] for key, value in infos.items() if not key.startswith("_")
                    and key != "final_obs"}  # fmt: skip
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if done[i]:
                info["terminal_observation"] = infos["final_obs"][i]
            out.append(info)
        return obs, rewards.astype(np.float32), done, out

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        return [getattr(self.venv, method_name)(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)
