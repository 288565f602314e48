"""The PPO hyperparameter file (rl/ppo_config.py): expressions read strictly, bounded networks and
rollouts, schedules and timesteps, errors naming file, line and key."""

from __future__ import annotations

import pytest
from click.testing import CliRunner
from training_helpers import TINY_PPO as TINY
from training_helpers import write_file

from regen_suspension.cli import main
from regen_suspension.common.config import ConfigFileError
from regen_suspension.envs import ENV_ID_V1
from regen_suspension.rl.ppo_config import (
    PpoHyperparameters,
    load_hyperparameters,
    parse_expression,
)


# -- hyperparameters ---------------------------------------------------------------------------
def test_a_key_given_twice_in_an_expression_is_refused():
    """Python refuses dict(a=1, a=2) and keeps the last of {'a': 1, 'a': 2}: both are errors."""
    for text in ("dict(net_arch=[64], net_arch=[8])", "{'net_arch': [64], 'net_arch': [8]}"):
        with pytest.raises(ValueError, match="policy_kwargs: net_arch given twice"):
            parse_expression(text, "policy_kwargs")
    with pytest.raises(ValueError, match="key=value arguments only"):
        parse_expression("dict(**kwargs)", "policy_kwargs")


BASE = {"n_timesteps": 10}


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
    path = write_file(tmp_path, "ppo.yaml", text)
    with pytest.raises(ConfigFileError) as error:
        load_hyperparameters(ENV_ID_V1, path)
    message = str(error.value)
    assert f"{path}:3: n_timesteps: 1536.5 is not a whole number" in message
    assert f"{path}:10: policy_kwargs: policy_kwargs['activation_fn']: 'lambda x: x'" in message
    assert "pydantic.dev" not in message
    path = write_file(tmp_path, "list.yaml", f"{ENV_ID_V1}: [1, 2]\n")
    with pytest.raises(ConfigFileError, match=rf"{path}:1: .*expected a mapping"):
        load_hyperparameters(ENV_ID_V1, path)
    bad = write_file(tmp_path, "bad.yaml", TINY.replace("normalize: true", "normalize: weird"))
    result = CliRunner().invoke(main, ["train", "--config", str(bad), "--run-dir",
                                       str(tmp_path / "run"), "--no-progress"])  # fmt: skip
    assert result.exit_code == 2 and result.exception.__class__ is SystemExit
    assert f"{bad}:4: normalize: normalize: expected dict(...)" in result.output
