"""A training run's folder and its exact checkpoints: the zoo's file names (:class:`RunPaths`), the
atomic saves of the model and the normalization, the random states, the evaluation schedule and
history a resume needs (:class:`Schedule`, :class:`Evaluations`), and the loading of a
checkpoint, whose damage is an error naming the checkpoint to fall back to
(:func:`_load_checkpoint`). The run itself is :mod:`.training`'s, its callback
:mod:`.callbacks`'.
"""

from __future__ import annotations

import contextlib
import io
import os
import pickle
import random
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..common.provenance import write_atomic
from ..engine import IncompatibleStateError
from ..envs.spec import QuarterCarEnvConfig
from .ppo_config import PpoHyperparameters
from .sb3_vec_env import QuarterCarSB3VecEnv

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
    except (ModuleNotFoundError, AttributeError) as error:
        if not _names_this_package(error):
            raise _unreadable(paths, t, hp, path, error) from None
        # a class of this package that moved (the package was arranged by role in 0.1):
        # every checkpoint of the run names it, so no earlier one is any better
        raise CheckpointError(f"{path}: checkpoint {t} was written by other code of "
                              f"regen-suspension ({type(error).__name__}: {error}); resume it "
                              "with that version, or train anew") from None  # fmt: skip
    except Exception as error:  # unpickling raises anything: EOFError, KeyError, ...
        raise _unreadable(paths, t, hp, path, error) from None


def _names_this_package(error: Exception) -> bool:
    """Whether an unpickling error is about one of this package's modules or classes."""
    name = getattr(error, "name", None) or ""
    return name.startswith("regen_suspension") or "regen_suspension" in str(error)


def _unreadable(paths: RunPaths, t: int, hp: PpoHyperparameters, path: Path,
                error: Exception) -> CheckpointError:  # fmt: skip
    """A damaged checkpoint's error, naming the earlier complete checkpoint to fall back to."""
    earlier = [s for s in paths.complete_checkpoints(hp.normalize_kwargs is not None) if s < t]
    files = ", ".join(p.name for p in paths.checkpoint(t) if p.exists())
    then = (f"delete {files} to resume from the checkpoint at {earlier[-1]}"
            if earlier else "no earlier checkpoint is complete")  # fmt: skip
    return CheckpointError(f"{path}: checkpoint {t} cannot be read "
                           f"({type(error).__name__}: {error}); {then}")  # fmt: skip
