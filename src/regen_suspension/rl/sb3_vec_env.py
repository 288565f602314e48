"""A stable-baselines3 ``VecEnv`` over the native batched environment.

It reproduces ``DummyVecEnv`` over the single env, bit for bit: a finished episode is reset in
the same step (the native env's ``AutoresetMode.SAME_STEP``); ``infos[i]`` is the single env's
step info, with ``terminal_observation`` and ``episode_metrics`` (the ISO 2631-1, travel and
energy metrics of the finished episode, as Monitor's ``episode``) when episode ``i`` ended,
``failure`` when its car failed, and ``TimeLimit.truncated`` true when it ended by
truncation, not termination; ``reset_infos[i]`` is the single env's reset info. ``seed()``
and ``set_options()`` (one dict, or a list of one dict per env) apply to the next ``reset()``
only, as in SB3; autoresets use neither.

The envs are the columns of one batch, so attributes are read per column
(:class:`EnvColumn`): ``get_attr``/``env_method`` with ``indices`` answer what env ``i`` of a
``DummyVecEnv`` would (``config``, ``observation_space``, ``action_space``, ``render_mode``,
``episode_metrics()``), plus the column's episode: ``road_class``, ``speed_m_s``,
``preference``, ``episode_time_s``, ``elapsed_steps``. None of these can be set (they are
shared by the batch or drawn per episode: pin those with ``set_options``); ``set_attr`` of
any other name stores a user attribute on the columns given.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from ..envs.spec import QuarterCarEnvConfig
from ..envs.vector_env import QuarterCarRSAVectorEnv


class EnvColumn:
    """Column ``index`` of the batch, seen as the single environment ``index`` of a
    ``DummyVecEnv``: the attributes and methods that mean something for one column."""

    #: the same object for every column, fixed when the batch is built
    SHARED = ("config", "observation_space", "action_space", "render_mode")
    #: drawn per episode, or pinned by reset options
    PER_EPISODE = ("road_class", "speed_m_s", "preference")
    #: the simulation's own state
    STATE = ("episode_time_s", "elapsed_steps")
    METHODS = ("episode_metrics",)

    def __init__(self, venv: QuarterCarRSAVectorEnv, index: int, user: dict[str, Any]):
        self._venv, self._index, self._user = venv, index, user

    def get(self, name: str) -> Any:
        venv, i = self._venv, self._index
        shared: dict[str, Callable[[], Any]] = {
            "config": lambda: venv.config,
            "observation_space": lambda: venv.single_observation_space,
            "action_space": lambda: venv.single_action_space,
            "render_mode": lambda: None,
        }
        if name in shared:
            return shared[name]()
        if name in self.PER_EPISODE + self.STATE + self.METHODS:
            if not venv._started:
                raise RuntimeError(f"{name!r} of env {i}: call reset() first")
            task = venv.task
            return {
                "road_class": lambda: task.road_class[i],
                "speed_m_s": lambda: float(task.speed_m_s[i]),
                "preference": lambda: float(task.preference[i]),
                "episode_time_s": lambda: float(task.episode_time_s[i]),
                "elapsed_steps": lambda: int(task.steps[i]),
                "episode_metrics": lambda: partial(venv.episode_metrics, i),
            }[name]()
        if name in self._user:
            return self._user[name]
        raise AttributeError(
            f"env {i} has no attribute {name!r}; the columns of the batch have "
            f"{', '.join(self.SHARED + self.PER_EPISODE + self.STATE)}, the method "
            f"{', '.join(self.METHODS)}(), and the attributes set with set_attr"
        )

    def set(self, name: str, value: Any) -> None:
        if name in self.SHARED:
            why = "it is shared by every env of the batch and fixed when the batch is built"
        elif name in self.PER_EPISODE:
            why = (
                "it is drawn per episode; pin it for the next reset with set_options (reset "
                "options road_class, speed, road_seed, preference; one dict per env)"
            )
        elif name in self.STATE + self.METHODS:
            why = "it is the simulation's state"
        else:
            self._user[name] = value
            return
        raise AttributeError(f"cannot set {name!r} of env {self._index}: {why}")


class QuarterCarSB3VecEnv(VecEnv):
    """``num_envs`` quarter cars stepped by one kernel call, as an SB3 ``VecEnv``."""

    def __init__(
        self,
        num_envs: int,
        config: str | Mapping[str, Any] | QuarterCarEnvConfig | None = None,
        seed: int | None = None,
    ) -> None:
        self.venv = QuarterCarRSAVectorEnv(num_envs, config, autoreset_mode=AutoresetMode.SAME_STEP)
        self._user_attrs: list[dict[str, Any]] = [{} for _ in range(num_envs)]
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)  # fmt: skip
        if seed is not None:
            self.seed(seed)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        options = [opts or None for opts in self._options]
        obs, infos = self.venv.reset(seed=list(self._seeds), options=options)
        self.reset_infos = unbatch_infos(infos, self.num_envs)
        self._reset_seeds()  # seeds and options are used once, as in DummyVecEnv
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        done = terminated | truncated
        out = unbatch_infos(infos, self.num_envs)
        if done.any():  # their top-level info is the reset info; the step's is final_info
            finals = unbatch_infos(infos["final_info"], self.num_envs)
            for i in np.flatnonzero(done):
                self.reset_infos[i] = out[i]
                out[i] = finals[i]
                out[i]["terminal_observation"] = infos["final_obs"][i]
        for info, cut in zip(out, (truncated & ~terminated).tolist(), strict=True):
            info["TimeLimit.truncated"] = cut
        return obs, rewards.astype(np.float32), done, out

    def close(self) -> None:
        self.venv.close()

    def column(self, index: int) -> EnvColumn:
        """Env ``index`` of the batch (see :class:`EnvColumn`)."""
        return EnvColumn(self.venv, index, self._user_attrs[index])

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [self.column(i).get(attr_name) for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        columns = [self.column(i) for i in self._indices(indices)]
        for column in columns:  # all or none: a refused name fails on the first column
            column.set(attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        return [
            self.column(i).get(method_name)(*method_args, **method_kwargs)
            for i in self._indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        picked = [indices] if isinstance(indices, int | np.integer) else list(indices)
        for i in picked:
            if not (isinstance(i, int | np.integer) and 0 <= i < self.num_envs):
                raise IndexError(f"env index {i!r} out of range for {self.num_envs} envs")
        return [int(i) for i in picked]


def unbatch_infos(
    infos: Mapping[str, Any], num_envs: int, skip: Sequence[str] = ("final_obs", "final_info")
) -> list[dict[str, Any]]:
    """Per-env info dicts from Gymnasium's vector infos (a dict of arrays with ``_key`` masks,
    nested for dict values): what each single env returned, in Python types."""
    entries = []  # (key, per-env items, per-env presence or None: everywhere), in key order
    for key, value in infos.items():
        if key.startswith("_") or key in skip:
            continue
        present = infos[f"_{key}"]
        items = unbatch_infos(value, num_envs, ()) if isinstance(value, Mapping) else value.tolist()
        entries.append((key, items, None if present.all() else present.tolist()))
    if all(present is None for _, _, present in entries):  # every step: a row a dict at once
        keys = [key for key, _, _ in entries]
        columns = [items for _, items, _ in entries]
        return [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)] if keys \
            else [{} for _ in range(num_envs)]  # fmt: skip
    out: list[dict[str, Any]] = [{} for _ in range(num_envs)]
    for key, items, present in entries:
        for env, (info, item) in enumerate(zip(out, items, strict=True)):
            if present is None or present[env]:
                info[key] = item
    return out
