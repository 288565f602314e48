"""``regen-suspension train``: stable-baselines3 PPO on the batched adapter, in
rl-baselines3-zoo's run layout, with evaluation on held-out roads, checkpoints and an exact
resume.

A run folder (``logs/ppo/<env>_<n>`` by default, ``<env>`` the id with ``/`` as ``-``)::

    <env>.zip                          the final model
    best_model.zip                     the best model on the held-out roads (mean reward)
    best_model_vecnormalize.pkl        its normalization statistics
    evaluations.npz                    timesteps, results, ep_lengths (SB3's EvalCallback) and
                                       the episodes' a_w, harvest, tyre load, end-stop hits
    rl_model_<t>_steps.zip             checkpoints (model and optimizer)
    rl_model_vecnormalize_<t>_steps.pkl
    rl_model_resume_<t>_steps.pkl      what an exact resume needs besides (the last two kept)
    <env>/config.yml                   the hyperparameters (the agents/ppo.yaml entry)
    <env>/args.yml                     the command's arguments
    <env>/env_config.yml               the environment's full spec
    <env>/vecnormalize.pkl             the final model's normalization statistics
    <env>/run.json                     command, seeds, versions, commit, times, env-steps/s

Seeds: training env ``i`` of seed ``s`` draws from ``SeedSequence(TRAIN_SEED_BASE + 4096 s +
i)``; the held-out roads are ``road_seed`` ``EVAL_ROAD_SEED_BASE + k`` (``default_rng``, the
benchmark's road-seed convention), disjoint from the benchmark's 0-999 and the tuning's
1000-1063.

Exact resume: a checkpoint is taken between two rollouts, where the rollout buffer is empty,
and holds the model with its optimizer, the normalization (with the running returns that
``VecNormalize`` does not pickle), the environments' whole state (simulator, roads, episode
counters, random streams, frame stack), the torch / numpy / Python random states, and the
evaluation schedule and history. With one torch thread, the resumed run repeats the
uninterrupted one bit for bit (tested). A resume reads the run's recorded ``args.yml``,
``config.yml`` and ``env_config.yml`` (not the shipped spec, which may have changed), and the
newest checkpoint whose files are all there; a damaged one is an error naming the checkpoint to
fall back to (delete the damaged files), never a silent fallback. A finished run (``run.json``)
is not resumed. Loading a checkpoint unpickles it: only trusted files.
"""

from __future__ import annotations

import contextlib
import copy
import io
import os
import pickle
import random
import re
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from ..common.config import FrozenModel
from ..common.provenance import dumps, provenance, write_atomic
from ..engine import IncompatibleStateError
from ..envs.spec import QuarterCarEnvConfig, load_env_config
from .ppo_config import PpoHyperparameters, load_hyperparameters
from .sb3_vec_env import QuarterCarSB3VecEnv

ALGO = "ppo"
TRAIN_SEED_BASE = 10_000
EVAL_ROAD_SEED_BASE = 20_000
#: resume states kept (each holds every env's road: ~9 MB at 64 envs)
RESUME_STATES_KEPT = 2
_CHECKPOINT = re.compile(r"rl_model_resume_(\d+)_steps\.pkl")


def env_name(env_id: str) -> str:
    """The zoo's file name of an env id (``/`` -> ``-``)."""
    return env_id.replace("/", "-")


def env_spec_name(env_id: str) -> str:
    """The spec behind one of this package's scalar-reward env ids."""
    from ..envs import DEFAULT_SPECS

    if env_id not in DEFAULT_SPECS:
        raise ValueError(
            f"env {env_id!r}: train takes one of {', '.join(DEFAULT_SPECS)} (scalar reward; "
            "the mo- id's vector reward is for multi-objective learners)"
        )
    return DEFAULT_SPECS[env_id]


