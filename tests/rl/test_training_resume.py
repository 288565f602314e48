"""A training's seeds and its resume: the documented env seeds, the exact resume without
normalization, the recorded env spec, damaged, finished or foreign checkpoints and run folders."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from training_helpers import RUN_NAME as NAME
from training_helpers import TINY_PPO as TINY
from training_helpers import TRAIN_ARGS, write_file

from regen_suspension.common.config import ConfigFileError
from regen_suspension.envs import ENV_ID_V1
from regen_suspension.rl import training
from regen_suspension.rl.checkpoints import CheckpointError
from regen_suspension.rl.training import train

ARGS = TRAIN_ARGS


# -- seeds and the exact resume ----------------------------------------------------------------
def test_the_training_envs_draw_the_documented_seeds(tiny, tmp_path, monkeypatch):
    """Env i of seed s starts from SeedSequence(10000 + 4096 s + i), as run.json says; PPO's
    own seeding (env i: s + i) would make seeds 0 and 1 share all envs' streams but one."""
    first: list[list[int | None]] = []
    reset = training.QuarterCarSB3VecEnv.reset

    def recording(self):
        if self.num_envs == 4:  # the training envs (the held-out ones are 2)
            first.append(list(self._seeds))
        return reset(self)

    monkeypatch.setattr(training.QuarterCarSB3VecEnv, "reset", recording)
    train({**ARGS, "seed": 1, "timesteps": 128}, tmp_path / "r", tiny, progress=False)
    assert first[0] == [10_000 + 4096 + i for i in range(4)]
    record = json.loads((tmp_path / "r" / NAME / "run.json").read_text())
    assert record["train_env_seeds"] == [10_000 + 4096, 4]
    assert record["session_git_commits"] == [record["git_commit"]]


#: no normalization, no frame stack
PLAIN = TINY.replace("normalize: true", "normalize: false").replace("  frame_stack: 2\n", "")


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> Path:
    return write_file(tmp_path_factory.mktemp("hp"), "ppo.yaml", PLAIN)


def _final_weights(run: Path) -> dict[str, torch.Tensor]:
    from stable_baselines3 import PPO

    return PPO.load(run / f"{NAME}.zip", device="cpu").policy.state_dict()


def _same_run(a: Path, b: Path) -> None:
    wa, wb = _final_weights(a), _final_weights(b)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    ea, eb = np.load(a / "evaluations.npz"), np.load(b / "evaluations.npz")
    for key in ea.files:
        assert np.array_equal(ea[key], eb[key]), key


def test_a_run_without_normalization_resumes_exactly(plain, tmp_path):
    """Its checkpoints have no statistics file: they are complete without one."""
    whole = tmp_path / "whole"
    train(ARGS, whole, plain, progress=False)
    run = tmp_path / "b"
    train(ARGS, run, plain, progress=False, stop_after=700)
    assert not list(run.glob("rl_model_vecnormalize_*"))
    resumed = train({}, run, resume=True, progress=False)
    assert (resumed.num_timesteps, resumed.resumed_from) == (1536, 768)
    _same_run(whole, run)
    record = json.loads((run / NAME / "run.json").read_text())
    assert len(record["session_git_commits"]) == 2


@pytest.fixture(scope="module")
def stopped(tiny, tmp_path_factory) -> Path:
    """Checkpoints at 512 and 768 (a stop after 700), never to be changed: tests copy it."""
    run = tmp_path_factory.mktemp("runs") / "stopped"
    train(ARGS, run, tiny, progress=False, stop_after=700)
    return run


def _copy(run: Path, tmp_path: Path, name: str = "run") -> Path:
    return Path(shutil.copytree(run, tmp_path / name))


def test_a_resume_runs_the_recorded_env_spec_not_the_shipped_one(
    uninterrupted, stopped, tmp_path, monkeypatch
):
    """The shipped spec edited between two sessions: the resumed run is still the run (its
    held-out evaluation included, which was built from the shipped spec)."""
    from regen_suspension.envs import spec

    envs = Path(shutil.copytree(spec.spec_folder(), tmp_path / "envs"))
    v1 = envs / "quarter_car_rsa_v1.yaml"
    edited = v1.read_text().replace("energy: 0.019", "energy: 0.5")
    assert edited != v1.read_text()
    v1.write_text(edited)
    monkeypatch.setattr(spec, "spec_folder", lambda: envs)
    run = _copy(stopped, tmp_path)
    train({}, run, resume=True, progress=False)
    _same_run(uninterrupted, run)


