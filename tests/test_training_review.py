"""Review of issue 10's training and policy code: hostile hyperparameters and overrides,
damaged or finished runs, the resume's env spec and seeds, malformed policy folders and what
the closed loop refuses. Trainings are tiny (4 envs, 1536 steps, 2 s episodes)."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner
from training_helpers import RUN_NAME as NAME
from training_helpers import TINY_PPO as TINY

import regen_suspension  # noqa: F401  (registers the envs)
from regen_suspension.cli import main
from regen_suspension.common.config import ConfigFileError
from regen_suspension.envs import ENV_ID_V1
from regen_suspension.rl import training
from regen_suspension.rl.policy import PolicyController, PolicyError, export_policy
from regen_suspension.rl.ppo_config import (
    PpoHyperparameters,
    load_hyperparameters,
    parse_expression,
)
from regen_suspension.rl.training import CheckpointError, parse_overrides, train
from regen_suspension.studies.evaluate import EvaluateSpec, build_law

#: no normalization, no frame stack
PLAIN = TINY.replace("normalize: true", "normalize: false").replace("  frame_stack: 2\n", "")
ARGS = {"eval_freq": 256, "save_freq": 512, "eval_episodes": 2,
        "overrides": {"episode_duration_s": 2.0}}  # fmt: skip
BASE = {"n_timesteps": 10}


def _file(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    return _file(tmp_path_factory.mktemp("hp"), "ppo.yaml", TINY)


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> Path:
    return _file(tmp_path_factory.mktemp("hp"), "ppo.yaml", PLAIN)


@pytest.fixture(scope="module")
def uninterrupted(tiny, tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("runs") / "a"
    train(ARGS, run, tiny, progress=False)
    return run


@pytest.fixture(scope="module")
def stopped(tiny, tmp_path_factory) -> Path:
    """Checkpoints at 512 and 768 (a stop after 700), never to be changed: tests copy it."""
    run = tmp_path_factory.mktemp("runs") / "stopped"
    train(ARGS, run, tiny, progress=False, stop_after=700)
    return run


def _copy(run: Path, tmp_path: Path, name: str = "run") -> Path:
    return Path(shutil.copytree(run, tmp_path / name))


def _final_weights(run: Path) -> dict[str, torch.Tensor]:
    from stable_baselines3 import PPO

    return PPO.load(run / f"{NAME}.zip", device="cpu").policy.state_dict()


def _same_run(a: Path, b: Path) -> None:
    wa, wb = _final_weights(a), _final_weights(b)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    ea, eb = np.load(a / "evaluations.npz"), np.load(b / "evaluations.npz")
    for key in ea.files:
        assert np.array_equal(ea[key], eb[key]), key


# -- hyperparameters ---------------------------------------------------------------------------
def test_a_key_given_twice_in_an_expression_is_refused():
    """Python refuses dict(a=1, a=2) and keeps the last of {'a': 1, 'a': 2}: both are errors."""
    for text in ("dict(net_arch=[64], net_arch=[8])", "{'net_arch': [64], 'net_arch': [8]}"):
        with pytest.raises(ValueError, match="policy_kwargs: net_arch given twice"):
            parse_expression(text, "policy_kwargs")
    with pytest.raises(ValueError, match="key=value arguments only"):
        parse_expression("dict(**kwargs)", "policy_kwargs")


def test_the_network_and_the_rollout_are_bounded():
    deep = "dict(net_arch=[64, 64, 64, 64, 64, 64, 64, 64, 64])"
    with pytest.raises(ValueError, match=r"net_arch: 1\.\.8 layers of 1\.\.4096 units"):
        PpoHyperparameters.model_validate({**BASE, "policy_kwargs": deep})
    with pytest.raises(ValueError, match="net_arch"):
        PpoHyperparameters.model_validate({**BASE, "policy_kwargs": {"net_arch": [4097]}})
    with pytest.raises(ValueError, match="n_steps"):
        PpoHyperparameters.model_validate({**BASE, "n_steps": 10**12, "batch_size": 2})
    huge = {**BASE, "n_envs": 4096, "n_steps": 2048, "batch_size": 4096}
    with pytest.raises(ValueError, match="exceeds 4194304"):
        PpoHyperparameters.model_validate(huge)
    PpoHyperparameters.model_validate({**huge, "n_steps": 1024})  # 2**22: the largest


def test_schedules_and_timesteps_are_read_strictly():
    for bad in ("lin_ 1e-3", "lin_1_0", "lin_nan", "lin_inf", "lin_", "exp_1e-3", "1e-3"):
        with pytest.raises(ValueError, match=r"learning_rate: .* nor lin_<start>"):
            PpoHyperparameters.model_validate({**BASE, "learning_rate": bad})
    for good, start in (("lin_3e-4", 3e-4), ("lin_.5", 0.5), ("lin_1", 1.0)):
        hp = PpoHyperparameters.model_validate({**BASE, "learning_rate": good})
        assert hp.ppo_kwargs()["learning_rate"](1.0) == start
    assert PpoHyperparameters.model_validate({"n_timesteps": 1.5e6}).n_timesteps == 1_500_000
    with pytest.raises(ValueError, match=r"1536\.5 is not a whole number of timesteps"):
        PpoHyperparameters.model_validate({"n_timesteps": 1536.5})
    for bad in (-3, 0, True, "1e6", float("inf")):
        with pytest.raises(ValueError, match="n_timesteps"):
            PpoHyperparameters.model_validate({"n_timesteps": bad})


def test_a_bad_entry_names_its_file_line_and_key(tmp_path):
    text = TINY.replace("n_timesteps: 1536", "n_timesteps: 1536.5").replace(
        "log_std_init=-1.0)", "activation_fn=lambda x: x)"
    )
    path = _file(tmp_path, "ppo.yaml", text)
    with pytest.raises(ConfigFileError) as error:
        load_hyperparameters(ENV_ID_V1, path)
    message = str(error.value)
    assert f"{path}:3: n_timesteps: 1536.5 is not a whole number" in message
    assert f"{path}:10: policy_kwargs: policy_kwargs['activation_fn']: 'lambda x: x'" in message
    assert "pydantic.dev" not in message
    path = _file(tmp_path, "list.yaml", f"{ENV_ID_V1}: [1, 2]\n")
    with pytest.raises(ConfigFileError, match=rf"{path}:1: .*expected a mapping"):
        load_hyperparameters(ENV_ID_V1, path)
    bad = _file(tmp_path, "bad.yaml", TINY.replace("normalize: true", "normalize: weird"))
    result = CliRunner().invoke(main, ["train", "--config", str(bad), "--run-dir",
                                       str(tmp_path / "run"), "--no-progress"])  # fmt: skip
    assert result.exit_code == 2 and result.exception.__class__ is SystemExit
    assert f"{bad}:4: normalize: normalize: expected dict(...)" in result.output


# -- overrides ---------------------------------------------------------------------------------
def test_override_values_are_read_as_the_spec_files_are():
    """YAML 1.2 core scalars, as every spec file: 1e-3 is a number (YAML 1.1: a string, which
    the strict spec refused), yes a string (YAML 1.1: true)."""
    parsed = parse_overrides(["reward.weights.energy=1e-3", "observation.noise_std.x=yes"])
    assert parsed == {"reward": {"weights": {"energy": 0.001}},
                      "observation": {"noise_std": {"x": "yes"}}}  # fmt: skip
    assert parse_overrides(["episode_duration_s=2", "simulation.integrator=rk4"]) == {
        "episode_duration_s": 2, "simulation": {"integrator": "rk4"}}  # fmt: skip


@pytest.mark.parametrize(
    ("items", "match"),
    [
        (["episode_duration_s"], "expected key=value"),
        (["=3"], "expected key=value"),
        ([".a=1"], "no empty part"),
        (["reward..energy=1"], "no empty part"),
        (["a=: :"], r"--override 'a=: :': not a YAML value"),
        (["a=[1, 2"], "not a YAML value"),
        (["episode_duration_s=2", "episode_duration_s=3"], "episode_duration_s is set already"),
        (["reward.weights.energy=1", "reward=2"], "reward.weights.energy is set already"),
        (["reward=2", "reward.weights.energy=1"], "'reward.weights.energy=1': reward is set"),
    ],
)
def test_a_bad_override_is_refused_naming_it(items, match):
    with pytest.raises(ValueError, match=match):
        parse_overrides(items)


@pytest.mark.parametrize(
    ("override", "shown"),
    [
        ("no_such_key=1", "no_such_key: Extra inputs are not permitted"),
        ("reward.no_such=1", "reward.no_such: Extra inputs are not permitted"),
        ("episode_duration_s.x=1", "episode_duration_s: Input should be a valid number"),
        ("a=: :", "not a YAML value"),
    ],
)
def test_the_cli_refuses_a_bad_override_naming_the_key(tiny, tmp_path, override, shown):
    result = CliRunner().invoke(main, ["train", "--config", str(tiny), "--no-progress",
                                       "--run-dir", str(tmp_path / "r"),
                                       "--override", override])  # fmt: skip
    assert result.exit_code == 2 and result.exception.__class__ is SystemExit, result.output
    assert shown in result.output


def test_tensorboard_missing_is_a_clean_error(tiny, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "tensorboard", None)  # import tensorboard fails
    result = CliRunner().invoke(main, ["train", "--config", str(tiny), "--no-progress",
                                       "--run-dir", str(tmp_path / "r"),
                                       "--tensorboard-log", str(tmp_path / "tb")])  # fmt: skip
    assert result.exit_code == 1 and result.exception.__class__ is SystemExit, result.output
    assert "needs the tensorboard package" in result.output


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
    file = _file(tmp_path, "run", "")
    with pytest.raises(FileExistsError, match="is a file, not a run folder"):
        train(ARGS, file, tiny, progress=False)
    run = _copy(stopped, tmp_path, "bad")
    args = run / NAME / "args.yml"
    args.write_text(args.read_text().replace("seed: 0", "seed: -1"))
    with pytest.raises(ConfigFileError, match=rf"{args}:\d+: seed: Input should be greater"):
        train({}, run, resume=True, progress=False)


# -- policies ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def policy(uninterrupted, tmp_path_factory) -> Path:
    return export_policy(uninterrupted, tmp_path_factory.mktemp("policies") / "p")


def _edited(policy: Path, tmp_path: Path, edit=None, remove=(), replace=None) -> Path:
    """A copy of the policy with its metadata edited, files removed or replaced."""
    folder = Path(shutil.copytree(policy, tmp_path / "edited"))
    if edit is not None:
        path = folder / "metadata.json"
        path.write_text(json.dumps(edit(json.loads(path.read_text()))))
    for name in remove:
        (folder / name).unlink()
    for name, data in (replace or {}).items():
        (folder / name).write_bytes(data)
    return folder


def _env(remove=(), **changes):
    """A metadata edit: env_config sections updated, the channels kept consistent (and the
    normalization off if its file is in ``remove``)."""

    def edit(meta):
        from regen_suspension.envs.spec import QuarterCarEnvConfig

        config = dict(meta["env_config"])
        for section, values in changes.items():
            config[section] = {**config[section], **values}
        layout = QuarterCarEnvConfig.model_validate(config).observation_layout
        normalize = meta["normalize"] and "vecnormalize.pkl" not in remove
        return {**meta, "env_config": config, "observation_channels": list(layout),
                "normalize": normalize}  # fmt: skip

    return edit


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda m: [m], "metadata.json: expected a JSON object, got list"),
        (lambda m: {k: v for k, v in m.items() if k != "env_id"}, "env_id must be a JSON str"),
        (lambda m: {**m, "frame_stack": "two"}, "frame_stack must be a JSON int; got 'two'"),
        (lambda m: {**m, "frame_stack": 0}, "frame_stack must be >= 1; got 0"),
        (lambda m: {**m, "env_config": 3}, "env_config must be a JSON dict"),
        (lambda m: {**m, "env_config": {**m["env_config"], "episode_duration_s": -1.0}},
         "env spec does not validate: env_config.episode_duration_s: Input should be greater"),
        (lambda m: {**m, "observation_channels": m["observation_channels"][::-1]},
         "observation_channels .* are not its env_config's"),
    ],
)  # fmt: skip
def test_malformed_metadata_is_a_policy_error_naming_it(policy, tmp_path, edit, match):
    folder = _edited(policy, tmp_path, edit)
    with pytest.raises(PolicyError, match=match):
        PolicyController(source=str(folder)).policy.model  # noqa: B018


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"remove": ["policy.zip"]}, "no model file policy.zip"),
        ({"remove": ["vecnormalize.pkl"]}, "trained with observation normalization, but its "
         "statistics file is missing"),
        ({"replace": {"vecnormalize.pkl": b"x"}}, "not readable observation statistics"),
        ({"replace": {"policy.zip": b"x"}}, "policy.zip: not a readable SB3 PPO model"),
        ({"edit": lambda m: {**m, "frame_stack": 3}}, r"statistics of \(16,\) observations; "
         r"the policy reads \(24,\)"),
        ({"edit": lambda m: {**m, "frame_stack": 3, "normalize": False},
          "remove": ["vecnormalize.pkl"]}, r"the model reads \(16,\) .* says \(24,\)"),
    ],
)  # fmt: skip
def test_missing_or_damaged_policy_files_are_policy_errors(policy, tmp_path, kwargs, match):
    folder = _edited(policy, tmp_path, **kwargs)
    with pytest.raises(PolicyError, match=match):
        PolicyController(source=str(folder)).policy.model  # noqa: B018


@pytest.mark.parametrize(
    ("changes", "named"),
    [
        ({"observation": {"noise_std": {"body_accel_m_s2": 0.1}}}, "observation.noise_std"),
        ({"observation": {"preview_distances_m": [2.0]}}, "observation.preview_distances_m"),
        ({"observation": {"mode": "full_state", "body_velocity_estimate_hz": None}},
         "observation.mode: full_state"),
        ({"reward": {"preference": True}}, "reward.preference"),
        ({"action": {"rate_limit_per_s": 10.0}}, "action.rate_limit_per_s"),
    ],
)  # fmt: skip
def test_the_closed_loop_refuses_what_it_does_not_rebuild(policy, tmp_path, changes, named):
    # without statistics, whose size would not fit the channels these add
    removed = ["vecnormalize.pkl"]
    folder = _edited(policy, tmp_path, _env(removed, **changes), remove=removed)
    with pytest.raises(PolicyError, match=f"was trained with {named}: the closed loop"):
        PolicyController(source=str(folder)).policy  # noqa: B018


def test_zero_observation_noise_is_no_noise(policy, tmp_path):
    """The env adds no noise for a zero std: nothing to rebuild."""
    folder = _edited(policy, tmp_path, _env(observation={"noise_std": {"deflection_m": 0.0}}))
    PolicyController(source=str(folder)).policy  # noqa: B018


def test_ppo_takes_no_gains_sensors_or_untuned_and_needs_a_name(policy):
    for extra in ({"params": {"x": 1.0}}, {"sensors": True}, {"tuned": False}):
        with pytest.raises(ValueError, match="a trained policy takes no params, sensors"):
            build_law(EvaluateSpec(controller=f"ppo:{policy}", **extra))
    with pytest.raises(ValueError, match="policy: empty name"):
        EvaluateSpec(controller="ppo:")


def test_export_refuses_a_model_without_its_statistics(uninterrupted, tmp_path):
    run = _copy(uninterrupted, tmp_path)
    with pytest.raises(PolicyError, match="which must be 'best' or 'final'"):
        export_policy(run, tmp_path / "p", which="last")
    final = export_policy(run, tmp_path / "final", which="final")
    assert json.loads((final / "metadata.json").read_text())["normalize"] is True
    assert (final / "vecnormalize.pkl").read_bytes() == (
        run / NAME / "vecnormalize.pkl"
    ).read_bytes()
    (run / "best_model_vecnormalize.pkl").unlink()
    with pytest.raises(PolicyError, match="the best model's statistics"):
        export_policy(run, tmp_path / "p")


def test_evaluate_reports_a_damaged_policy_cleanly(policy, tmp_path):
    """The model loads at the closed loop's first command: still a usage error, no traceback."""
    folder = _edited(policy, tmp_path, replace={"policy.zip": b"x"})
    result = CliRunner().invoke(main, ["evaluate", "--controller", f"ppo:{folder}", "--seeds",
                                       "0,1", "--duration", "2", "--warmup", "0.5"])  # fmt: skip
    assert result.exit_code == 2 and result.exception.__class__ is SystemExit, result.output
    assert "policy.zip: not a readable SB3 PPO model" in result.output