class TrainArgs(FrozenModel):
    """The arguments of a run (``args.yml``)."""

    env: str = "regen_suspension/QuarterCarRSA-v1"
    seed: int = Field(0, ge=0, le=10**6)
    timesteps: int | None = Field(None, ge=1, le=10**10)  # None: the entry's n_timesteps
    overrides: dict[str, Any] = Field(default_factory=dict)  # merged onto the id's spec
    eval_freq: int = Field(1_000_000, ge=1, description="timesteps between evaluations")
    eval_episodes: int = Field(16, ge=1, le=1000)
    save_freq: int = Field(2_000_000, ge=1, description="timesteps between checkpoints")
    torch_threads: int = Field(1, ge=1, le=256)
    tensorboard_log: str | None = None


@dataclass
class Evaluations:
    """Evaluation history (SB3's ``evaluations.npz`` keys and the benchmark metrics)."""

    timesteps: list[int] = field(default_factory=list)
    results: list[list[float]] = field(default_factory=list)
    ep_lengths: list[list[int]] = field(default_factory=list)
    weighted_rms_accel: list[list[float]] = field(default_factory=list)
    mean_harvested_power_w: list[list[float]] = field(default_factory=list)
    rms_dynamic_tire_load_ratio: list[list[float]] = field(default_factory=list)
    end_stop_hits: list[list[float]] = field(default_factory=list)

    def save(self, path: Path) -> None:
        buffer = io.BytesIO()
        np.savez(buffer, **{k: np.asarray(v) for k, v in asdict(self).items()})
        write_atomic(path, buffer.getvalue())


@dataclass
class Schedule:
    """The callback's state: when to evaluate and checkpoint next, the best so far."""

    next_eval: int
    next_save: int
    best_mean_reward: float = -np.inf
    evaluations: Evaluations = field(default_factory=Evaluations)
    wall_time_s: float = 0.0  # training wall time before this process
    #: each session's commit (a resume on other code may not repeat the run; a class default,
    #: not a factory, so that a checkpoint written before this field unpickles)
    git_commits: tuple[str | None, ...] = ()


# -- environments ------------------------------------------------------------------------------
def wrap(venv, hp: PpoHyperparameters, training: bool):
    """The zoo's wrappers in its order: frame stack, then normalization."""
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    env = venv
    if hp.frame_stack:
        env = VecFrameStack(env, hp.frame_stack)
    kwargs = hp.normalize_kwargs
    if kwargs is not None:
        env = VecNormalize(env, training=training, **kwargs.model_dump())
        if not training:
            env.norm_reward = False
    return env


def _adapter(env) -> QuarterCarSB3VecEnv:
    while not isinstance(env, QuarterCarSB3VecEnv):
        env = env.venv
    return env


def _frame_stack(env):
    from stable_baselines3.common.vec_env import VecFrameStack

    while not isinstance(env, QuarterCarSB3VecEnv):
        if isinstance(env, VecFrameStack):
            return env
        env = env.venv
    return None


def _normalization(env):
    from stable_baselines3.common.vec_env import VecNormalize

    return env if isinstance(env, VecNormalize) else None


class HeldOutEvaluation:
    """One episode on each held-out road (``road_seed`` EVAL_ROAD_SEED_BASE + k), the policy
    deterministic, the observation normalized with the training statistics of the moment."""

    def __init__(self, config: QuarterCarEnvConfig, hp: PpoHyperparameters, episodes: int):
        self.episodes = episodes
        self.env = wrap(QuarterCarSB3VecEnv(episodes, config), hp, training=False)
        self.steps = config.episode_steps

    def run(self, model, train_env) -> dict[str, np.ndarray]:
        adapter = _adapter(self.env)
        norm, train_norm = _normalization(self.env), _normalization(train_env)
        if norm is not None:
            norm.obs_rms = copy.deepcopy(train_norm.obs_rms)
        adapter.seed(EVAL_ROAD_SEED_BASE)
        adapter.set_options([{"road_seed": EVAL_ROAD_SEED_BASE + k} for k in range(self.episodes)])
        obs = self.env.reset()
        returns, lengths = np.zeros(self.episodes), np.zeros(self.episodes, dtype=np.int64)
        metrics: dict[str, np.ndarray] = {}
        done_once = np.zeros(self.episodes, dtype=bool)
        for _ in range(self.steps + 1):
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, done, infos = self.env.step(action)
            live = ~done_once
            returns[live] += reward[live]
            lengths[live] += 1
            for i in np.flatnonzero(done & live):
                for key, value in infos[i]["episode_metrics"].items():
                    metrics.setdefault(key, np.full(self.episodes, np.nan))[i] = value
            done_once |= done
            if done_once.all():
                break
        return {"returns": returns, "lengths": lengths, **metrics}


