"""Native batched vector environment over the same batched simulator (``gym.make_vec(...,
vectorization_mode="vector_entry_point")``). Column i equals the single environment seeded
with ``seed + i``, and the whole batch equals Gymnasium's ``SyncVectorEnv`` of single
environments with the same seeds, options and autoreset mode, infos included, bit for bit.

**Autoreset.** The default is Gymnasium's ``AutoresetMode.NEXT_STEP``: the step that ends an
episode (terminated or truncated) returns its last observation; the next ``step`` restarts
that column, ignores its action and returns the new episode's first observation with reward
0, terminated and truncated false, and the reset info in place of the step info. Gymnasium's
vector wrappers (``NormalizeObservation``, ``TransformObservation``, ``NormalizeReward``,
``RecordEpisodeStatistics``, ...) expect this mode. ``autoreset_mode=AutoresetMode.SAME_STEP``
restarts the column inside the ending step: the returned observation starts the new episode,
``infos["final_obs"]`` and ``infos["final_info"]`` hold the last observation and the info of
the ending step. It stays because it is stable-baselines3's convention, on which the SB3
adapter runs: every step is then a transition, with no reset step to mask out. Gymnasium's
observation wrappers refuse it.

**Infos** follow Gymnasium's vector convention: a dict of arrays, each key ``k`` with a
boolean mask ``infos["_k"]`` of the columns that have it (zero or None elsewhere). Each
stepped column has ``reward_<term>``, ``action_clipped``, ``load_resistance_ohm`` and
``episode_time_s``; each restarted column (and every column after ``reset``) has
``road_class``, ``speed_m_s`` and ``preference``. The metrics of a finished episode are in
the infos of the step that ends it: ``infos["episode_metrics"]``, a dict of arrays (with
masks) of the single env's ``episode_metrics()``, and ``infos["_episode_metrics"]`` marks the
columns that ended (SAME_STEP: under ``infos["final_info"]``). :meth:`episode_metrics` gives
them too until the column restarts. A column whose car fails (its stroke reaches the end of
the mechanism, or its state turns non-finite) is terminated with the reason and its episode
time in ``infos["failure"]``; the other columns step on unaffected.

**Reset options**: ``reset(options=...)`` takes one dict for every column, a sequence of
``num_envs`` dicts (or None), or a dict whose values are single values or lists/arrays of
``num_envs`` values, one per column: ``{"road_seed": np.arange(n), "road_class": "C"}`` pins
each column to its own road. An autoreset uses no options.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .env import ACTION_SPACE, observation_space
from .spec import REWARD_TERMS, QuarterCarEnvConfig, load_env_config
from .task import QuarterCarTask

#: keys of the info of a step, in the single env's order
STEP_INFO_KEYS = (
    *(f"reward_{term}" for term in REWARD_TERMS),
    "action_clipped",
    "load_resistance_ohm",
    "episode_time_s",
)
AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


class QuarterCarRSAVectorEnv(VectorEnv):
    """``num_envs`` copies of ``QuarterCarRSA-v0`` (or ``-v1``: the config and overrides are
    the single env's) advanced by one kernel call per step."""

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        config: str | os.PathLike | Mapping[str, Any] | QuarterCarEnvConfig | None = None,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        overrides: Mapping[str, Any] | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError("the vector environment does not render; use the single env")
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.config = load_env_config(config, overrides)
        self.num_envs = num_envs
        self.task = QuarterCarTask(self.config, num_envs)
        self.single_action_space = ACTION_SPACE
        self.single_observation_space = observation_space(self.task)
        self.action_space = batch_space(ACTION_SPACE, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.render_mode = None
        self._started = False
        self._restart = np.zeros(num_envs, dtype=bool)  # NEXT_STEP: columns to restart

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: Mapping[str, Any] | Sequence[Mapping[str, Any] | None] | None = None,
    ):
        if seed is None or isinstance(seed, int | np.integer):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds for {self.num_envs} envs")
        envs = list(range(self.num_envs))
        self.task.reset(envs, seeds, column_options(options, self.num_envs))
        self._started = True
        self._restart[:] = False
        return self.task.observe(), self._add_reset_info({}, np.ones(self.num_envs, bool))

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            return self._step_same_step(actions)
        restart = self._restart
        restarting = bool(restart.any())
        if restarting:  # their actions are ignored: they may even be NaN
            actions = np.array(actions, dtype=np.float64).reshape(self.num_envs)
            actions[restart] = 0.0
        # The restarting columns are advanced too (one wasted interval on their old road, or
        # none for a frozen car) and then reset, so that the kernel call stays one for all.
        reward, terms, terminated, truncated, clipped, load = self.task.step(actions, copy=False)
        reward, terminated, truncated = reward.copy(), terminated.copy(), truncated.copy()
        if restarting:
            ended = np.flatnonzero(restart).tolist()
            self.task.reset(ended, [None] * len(ended), [None] * len(ended))
            reward[restart] = 0.0
            terminated[restart] = False
            truncated[restart] = False
        obs = self.task.observe()
        infos = self._step_info(terms, clipped, load, ~restart if restarting else None)
        done = terminated | truncated
        if done.any():
            self._add_end_info(infos, done)
        if restarting:
            self._add_reset_info(infos, restart)
        self._restart = done
        return obs, reward, terminated, truncated, infos

    def _step_same_step(self, actions):
        reward, terms, terminated, truncated, clipped, load = self.task.step(actions, copy=False)
        reward, terminated, truncated = reward.copy(), terminated.copy(), truncated.copy()
        obs = self.task.observe()
        done = terminated | truncated
        if not done.any():
            return obs, reward, terminated, truncated, self._step_info(terms, clipped, load, None)
        final_info = self._step_info(terms, clipped, load, done)
        self._add_end_info(final_info, done)
        infos = self._step_info(terms, clipped, load, ~done)
        ended = np.flatnonzero(done).tolist()
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in ended:
            final_obs[i] = obs[i].copy()  # obs[i] is overwritten by the restart
        infos.update(final_obs=final_obs, _final_obs=done.copy())
        infos.update(final_info=final_info, _final_info=done.copy())
        self.task.reset(ended, [None] * len(ended), [None] * len(ended))
        obs[ended] = self.task.observe(ended)
        self._add_reset_info(infos, done)
        return obs, reward, terminated, truncated, infos

    def episode_metrics(self, env: int) -> dict[str, float]:
        """Benchmark metrics of column ``env``'s current episode (the single env's
        ``episode_metrics()``); with NEXT_STEP, those of the finished episode until the
        column restarts."""
        if not 0 <= env < self.num_envs:
            raise IndexError(f"env {env} out of range for {self.num_envs} envs")
        return self.task.episode_metrics(env)

    # -- infos --------------------------------------------------------------------------------
    def _step_info(self, terms, clipped, load, rows: np.ndarray | None) -> dict[str, Any]:
        """The step infos of the columns ``rows`` (mask; None: all), one fresh array per key
        (rows of one allocation: this runs every step)."""
        n = self.num_envs
        if rows is not None and not rows.any():
            return {}
        rewards = terms.T.copy()
        values = [*rewards, clipped.copy(), load.copy(), self.task.episode_time_s.copy()]
        if rows is None:
            masks = np.ones((len(values), n), dtype=bool)
        else:
            masks = np.repeat(rows[None, :], len(values), axis=0)
            for value in values:
                value[~rows] = 0
        infos: dict[str, Any] = {}
        for key, value, mask in zip(STEP_INFO_KEYS, values, masks, strict=True):
            infos[key], infos[f"_{key}"] = value, mask
        return infos

    def _add_end_info(self, infos: dict[str, Any], done: np.ndarray) -> None:
        """Episode metrics of the columns that end, and the reason of those that failed."""
        metrics = self.task.episode_metrics_of(done)
        block: dict[str, Any] = {}
        for key, value in metrics.items():
            column = np.zeros(self.num_envs)
            column[done] = value
            block[key], block[f"_{key}"] = column, done.copy()
        infos["episode_metrics"], infos["_episode_metrics"] = block, done.copy()
        failed = done & self.task.failed()
        if failed.any():
            reasons = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(failed):
                reasons[i] = self.task.failure_reason(int(i))
            infos["failure"], infos["_failure"] = reasons, failed

    def _add_reset_info(self, infos: dict[str, Any], rows: np.ndarray) -> dict[str, Any]:
        """The single env's reset info (road class, speed, preference) of the columns
        ``rows`` (mask), added to ``infos``."""
        classes = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(rows):
            classes[i] = self.task.road_class[i]
        infos["road_class"], infos["_road_class"] = classes, rows.copy()
        task = self.task
        for key, value in (("speed_m_s", task.speed_m_s), ("preference", task.preference)):
            infos[key], infos[f"_{key}"] = np.where(rows, value, 0.0), rows.copy()
        return infos


def _autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    try:
        parsed = AutoresetMode(mode)
    except ValueError:
        parsed = None
    if parsed not in AUTORESET_MODES:
        valid = " or ".join(f"AutoresetMode.{m.name} ({m.value!r})" for m in AUTORESET_MODES)
        raise ValueError(f"autoreset_mode must be {valid}; got {mode!r}")
    return parsed


def _per_column(value: Any) -> bool:
    """A reset option value that gives one value per column: a list, tuple or 1-d array."""
    return isinstance(value, list | tuple) or (isinstance(value, np.ndarray) and value.ndim > 0)


def column_options(
    options: Mapping[str, Any] | Sequence[Mapping[str, Any] | None] | None, num_envs: int
) -> list[Mapping[str, Any] | None]:
    """One options dict (or None) per column from the forms :meth:`reset` accepts."""
    if options is None:
        return [None] * num_envs
    if isinstance(options, Mapping):
        shared = {
            key: value.item() if isinstance(value, np.ndarray) else value
            for key, value in options.items()
            if not _per_column(value)
        }
        columns = [dict(shared) for _ in range(num_envs)]
        for key, values in options.items():
            if not _per_column(values):
                continue
            if isinstance(values, np.ndarray):
                if values.ndim != 1:
                    raise ValueError(
                        f"reset option {key!r}: an array of shape {values.shape}; give one "
                        f"value or an array of shape ({num_envs},), one value per env"
                    )
                values = values.tolist()
            if len(values) != num_envs:
                raise ValueError(
                    f"reset option {key!r}: {len(values)} values for {num_envs} envs; give one "
                    f"value for every env or {num_envs} values, one per env"
                )
            for column, value in zip(columns, values, strict=True):
                column[key] = value
        return columns
    if isinstance(options, Sequence) and not isinstance(options, str | bytes):
        options = list(options)
        if len(options) != num_envs:
            raise ValueError(
                f"reset options: {len(options)} dicts for {num_envs} envs; give one dict per "
                "env, or one dict (with one value, or one value per env, for each key)"
            )
        for k, opts in enumerate(options):
            if opts is not None and not isinstance(opts, Mapping):
                raise TypeError(
                    f"reset options[{k}] must be a dict of reset options or None, not "
                    f"{type(opts).__name__}"
                )
        return options
    raise TypeError(
        "reset options must be a dict (one value, or num_envs values, per key), a sequence "
        f"of num_envs dicts, or None; not {type(options).__name__}"
    )
