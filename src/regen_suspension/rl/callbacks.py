"""The training run's callback: held-out evaluation and exact checkpoints between rollouts (where
the rollout buffer is empty, so a checkpoint is exact), the progress bar, and the stop after a
given step (``train(stop_after=...)``).
"""

from __future__ import annotations

import copy
import pickle
import time
from typing import TYPE_CHECKING

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from ..common.provenance import write_atomic
from .checkpoints import (
    _CHECKPOINT,
    RESUME_STATES_KEPT,
    RunPaths,
    Schedule,
    _adapter,
    _frame_stack,
    _normalization,
    _rng_states,
    _save_model_atomic,
    _save_normalization_atomic,
)

if TYPE_CHECKING:
    from .training import HeldOutEvaluation, TrainArgs


class StopTraining(Exception):
    """Raised at a rollout boundary after its checkpoint (``train(stop_after=...)``)."""


class RunCallback(BaseCallback):
    """Evaluation and checkpoints between rollouts (where a checkpoint is exact), and the
    progress bar."""

    def __init__(self, paths: RunPaths, args: TrainArgs, total: int,
                 evaluation: HeldOutEvaluation, schedule: Schedule, progress: bool,
                 stop_after: int | None) -> None:  # fmt: skip
        super().__init__()
        self.paths, self.args, self.total, self.evaluation = paths, args, total, evaluation
        self.schedule, self.progress, self.stop_after = schedule, progress, stop_after

    def _on_training_start(self) -> None:
        self._bar = None
        if self.progress:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self.total, initial=self.num_timesteps, unit="step",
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
        if t >= self.schedule.next_eval or (final and not _evaluated_at(self.schedule, t)):
            self._evaluate(t)
            self.schedule.next_eval = (t // self.args.eval_freq + 1) * self.args.eval_freq
        if (t >= self.schedule.next_save or final) and t != self._last_saved:
            self._checkpoint(t)
            self.schedule.next_save = (t // self.args.save_freq + 1) * self.args.save_freq
        if self.stop_after is not None and t >= self.stop_after and not final:
            if t != self._last_saved:
                self._checkpoint(t)
            raise StopTraining(t)

    def _evaluate(self, t: int) -> None:
        out = self.evaluation.run(self.model, self.training_env)
        ev = self.schedule.evaluations
        ev.timesteps.append(t)
        ev.results.append(out["returns"].tolist())
        ev.ep_lengths.append(out["lengths"].tolist())
        ev.weighted_rms_accel.append(out["weighted_rms_accel"].tolist())
        ev.mean_harvested_power_w.append(out["mean_harvested_power_w"].tolist())
        ev.rms_dynamic_tire_load_ratio.append(out["rms_dynamic_tire_load_ratio"].tolist())
        hits = out["bump_stop_hits"] + out["rebound_stop_hits"]
        ev.end_stop_hits.append(hits.tolist())
        ev.save(self.paths.root / "evaluations.npz")
        mean = float(np.mean(out["returns"]))
        if mean > self.schedule.best_mean_reward:
            self.schedule.best_mean_reward = mean
            _save_model_atomic(self.model, self.paths.root / "best_model.zip")
            _save_normalization_atomic(_normalization(self.training_env),
                                       self.paths.root / "best_model_vecnormalize.pkl")  # fmt: skip
        if self._bar is not None:
            self._bar.set_postfix(
                reward=f"{mean:.1f}",
                a_w=f"{np.nanmean(out['weighted_rms_accel']):.3f}",
                W=f"{np.nanmean(out['mean_harvested_power_w']):.1f}",
            )

    def _checkpoint(self, t: int) -> None:
        model_path, norm_path, resume_path = self.paths.checkpoint(t)
        _save_model_atomic(self.model, model_path)
        env = self.training_env
        norm, stack = _normalization(env), _frame_stack(env)
        elapsed = self.schedule.wall_time_s + time.perf_counter() - self._started
        state = {
            "num_timesteps": t,
            "rng": _rng_states(),
            "env": _adapter(env),
            "stacked_obs": None if stack is None else stack.stacked_obs,
            "returns": None if norm is None else norm.returns,
            "schedule": Schedule(
                self.schedule.next_eval,
                (t // self.args.save_freq + 1) * self.args.save_freq,
                self.schedule.best_mean_reward,
                copy.deepcopy(self.schedule.evaluations),
                elapsed,
                self.schedule.git_commits,
            ),
        }
        _save_normalization_atomic(norm, norm_path)
        write_atomic(resume_path, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))
        self._last_saved = t
        for old in sorted(self.paths.root.glob("rl_model_resume_*_steps.pkl"),
                          key=lambda p: int(_CHECKPOINT.fullmatch(p.name)[1]))[
                              :-RESUME_STATES_KEPT]:  # fmt: skip
            old.unlink()


def _evaluated_at(schedule: Schedule, t: int) -> bool:
    return bool(schedule.evaluations.timesteps) and schedule.evaluations.timesteps[-1] == t
