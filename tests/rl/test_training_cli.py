"""The train command's inputs: --override values read as the spec files are, bad overrides named, a
missing tensorboard a clean error."""

from __future__ import annotations

import sys

import pytest
from click.testing import CliRunner

from regen_suspension.cli import main
from regen_suspension.rl.training import parse_overrides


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