def test_a_checkpoint_of_other_envs_is_refused(stopped, tmp_path):
    run = _copy(stopped, tmp_path)
    recorded = run / NAME / "env_config.yml"
    recorded.write_text(recorded.read_text().replace("energy: 0.019", "energy: 0.5"))
    with pytest.raises(CheckpointError, match="its envs are not the run's"):
        train({}, run, resume=True, progress=False)


@pytest.mark.parametrize(
    ("name", "damage"),
    [
        ("rl_model_resume_768_steps.pkl", lambda data: data[: len(data) // 2]),
        ("rl_model_resume_768_steps.pkl", lambda data: b""),
        ("rl_model_resume_768_steps.pkl", lambda data: b"\x80\x05K\x01."),  # pickled 1
        ("rl_model_768_steps.zip", lambda data: data[:1000]),
        ("rl_model_vecnormalize_768_steps.pkl", lambda data: data[:100]),
    ],
)
def test_a_damaged_checkpoint_names_the_one_to_fall_back_to(stopped, tmp_path, name, damage):
    run = _copy(stopped, tmp_path)
    path = run / name
    path.write_bytes(damage(path.read_bytes()))
    with pytest.raises(CheckpointError) as error:
        train({}, run, resume=True, progress=False)
    message = str(error.value)
    assert message.startswith(f"{path}: checkpoint 768 cannot be read (")
    assert message.endswith(
        "delete rl_model_768_steps.zip, rl_model_vecnormalize_768_steps.pkl, "
        "rl_model_resume_768_steps.pkl to resume from the checkpoint at 512"
    )


def test_a_checkpoint_naming_a_moved_class_says_it_is_other_code(stopped, tmp_path):
    """A resume state pickled by code whose classes have since moved (the package was
    arranged by role: regen_suspension.agents.training is rl.training now) cannot be loaded by
    any checkpoint of its run: the error says so, rather than offering an earlier one."""
    run = _copy(stopped, tmp_path)
    path = run / "rl_model_resume_768_steps.pkl"
    path.write_bytes(b"cregen_suspension.agents.training\nSchedule\n.")  # protocol 0
    with pytest.raises(CheckpointError) as error:
        train({}, run, resume=True, progress=False)
    message = str(error.value)
    assert message.startswith(f"{path}: checkpoint 768 was written by other code of "
                              "regen-suspension (ModuleNotFoundError")  # fmt: skip
    assert message.endswith("resume it with that version, or train anew")


def test_following_the_advice_resumes_exactly_from_the_earlier_checkpoint(
    uninterrupted, stopped, tmp_path
):
    run = _copy(stopped, tmp_path)
    (run / "rl_model_resume_768_steps.pkl").write_bytes(b"")
    with pytest.raises(CheckpointError, match="checkpoint at 512"):
        train({}, run, resume=True, progress=False)
    for path in training.RunPaths(run, ENV_ID_V1).checkpoint(768):
        path.unlink()
    (run / "rl_model_resume_1024_steps.pkl.tmp").write_bytes(b"")  # a write cut short
    resumed = train({}, run, resume=True, progress=False)
    assert resumed.resumed_from == 512
    _same_run(uninterrupted, run)


def test_a_finished_run_is_not_resumed_but_one_killed_at_its_end_completes(uninterrupted, tmp_path):
    run = _copy(uninterrupted, tmp_path)
    record = (run / NAME / "run.json").read_bytes()
    with pytest.raises(FileExistsError, match="is finished"):
        train({}, run, resume=True, progress=False)
    assert (run / NAME / "run.json").read_bytes() == record  # not rewritten
    for name in (f"{NAME}.zip", f"{NAME}/run.json", f"{NAME}/vecnormalize.pkl"):
        (run / name).unlink()  # killed after the final checkpoint, before the final files
    resumed = train({}, run, resume=True, progress=False)
    assert resumed.resumed_from == 1536
    _same_run(uninterrupted, run)


def test_a_run_folder_that_is_a_file_or_has_bad_records_is_refused(tiny, stopped, tmp_path):
    file = write_file(tmp_path, "run", "")
    with pytest.raises(FileExistsError, match="is a file, not a run folder"):
        train(ARGS, file, tiny, progress=False)
    run = _copy(stopped, tmp_path, "bad")
    args = run / NAME / "args.yml"
    args.write_text(args.read_text().replace("seed: 0", "seed: -1"))
    with pytest.raises(ConfigFileError, match=rf"{args}:\d+: seed: Input should be greater"):
        train({}, run, resume=True, progress=False)