# -- the run -----------------------------------------------------------------------------------
class RunPaths:
    def __init__(self, run_dir: Path, env_id: str):
        self.root = Path(run_dir)
        self.name = env_name(env_id)
        self.params = self.root / self.name

    def checkpoint(self, t: int) -> tuple[Path, Path, Path]:
        return (self.root / f"rl_model_{t}_steps.zip",
                self.root / f"rl_model_vecnormalize_{t}_steps.pkl",
                self.root / f"rl_model_resume_{t}_steps.pkl")  # fmt: skip

    def complete_checkpoints(self, normalized: bool = True) -> list[int]:
        """The timesteps of the checkpoints whose files are all there (the normalization's
        only if the run normalizes), in order."""
        steps = sorted(int(m[1]) for p in self.root.glob("rl_model_resume_*_steps.pkl")
                       if (m := _CHECKPOINT.fullmatch(p.name)))  # fmt: skip
        needed = slice(None) if normalized else slice(0, 3, 2)  # model, [statistics,] state
        return [t for t in steps if all(p.is_file() for p in self.checkpoint(t)[needed])]

    def latest_checkpoint(self, normalized: bool = True) -> int | None:
        complete = self.complete_checkpoints(normalized)
        return complete[-1] if complete else None


def next_run_dir(env_id: str, root: Path = Path("logs") / ALGO) -> Path:
    """The zoo's ``<root>/<env>_<n>``, n one more than the largest there."""
    name = env_name(env_id)
    taken = [int(p.name.rsplit("_", 1)[1]) for p in root.glob(f"{name}_*")
             if p.name.rsplit("_", 1)[1].isdigit()]  # fmt: skip
    return root / f"{name}_{max(taken, default=0) + 1}"


def _save_model_atomic(model, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp.zip")
    model.save(tmp)
    os.replace(tmp, path)


def _save_normalization_atomic(norm, path: Path) -> None:
    if norm is None:
        return
    tmp = path.with_name(path.name + ".tmp")
    norm.save(tmp)
    os.replace(tmp, path)


def _rng_states() -> dict[str, Any]:
    import torch

    # SB3 draws its minibatches from numpy's global generator: its state is part of a run
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),  # noqa: NPY002
            "python": random.getstate()}  # fmt: skip


