"""A trained policy's folder (rl/policy.py): malformed metadata, missing or damaged files, what the
closed loop refuses to rebuild, export's statistics, and ppo: in evaluate."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner
from training_helpers import RUN_NAME as NAME
from training_helpers import TRAIN_ARGS

from regen_suspension.cli import main
from regen_suspension.rl.policy import PolicyController, PolicyError, export_policy
from regen_suspension.studies.evaluate import EvaluateSpec, build_law

ARGS = TRAIN_ARGS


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


def _copy(run: Path, tmp_path: Path, name: str = "run") -> Path:
    return Path(shutil.copytree(run, tmp_path / name))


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
