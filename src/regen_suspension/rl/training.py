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

This module is the run; the folder's files and the checkpoints are :mod:`.checkpoints`', the
callback that evaluates and checkpoints between rollouts :mod:`.callbacks`'.
"""

from __future__ import annotations

import copy
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from ..common.config import FrozenModel
from ..common.provenance import dumps, provenance, write_atomic
from ..envs.spec import QuarterCarEnvConfig, load_env_config
from .callbacks import (
    RunCallback,
    StopTraining,
)
from .checkpoints import (
    RunPaths,
    Schedule,
    _adapter,
    _load_checkpoint,
    _normalization,
    _save_model_atomic,
    _save_normalization_atomic,
    env_name,
    env_spec_name,
)
from .ppo_config import PpoHyperparameters, load_hyperparameters
from .sb3_vec_env import QuarterCarSB3VecEnv

ALGO = "ppo"
TRAIN_SEED_BASE = 10_000
EVAL_ROAD_SEED_BASE = 20_000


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


def next_run_dir(env_id: str, root: Path = Path("logs") / ALGO) -> Path:
    """The zoo's ``<root>/<env>_<n>``, n one more than the largest there."""
    name = env_name(env_id)
    taken = [int(p.name.rsplit("_", 1)[1]) for p in root.glob(f"{name}_*")
             if p.name.rsplit("_", 1)[1].isdigit()]  # fmt: skip
    return root / f"{name}_{max(taken, default=0) + 1}"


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
    callback = RunCallback(paths, args, total, evaluation, schedule, progress, stop_after)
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