def _set_rng_states(states: Mapping[str, Any]) -> None:
    import torch

    torch.set_rng_state(states["torch"])
    np.random.set_state(states["numpy"])  # noqa: NPY002
    random.setstate(states["python"])


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed from (damaged, or not this run's)."""


class StopTraining(Exception):
    """Raised at a rollout boundary after its checkpoint (``train(stop_after=...)``)."""


def _make_callback(paths: RunPaths, args: TrainArgs, total: int, evaluation: HeldOutEvaluation,
                   schedule: Schedule, progress: bool, stop_after: int | None):  # fmt: skip
    from stable_baselines3.common.callbacks import BaseCallback

    class RunCallback(BaseCallback):
        """Evaluation and checkpoints between rollouts (where a checkpoint is exact), and the
        progress bar."""

        def _on_training_start(self) -> None:
            self._bar = None
            if progress:
                from tqdm.auto import tqdm

                self._bar = tqdm(total=total, initial=self.num_timesteps, unit="step",
                                 unit_scale=True, dynamic_ncols=True, desc="train")  # fmt: skip
            self._started = time.perf_counter()
            self._last_saved = self.num_timesteps  # a resume starts at its checkpoint

        def _on_rollout_start(self) -> None:
            self._boundary()

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            if self._bar is not None:
                self._bar.update(self.num_timesteps - self._bar.n)

        def _on_training_end(self) -> None:
            self._boundary(final=True)
            if self._bar is not None:
                self._bar.close()

        def _boundary(self, final: bool = False) -> None:
            t = self.num_timesteps
            if t >= schedule.next_eval or (final and not _evaluated_at(schedule, t)):
                self._evaluate(t)
                schedule.next_eval = (t // args.eval_freq + 1) * args.eval_freq
            if (t >= schedule.next_save or final) and t != self._last_saved:
                self._checkpoint(t)
                schedule.next_save = (t // args.save_freq + 1) * args.save_freq
            if stop_after is not None and t >= stop_after and not final:
                if t != self._last_saved:
                    self._checkpoint(t)
                raise StopTraining(t)

        def _evaluate(self, t: int) -> None:
            out = evaluation.run(self.model, self.training_env)
            ev = schedule.evaluations
            ev.timesteps.append(t)
            ev.results.append(out["returns"].tolist())
            ev.ep_lengths.append(out["lengths"].tolist())
            ev.weighted_rms_accel.append(out["weighted_rms_accel"].tolist())
            ev.mean_harvested_power_w.append(out["mean_harvested_power_w"].tolist())
            ev.rms_dynamic_tire_load_ratio.append(out["rms_dynamic_tire_load_ratio"].tolist())
            hits = out["bump_stop_hits"] + out["rebound_stop_hits"]
            ev.end_stop_hits.append(hits.tolist())
            ev.save(paths.root / "evaluations.npz")
            mean = float(np.mean(out["returns"]))
            if mean > schedule.best_mean_reward:
                schedule.best_mean_reward = mean
                _save_model_atomic(self.model, paths.root / "best_model.zip")
                _save_normalization_atomic(_normalization(self.training_env),
                                           paths.root / "best_model_vecnormalize.pkl")  # fmt: skip
            if self._bar is not None:
                self._bar.set_postfix(
                    reward=f"{mean:.1f}",
                    a_w=f"{np.nanmean(out['weighted_rms_accel']):.3f}",
                    W=f"{np.nanmean(out['mean_harvested_power_w']):.1f}",
                )

        def _checkpoint(self, t: int) -> None:
            model_path, norm_path, resume_path = paths.checkpoint(t)
            _save_model_atomic(self.model, model_path)
            env = self.training_env
            norm, stack = _normalization(env), _frame_stack(env)
            elapsed = schedule.wall_time_s + time.perf_counter() - self._started
            state = {
                "num_timesteps": t,
                "rng": _rng_states(),
                "env": _adapter(env),
                "stacked_obs": None if stack is None else stack.stacked_obs,
                "returns": None if norm is None else norm.returns,
                "schedule": Schedule(
                    schedule.next_eval,
                    (t // args.save_freq + 1) * args.save_freq,
                    schedule.best_mean_reward,
                    copy.deepcopy(schedule.evaluations),
                    elapsed,
                    schedule.git_commits,
                ),
            }
            _save_normalization_atomic(norm, norm_path)
            write_atomic(resume_path, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))
            self._last_saved = t
            for old in sorted(paths.root.glob("rl_model_resume_*_steps.pkl"),
                              key=lambda p: int(_CHECKPOINT.fullmatch(p.name)[1]))[
                                  :-RESUME_STATES_KEPT]:  # fmt: skip
                old.unlink()

    return RunCallback()


def _evaluated_at(schedule: Schedule, t: int) -> bool:
    return bool(schedule.evaluations.timesteps) and schedule.evaluations.timesteps[-1] == t


def _versions() -> dict[str, str]:
    import gymnasium
    import numba
    import stable_baselines3
    import torch

    from .. import __version__

    return {"regen-suspension": __version__, "stable-baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__,
            "numpy": np.__version__, "numba": numba.__version__,
            "python": sys.version.split()[0]}  # fmt: skip


def _write_yaml(path: Path, data: Any) -> None:
    import yaml

    write_atomic(path, yaml.safe_dump(data, sort_keys=False))


@dataclass
class TrainResult:
    run_dir: Path
    num_timesteps: int
    wall_time_s: float
    env_steps_per_s: float
    resumed_from: int | None


def train(
    args: TrainArgs | Mapping[str, Any] | None = None,
    run_dir: Path | None = None,
    hyperparameters: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
    stop_after: int | None = None,
) -> TrainResult:
    """Train (or, with ``resume``, continue the run in ``run_dir`` from its last checkpoint
    with its recorded arguments: ``args`` may only repeat them). ``stop_after``: stop at the
    first rollout boundary at or after that many timesteps, checkpointed, as a kill after a
    checkpoint would (tests)."""
    import torch
    from stable_baselines3 import PPO

    from ..common.provenance import git_commit

    commit = git_commit()  # of the code this process runs, before anyone commits more
    given = dict(args or {}) if not isinstance(args, TrainArgs) else args.model_dump()
    if resume:
        if run_dir is None:
            raise ValueError("--resume needs --run-dir: the run to continue")
        if hyperparameters is not None:
            raise ValueError("--resume uses the run's recorded config.yml; drop --config")
        args, hp, config = _recorded_run(Path(run_dir), given)
    else:
        args = TrainArgs.model_validate(given)
        env_spec_name(args.env)  # an id this package trains on, before its hyperparameters
        hp = load_hyperparameters(args.env, hyperparameters)
        config = load_env_config(env_spec_name(args.env), args.overrides or None)
    total = args.timesteps or hp.n_timesteps
    torch.set_num_threads(args.torch_threads)
    torch.use_deterministic_algorithms(True)
    if args.tensorboard_log is not None:
        _check_tensorboard()
    paths = RunPaths(run_dir or next_run_dir(args.env), args.env)
    if paths.root.exists() and not paths.root.is_dir():
        raise FileExistsError(f"{paths.root} is a file, not a run folder")
    evaluation = HeldOutEvaluation(config, hp, args.eval_episodes)
    resumed_from = None
    if resume:
        if (paths.params / "run.json").is_file():  # written last, once the run is done
            raise FileExistsError(f"{paths.root} is finished ({paths.name}.zip, run.json): "
                                  "nothing to resume; train a new --run-dir")  # fmt: skip
        resumed_from = paths.latest_checkpoint(hp.normalize_kwargs is not None)
        if resumed_from is None:
            raise FileNotFoundError(f"{paths.root}: no complete checkpoint to resume from")
        model, env, schedule = _load_checkpoint(paths, resumed_from, hp, config)
        model.tensorboard_log = args.tensorboard_log
    else:
        if paths.root.exists() and any(paths.root.iterdir()):
            raise FileExistsError(
                f"{paths.root} is not empty: give a new --run-dir, or --resume to continue it"
            )
        paths.params.mkdir(parents=True, exist_ok=True)
        _write_yaml(paths.params / "config.yml", hp.model_dump(mode="json"))
        _write_yaml(paths.params / "args.yml", args.model_dump(mode="json"))
        _write_yaml(paths.params / "env_config.yml", config.model_dump(mode="json"))
        venv = QuarterCarSB3VecEnv(hp.n_envs, config)
        env = wrap(venv, hp, training=True)
        model = PPO(hp.policy, env, seed=args.seed, device="cpu", verbose=0,
                    tensorboard_log=args.tensorboard_log, **hp.ppo_kwargs())  # fmt: skip
        # after PPO, which seeds env i with seed + i for the first reset: seeds 0 and 1 would
        # share all their envs' streams but one
        venv.seed(TRAIN_SEED_BASE + 4096 * args.seed)
        schedule = Schedule(next_eval=args.eval_freq, next_save=args.save_freq)
    schedule.git_commits = (*schedule.git_commits, commit)
    callback = _make_callback(paths, args, total, evaluation, schedule, progress, stop_after)
    started, start_steps = time.perf_counter(), model.num_timesteps
    if total > model.num_timesteps:
        try:  # the schedules run over ``total`` whether or not the run is stopped early
            model.learn(total - model.num_timesteps, callback=callback,
                        reset_num_timesteps=False, tb_log_name=paths.name)  # fmt: skip
        except StopTraining:
            if callback._bar is not None:
                callback._bar.close()
    elapsed = time.perf_counter() - started
    wall = schedule.wall_time_s + elapsed
    rate = (model.num_timesteps - start_steps) / elapsed if elapsed > 0 else float("nan")
    if model.num_timesteps >= total:
        _save_model_atomic(model, paths.root / f"{paths.name}.zip")
        _save_normalization_atomic(_normalization(env), paths.params / "vecnormalize.pkl")
        _write_run_record(paths, args, hp, total, model.num_timesteps, wall, rate, resumed_from,
                          schedule.git_commits)  # fmt: skip
    return TrainResult(paths.root, model.num_timesteps, wall, rate, resumed_from)


def _write_run_record(paths, args, hp, total, steps, wall, rate, resumed_from,
                      commits) -> None:  # fmt: skip
    record = provenance({"args": args.model_dump(mode="json"),
                         "hyperparameters": hp.model_dump(mode="json")})  # fmt: skip
    record["git_commit"] = commits[-1]  # the last session's, taken at its start
    record["session_git_commits"] = list(commits)  # every session's, in order
    record.update({
        "command": shlex.join(["regen-suspension", *sys.argv[1:]]) if sys.argv else None,
        "algo": ALGO, "env_id": args.env, "seed": args.seed,
        "train_env_seeds": [TRAIN_SEED_BASE + 4096 * args.seed, hp.n_envs],
        "eval_road_seeds": [EVAL_ROAD_SEED_BASE, EVAL_ROAD_SEED_BASE + args.eval_episodes - 1],
        "timesteps": steps, "requested_timesteps": total, "wall_time_s": wall,
        "env_steps_per_s_last_session": rate, "resumed_from": resumed_from,
        "versions": _versions(), "torch_threads": args.torch_threads,
    })  # fmt: skip
    write_atomic(paths.params / "run.json", dumps(record).encode())


def _recorded_run(
    run_dir: Path, given: Mapping[str, Any]
) -> tuple[TrainArgs, PpoHyperparameters, QuarterCarEnvConfig]:
    """The run's own arguments, hyperparameters and env spec (as recorded: the shipped spec
    may have changed since); a given option that differs is refused."""
    from ..common.config import load_model_file

    params = None
    for candidate in run_dir.iterdir() if run_dir.is_dir() else ():
        if (candidate / "args.yml").is_file():
            params = candidate
    if params is None:
        raise FileNotFoundError(f"{run_dir}: not a run folder (no <env>/args.yml)")
    recorded = load_model_file(TrainArgs, params / "args.yml")
    if params.name != env_name(recorded.env):
        raise FileNotFoundError(f"{params}/args.yml: a run of {recorded.env}, filed under "
                                f"{params.name}")  # fmt: skip
    for name, value in given.items():
        if name not in TrainArgs.model_fields:
            raise ValueError(f"unknown train argument {name!r}")
        if value != getattr(recorded, name):
            raise ValueError(
                f"--resume continues {run_dir} as recorded: its {name} is "
                f"{getattr(recorded, name)!r}, not {value!r}"
            )
    hp = load_model_file(PpoHyperparameters, params / "config.yml")
    return recorded, hp, load_model_file(QuarterCarEnvConfig, params / "env_config.yml")


_RESUME_KEYS = {"num_timesteps", "rng", "env", "stacked_obs", "returns", "schedule"}


def _load_checkpoint(paths: RunPaths, t: int, hp: PpoHyperparameters,
                     config: QuarterCarEnvConfig):  # fmt: skip
    """The model, its wrapped env and the schedule of checkpoint ``t``. A damaged file (a
    truncated copy, another program's) is a :class:`CheckpointError` naming it and the
    previous complete checkpoint: deleting the damaged one resumes from there, as exactly
    (no silent fallback, which would hide the damage and redo work unasked)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    model_path, norm_path, resume_path = paths.checkpoint(t)
    with _reading(paths, t, hp, resume_path):
        state = pickle.loads(resume_path.read_bytes())
        if not isinstance(state, dict) or not state.keys() >= _RESUME_KEYS:
            raise ValueError(f"not a resume state (a mapping of {sorted(_RESUME_KEYS)})")
        if state["num_timesteps"] != t or not isinstance(state["env"], QuarterCarSB3VecEnv):
            raise ValueError(f"not the state of this run at {t} timesteps")
    adapter: QuarterCarSB3VecEnv = state["env"]
    if adapter.venv.config != config or adapter.num_envs != hp.n_envs:
        raise CheckpointError(f"{resume_path}: its envs are not the run's ({hp.n_envs} of "
                              f"{paths.name}/env_config.yml): another run's checkpoint, or "
                              "one written by other code")  # fmt: skip
    env = adapter
    if hp.frame_stack:
        env = VecFrameStack(adapter, hp.frame_stack)
        env.stacked_obs = state["stacked_obs"]
    if hp.normalize_kwargs is not None:
        with _reading(paths, t, hp, norm_path):
            env = VecNormalize.load(str(norm_path), env)
        env.returns = state["returns"]
    with _reading(paths, t, hp, model_path):  # keeps _last_obs:
        model = PPO.load(model_path, env=env, device="cpu", force_reset=False)
    adapter._reset_seeds()  # PPO.load seeds the env for a reset that a resume never does
    _set_rng_states(state["rng"])  # after load, which re-seeds them
    if model.num_timesteps != t:
        raise CheckpointError(f"{model_path}: holds {model.num_timesteps} timesteps, not {t}")
    return model, env, state["schedule"]


@contextlib.contextmanager
def _reading(paths: RunPaths, t: int, hp: PpoHyperparameters, path: Path):
    """Any error reading a checkpoint's file as a :class:`CheckpointError` saying what to do."""
    try:
        yield
    except IncompatibleStateError as error:  # every checkpoint of the run is as old
        raise CheckpointError(f"{path}: checkpoint {t} was written by other code ({error}); "
                              "resume it with that code, or train anew") from None  # fmt: skip
    except Exception as error:  # unpickling raises anything: EOFError, KeyError, ...
        earlier = [s for s in paths.complete_checkpoints(hp.normalize_kwargs is not None)
                   if s < t]  # fmt: skip
        files = ", ".join(p.name for p in paths.checkpoint(t) if p.exists())
        then = (f"delete {files} to resume from the checkpoint at {earlier[-1]}"
                if earlier else "no earlier checkpoint is complete")  # fmt: skip
        raise CheckpointError(f"{path}: checkpoint {t} cannot be read "
                              f"({type(error).__name__}: {error}); {then}") from None  # fmt: skip


def _check_tensorboard() -> None:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        raise ImportError(
            "--tensorboard-log needs the tensorboard package: pip install tensorboard"
        ) from None


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``--override reward.weights.energy=0.05`` (dotted key, a YAML value read as the spec
    files are: YAML 1.2 core scalars, so ``1e-3`` is a number and ``yes`` a string) as a
    nested mapping. A key given twice, or with a key under it, is an error."""
    import yaml

    from ..common.config import _yaml_loader

    out: dict[str, Any] = {}
    given: list[tuple[str, ...]] = []
    for item in items:
        key, sep, text = item.partition("=")
        parts = tuple(key.split("."))
        if not sep or not all(part.strip() for part in parts):
            raise ValueError(f"--override {item!r}: expected key=value (key dotted, no empty "
                             "part)")  # fmt: skip
        clash = next((g for g in given if g[: len(parts)] == parts[: len(g)]), None)
        if clash is not None:
            raise ValueError(f"--override {item!r}: {'.'.join(clash)} is set already")
        given.append(parts)
        try:
            value = yaml.load(text, Loader=_yaml_loader())  # a SafeLoader
        except yaml.YAMLError as error:
            raise ValueError(f"--override {item!r}: not a YAML value: "
                             f"{getattr(error, 'problem', None) or error}") from None  # fmt: skip
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out
